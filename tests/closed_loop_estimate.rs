//! Closed loop on the estimate: the LQR fed by the EKF from simulated telemetry (default
//! noise and latency), side by side with the LQR on the true state.

mod common;

use skyhose::config::schema::ControllerKind;
use skyhose::scenario::{EstimatorKind, StateSource, Summary, build_controller, fly, summarize};

fn flight(name: &str, kind: EstimatorKind) -> Summary {
    let sc = common::scenario(name);
    let mut c = build_controller(&sc, ControllerKind::Lqr, |_| {}).unwrap();
    let mut source = StateSource::new(&sc, kind, Default::default());
    summarize(&fly(&sc, c.as_mut(), &mut source, 10, &[], |_| {}).unwrap())
}

#[test]
fn lqr_on_the_ekf_estimate_converges_on_all_three_scenarios() {
    for name in common::SHIPPED {
        let (truth, ekf) = (flight(name, EstimatorKind::Truth), flight(name, EstimatorKind::Ekf));
        eprintln!(
            "{name}: final |x0 - x0d| truth {:.2e} m / ekf {:.2e} m; late max Psi_q truth {:.2e} / ekf {:.2e}; ekf final RMS link error {:.2} deg",
            truth.final_x0_error, ekf.final_x0_error, truth.late_psi_q, ekf.late_psi_q, ekf.final_estimate_link_rms
        );
        assert_eq!(ekf.outcome, "completed");
        assert!(ekf.late_x0_error <= 0.05 && ekf.late_psi_q <= 2e-3, "{name}: {ekf:?}");
        assert!(ekf.final_estimate_link_rms <= 2.0, "{name}: {ekf:?}");
    }
}

/// A filter told the truth about sensors ten times better than the defaults (so its
/// measurement noise is far below the linearisation error of the 25° initial error) must
/// still converge: during its grace period the noise it assumes is floored at the defaults.
/// Without the floor this run ended with a NaN estimate and the team 100 m away.
#[test]
fn a_filter_with_much_better_sensors_still_converges_and_never_goes_non_finite() {
    use skyhose::estimate::{EkfConfig, SensorNoise};
    let d = SensorNoise::default();
    let better = SensorNoise {
        position: d.position / 10.0,
        velocity: d.velocity / 10.0,
        attitude: d.attitude / 10.0,
        body_rates: d.body_rates / 10.0,
        specific_force: d.specific_force / 10.0,
        ..d
    };
    let mut sc = common::scenario("setpoint-2quad");
    sc.telemetry.noise = better;
    let cfg = EkfConfig { noise: better, ..Default::default() };
    let mut c = build_controller(&sc, ControllerKind::Lqr, |_| {}).unwrap();
    let mut source = StateSource::new(&sc, EstimatorKind::Ekf, cfg);
    let record = fly(&sc, c.as_mut(), &mut source, 10, &[], |_| {}).unwrap();
    assert!(record.estimate_link_rms.iter().chain(&record.estimate_x0_error).all(|v| v.is_finite()));
    let s = summarize(&record);
    eprintln!(
        "10x better sensors: final |x0 - x0d| {:.2e} m, late max Psi_q {:.2e}, final RMS link error {:.3} deg",
        s.final_x0_error, s.late_psi_q, s.final_estimate_link_rms
    );
    assert_eq!(s.outcome, "completed");
    assert!(s.final_estimate_link_rms <= 0.5 && s.final_x0_error <= 0.03, "{s:?}");
}
