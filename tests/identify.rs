//! Online identification of the vehicles' attitude loops (issue 19), through the product's
//! path: `skyhose rehearse`'s flights with `[control] identify = true`
//! (configs/bench-air-identify.toml), the emulated vehicles flying PX4's and ArduPilot's own
//! loops, default sensors. Each identified loop is checked against the emulator's truth:
//! - the true response in flight: the same seed flown with noise-free telemetry, whose
//!   attitudes are the vehicles' true ones, fitted the same way. τ and d within 20 %;
//! - without any model: the true loop alone (no hose, no service) through a 0.05 rad tilt
//!   step (`onboard::response::roll_step`), its time to 63 % against the fit's d + τ,
//!   within 20 %.
//!
//! The true loop alone through the doublets (`doublet_fit`) is printed beside them. Its τ
//! and d differ from the in-flight ones by up to about 20 %: the loops are not a first
//! order with delay, so the equivalent one depends on the setpoints' spectrum, and in
//! flight the cascade's own corrections ride on the doublets.
#![allow(non_snake_case)]

use nalgebra::{Matrix3, Vector3};
use skyhose::config::Scenario;
use skyhose::config::service::ServiceConfig;
use skyhose::emulator::Airframe;
use skyhose::emulator::onboard::response::{doublet_fit, figures, roll_step};
use skyhose::emulator::params::ParamTable;
use skyhose::link::profile::Profile;
use skyhose::mission::Mission;
use skyhose::rehearsal::conditions::Conditions;
use skyhose::rehearsal::flight::{FlightRecord, Outcome, Rehearsal};

fn flights(config: &str, conditions: &str, seeds: std::ops::Range<u64>) -> Vec<FlightRecord> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let cfg = ServiceConfig::load(&root.join("configs").join(config)).unwrap();
    let sc = Scenario::load(&cfg.scenario).unwrap();
    let text = std::fs::read_to_string(root.join("configs/missions/faults.json")).unwrap();
    let m: Mission = serde_json::from_str(&text).unwrap();
    let r = Rehearsal::new(&cfg, sc, m, Conditions::from_toml(conditions).unwrap()).unwrap();
    seeds.map(|s| r.fly(s)).collect()
}

/// The vehicles of the rows: 0.85 kg, J of a 450 frame of that mass, 0.225 m arms, 2.5 m g.
fn frame() -> Airframe {
    Airframe::new(0.85, Matrix3::from_diagonal(&Vector3::new(0.01, 0.01, 0.018)), 2.5 * 0.85 * 9.81)
}

fn check(kind: &str, profile: Profile, params: &[(&str, f64)]) {
    let mut table = ParamTable::defaults(profile, 1);
    for (k, v) in params {
        assert!(table.set(k, *v));
    }
    // The loop alone, about the hover thrust a vehicle under the hose holds (≈ 0.45).
    let alone = doublet_fit(profile, &table, &frame(), 0.45, &Default::default(), 0.005).expect("a fit alone");
    let step = figures(&roll_step(profile, &table, &frame(), 0.45, 0.05, 2.0, 1e-3), 0.05);
    let extra: String = params.iter().map(|(k, v)| format!("{k} = {v}, ")).collect();
    let mut conditions = format!("[autopilot]\nkind = \"{kind}\"\ninertia = [0.01, 0.01, 0.018]\n");
    if !params.is_empty() {
        conditions += &format!("params = {{ {} }}\n", extra.trim_end_matches(", "));
    }
    let noisy = flights("bench-air-identify.toml", &conditions, 1..3);
    let truth = flights("bench-air-identify.toml", &format!("[sensors]\nnoise_scale = 0.0\n{conditions}"), 1..3);
    eprintln!("{kind} {params:?}: alone {:?} {:?}; step t63 {:.3}", alone.x, alone.y, step.t63);
    for (r, q) in noisy.iter().zip(&truth) {
        eprintln!("  seed {} {:?} {:?} {:?}", r.seed, r.outcome, r.reason, r.worst_x0_error);
        assert_eq!(r.identified.len(), 2, "every vehicle identified: {r:?}");
        for (fit, true_fit) in r.identified.iter().zip(&q.identified) {
            let (fit, true_fit) = (fit.expect("a fit"), true_fit.expect("a noise-free fit"));
            for (axis, got, want) in [("x", fit.x, true_fit.x), ("y", fit.y, true_fit.y)] {
                eprintln!(
                    "    {axis}: τ {:.3} d {:.3} g {:.2} (true τ {:.3} d {:.3}; d + τ {:.3}, the step's {:.3})",
                    got.tau,
                    got.delay,
                    got.gain,
                    want.tau,
                    want.delay,
                    got.t63(),
                    step.t63
                );
                assert!((got.tau / want.tau - 1.0).abs() <= 0.2, "{kind} {axis}: τ {} against {}", got.tau, want.tau);
                assert!(
                    (got.delay / want.delay - 1.0).abs() <= 0.2,
                    "{kind} {axis}: d {} against {}",
                    got.delay,
                    want.delay
                );
                assert!(
                    (got.t63() / step.t63 - 1.0).abs() <= 0.2,
                    "{kind} {axis}: d + τ {} against the step's {}",
                    got.t63(),
                    step.t63
                );
            }
        }
        assert_eq!(r.outcome, Outcome::Completed, "{r:?}");
    }
}

