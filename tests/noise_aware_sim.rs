//! Issue 18 in process (`skyhose sim`'s path): the paper's (f, M) LQR on the EKF, offset-free
//! (the filter's disturbance forces cancelled) and with noise-aware gains (module
//! `scenario::floor`), against the paper's law alone on the same flights, and against the
//! computed closed-loop floor. 15 s runs; the figures are in docs/robustness.md.

mod common;

use skyhose::config::Scenario;
use skyhose::config::schema::ControllerKind;
use skyhose::estimate::EkfConfig;
use skyhose::scenario::floor::floor_at;
use skyhose::scenario::{EstimatorKind, StateSource, Summary, build_controller, fly, summarize};

/// A shipped scenario with `extra` TOML appended, flown 15 s on the EKF; with the floor of
/// the law flown (the fine gain's when noise-aware).
fn flight(name: &str, extra: &str) -> (Summary, f64) {
    flight_edited(name, extra, |t| t)
}

/// The same, with the shipped text passed through `edit` first.
fn flight_edited(name: &str, extra: &str, edit: impl Fn(String) -> String) -> (Summary, f64) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/scenarios").join(format!("{name}.toml"));
    let text = edit(std::fs::read_to_string(path).unwrap()) + extra;
    let mut sc = Scenario::from_toml(&text).unwrap_or_else(|e| panic!("{name}: {e}"));
    sc.run.duration = 15.0;
    let floor = if sc.control.noise_aware {
        skyhose::scenario::floor::noise_aware_weights(&sc, &EkfConfig::default()).unwrap().floor.x0_rms
    } else {
        let c = build_controller(&sc, ControllerKind::Lqr, |_| {}).unwrap();
        floor_at(&sc, &*c, &EkfConfig::default(), sc.run.duration).unwrap().unwrap().x0_rms
    };
    let mut c = build_controller(&sc, ControllerKind::Lqr, |_| {}).unwrap();
    let mut source = StateSource::new(&sc, EstimatorKind::Ekf, EkfConfig::default());
    let s = summarize(&fly(&sc, c.as_mut(), &mut source, 10, &[], |_| {}).unwrap());
    eprintln!(
        "{name} {extra:?}: {}; last 2 s max |x0 - x0d| {:.3e} m, last 5 s RMS {:.3e} m, floor {floor:.3e} m",
        s.outcome, s.late_x0_error, s.late_x0_rms
    );
    (s, floor)
}

const NOISE_AWARE: &str = "\n[control.lqr]\nnoise_aware = true\n";
const OFFSET_FREE_NOISE_AWARE: &str = "\n[control]\noffset_free = true\n\n[control.lqr]\nnoise_aware = true\n";

/// No fault: the noise-aware gain brings the hold down to its floor (measured 5.4 mm RMS on
/// setpoint-2quad against a floor of 4.5 mm, 3.3 mm on setpoint-3quad against 4.0 mm),
/// the paper's weights leave 2.8 cm and 2.0 cm (their floors 3.9 cm and 2.6 cm); each
/// within 2x of its floor.
#[test]
fn noise_aware_gains_hold_within_twice_their_floor() {
    for name in ["setpoint-2quad", "setpoint-3quad"] {
        let (paper, paper_floor) = flight(name, "");
        let (aware, aware_floor) = flight(name, NOISE_AWARE);
        for (s, floor) in [(&paper, paper_floor), (&aware, aware_floor)] {
            assert_eq!(s.outcome, "completed");
            assert!(
                s.late_x0_rms <= 2.0 * floor && s.late_x0_rms >= 0.4 * floor,
                "{name}: {} vs {floor}",
                s.late_x0_rms
            );
        }
        assert!(aware.late_x0_rms <= 8e-3, "{name}: {aware:?}");
        assert!(aware.late_x0_rms * 3.0 <= paper.late_x0_rms, "{name}: {} vs {}", aware.late_x0_rms, paper.late_x0_rms);
    }
}

/// A hose 20 % heavier than the model: the paper's law on the EKF sags 0.52 m (the filter
/// explains the weight with a wrong shape); offset-free with noise-aware gains holds it
/// within 1.1 cm over the last 2 s (the 1 cm: see docs/robustness.md).
#[test]
fn offset_free_control_carries_a_heavier_hose() {
    let heavy = "\n[plant]\nhose_mass_scale = 1.2\n";
    let (paper, _) = flight("setpoint-2quad", heavy);
    let (ours, _) = flight("setpoint-2quad", &format!("{heavy}{OFFSET_FREE_NOISE_AWARE}"));
    assert!(paper.late_x0_error >= 0.3, "{paper:?}");
    assert_eq!(ours.outcome, "completed");
    assert!(ours.late_x0_error <= 0.015 && ours.late_x0_rms <= 0.008, "{ours:?}");
}

/// The shipped windy scenario (5 m/s with 1 m/s turbulence, hose and vehicle drag; it ships
/// offset-free and noise-aware): the paper's law alone is blown 1 m off; ours holds 1.3 cm
/// over the last 2 s and 8 mm at the end (the issue: within 1 cm at its end).
#[test]
fn offset_free_control_holds_in_wind() {
    let paper_alone =
        |t: String| t.replace("offset_free = true", "offset_free = false").replace("noise_aware = true", "");
    let (paper, _) = flight_edited("windy-setpoint-2quad", "", paper_alone);
    let (ours, _) = flight("windy-setpoint-2quad", "");
    assert!(paper.late_x0_error >= 0.5, "{paper:?}");
    assert_eq!(ours.outcome, "completed");
    assert!(ours.late_x0_error <= 0.025 && ours.final_x0_error <= 0.012, "{ours:?}");
}

/// On the paper's fast trajectory the thrust's room shrinks to 1.2 N at its peak; the fine
/// gain's engage radius follows the room at each time, so the fine gain flies where there is
/// room (measured 5.2 mm RMS against a floor of 4.0 mm, the paper's 27 mm).
#[test]
fn noise_aware_gains_fly_the_trajectory_to_their_floor() {
    let (paper, _) = flight("trajectory-2quad", "");
    let (aware, floor) = flight("trajectory-2quad", NOISE_AWARE);
    assert_eq!(aware.outcome, "completed");
    assert_eq!(aware.saturated_fraction, 0.0, "{aware:?}");
    assert!(aware.late_x0_rms <= 2.0 * floor && aware.late_x0_rms <= 8e-3, "{aware:?}");
    assert!(aware.late_x0_rms * 3.0 <= paper.late_x0_rms, "{aware:?} vs {paper:?}");
}
