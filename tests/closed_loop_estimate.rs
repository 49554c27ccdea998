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