#[test]
fn px4_defaults_are_identified_within_a_fifth() {
    check("px4", Profile::Px4, &[]);
}

#[test]
fn ardupilot_defaults_are_identified_within_a_fifth() {
    check("ardupilot", Profile::ArduPilot, &[]);
}

#[test]
fn a_px4_attitude_loop_twice_as_slow_is_identified_within_a_fifth() {
    check("px4", Profile::Px4, &[("MC_ROLL_P", 3.25), ("MC_PITCH_P", 3.25)]);
}

/// Live, the fits and the Riccati designs run beside the control loop and are swapped in
/// when done (the ticks meanwhile fly the fixed-lag cascade): the same records give the same
/// fits as in the tick, and the flight still completes within 2 cm.
#[test]
fn the_fits_and_design_run_beside_the_control_loop_and_give_the_same_fits() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let cfg = ServiceConfig::load(&root.join("configs/bench-air-identify.toml")).unwrap();
    let text = std::fs::read_to_string(root.join("configs/missions/faults.json")).unwrap();
    let m: Mission = serde_json::from_str(&text).unwrap();
    let conditions = Conditions::from_toml("[autopilot]\nkind = \"px4\"\ninertia = [0.01, 0.01, 0.018]\n").unwrap();
    let inline = Rehearsal::new(&cfg, Scenario::load(&cfg.scenario).unwrap(), m.clone(), conditions.clone()).unwrap();
    let beside =
        Rehearsal::new(&cfg, Scenario::load(&cfg.scenario).unwrap(), m, conditions).unwrap().with_background_design();
    let (a, b) = (inline.fly(1), beside.fly(1));
    eprintln!("inline {:?} {:?}; beside {:?} {:?}", a.outcome, a.worst_x0_error, b.outcome, b.worst_x0_error);
    assert_eq!(b.outcome, Outcome::Completed, "{:?}", b.reason);
    assert!(!b.identified.is_empty() && b.identified.iter().all(Option::is_some));
    assert_eq!(a.identified, b.identified, "the same records, the same fits");
    assert!(b.worst_x0_error.is_some_and(|e| e <= 0.02), "{:?}", b.worst_x0_error);
}

/// Motors whose curve the autopilot does not model (0.5 against PX4's THR_MDL_FAC 0): the
/// service fits each vehicle's thrust map to the hover thrust it reads (MPC_THR_HOVER 0.525
/// where a linear map gives 0.40) and flies the mission within 2 cm.
#[test]
fn motors_the_autopilot_does_not_model_fly_on_the_thrust_map_fitted_at_hover() {
    let conditions = "[autopilot]\nkind = \"px4\"\ninertia = [0.01, 0.01, 0.018]\nthrust_curve = 0.5\n";
    for r in flights("bench-air-identify.toml", conditions, 1..3) {
        eprintln!("seed {}: {:?} {:?} {:?}", r.seed, r.outcome, r.reason, r.worst_x0_error);
        assert_eq!(r.outcome, Outcome::Completed, "seed {}: {:?}", r.seed, r.reason);
        assert!(r.worst_x0_error.is_some_and(|e| e <= 0.02), "seed {}: {:?}", r.seed, r.worst_x0_error);
    }
}
