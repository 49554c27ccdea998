//! The paper's simulations, nonlinear closed loop: LQR converges on both setpoint scenarios
//! and on the trajectory; the ff baseline leaves the hose swinging.
#![allow(non_snake_case)]

mod common;

use skyhose::control::{Baseline, BaselineGains, Controller, Limits, Lqr, LqrWeights};
use skyhose::flatness::FlatTrajectory;
use skyhose::linearize::Layout;
use skyhose::model::{ChainDynamics, Inputs, State, SystemParams};
use skyhose::sim::{Accuracy, RunOutcome, RunSettings, Sampling, run_sampled};

struct Errors {
    x0: Vec<(f64, f64)>,
    psi_q: Vec<(f64, f64)>,
    psi_R: Vec<(f64, f64)>,
}

fn fly(
    p: &SystemParams,
    traj: &FlatTrajectory,
    initial: &State,
    controller: &mut dyn Controller,
    duration: f64,
) -> Errors {
    let mut state = initial.clone();
    let mut law = |t: f64, s: &State, out: &mut Inputs| controller.control(t, s, out);
    let settings = RunSettings { duration, dt: 1e-3, sample_every: 10, accuracy: Accuracy::Default };
    let mut e = Errors { x0: vec![], psi_q: vec![], psi_R: vec![] };
    let outcome =
        run_sampled(p, ChainDynamics::new(), &mut state, &mut law, Sampling::Hold { every: 1 }, &[], &settings, |s| {
            let d = traj.sample(p, s.t).unwrap();
            e.x0.push((s.t, (s.state.x0 - d.x[0]).norm()));
            let pq = s.state.q.iter().zip(&d.q).map(|(q, qd)| 1.0 - qd.dot(q)).fold(0.0, f64::max);
            e.psi_q.push((s.t, pq));
            let pr = s
                .state
                .R
                .iter()
                .zip(&d.quads)
                .map(|(R, q)| 0.5 * (nalgebra::Matrix3::identity() - q.R.transpose() * R).trace())
                .fold(0.0, f64::max);
            e.psi_R.push((s.t, pr));
        });
    assert!(matches!(outcome, RunOutcome::Completed { .. }), "{outcome:?}");
    e
}

fn last(v: &[(f64, f64)]) -> f64 {
    v.last().unwrap().1
}

fn lqr_for(p: &SystemParams, traj: &FlatTrajectory) -> Lqr {
    Lqr::new(p, traj, &LqrWeights::paper(&Layout::of(p)), Limits::default_for(p), |_| {}).unwrap()
}

#[test]
fn lqr_converges_on_both_setpoint_scenarios() {
    for name in ["setpoint-2quad", "setpoint-3quad"] {
        let sc = common::scenario(name);
        let traj = sc.trajectory.clone().unwrap();
        let mut lqr = lqr_for(&sc.system, &traj);
        let e = fly(&sc.system, &traj, &sc.initial, &mut lqr, 10.0);
        eprintln!(
            "{name} lqr at 10 s: |x0 - x0d| = {:.2e} m, max Psi_q = {:.2e}, max Psi_R = {:.2e}",
            last(&e.x0),
            last(&e.psi_q),
            last(&e.psi_R)
        );
        assert!(last(&e.x0) <= 1e-3 && last(&e.psi_q) <= 1e-5 && last(&e.psi_R) <= 1e-5);
    }
}

#[test]
fn ff_leaves_the_hose_swinging() {
    let sc = common::scenario("setpoint-2quad");
    let traj = sc.trajectory.clone().unwrap();
    let mut ff = Baseline::new(&sc.system, &traj, BaselineGains::default(), Limits::default_for(&sc.system));
    let e = fly(&sc.system, &traj, &sc.initial, &mut ff, 10.0);
    let late = e.psi_q.iter().filter(|(t, _)| *t >= 8.0).map(|x| x.1).fold(0.0, f64::max);
    eprintln!("setpoint-2quad ff: max Psi_q over 8..10 s = {late:.3e}, |x0 - x0d| at 10 s = {:.2e}", last(&e.x0));
    assert!(late > 1e-3, "the swing should persist: {late:e}");
}

#[test]
fn lqr_tracks_the_paper_trajectory() {
    let sc = common::scenario("trajectory-2quad");
    let traj = sc.trajectory.clone().unwrap();
    let mut lqr = lqr_for(&sc.system, &traj);
    let e = fly(&sc.system, &traj, &sc.initial, &mut lqr, 10.0);
    let after5 = e.x0.iter().filter(|(t, _)| *t >= 5.0).map(|x| x.1).fold(0.0, f64::max);
    eprintln!(
        "trajectory-2quad lqr: max |x0 - x0d| after 5 s = {after5:.2e} m, at 10 s {:.2e}, Psi_q {:.2e}",
        last(&e.x0),
        last(&e.psi_q)
    );
    assert!(after5 <= 0.01);
}

#[test]
fn lqr_stays_bounded_with_a_heavier_longer_hose_than_modelled() {
    use skyhose::config::Scenario;
    use skyhose::config::schema::ControllerKind;
    use skyhose::scenario::{EstimatorKind, StateSource, build_controller, fly, summarize};
    for name in common::SHIPPED {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("configs/scenarios/{name}.toml"));
        let text =
            std::fs::read_to_string(path).unwrap() + "\n[plant]\nhose_mass_scale = 1.2\nlink_length_scale = 1.1\n";
        let sc = Scenario::from_toml(&text).unwrap();
        assert!((sc.plant.hose_length() - 1.1 * sc.system.hose_length()).abs() < 1e-12);
        let mut c = build_controller(&sc, ControllerKind::Lqr, |_| {}).unwrap();
        let mut truth = StateSource::new(&sc, EstimatorKind::Truth, Default::default());
        let record = fly(&sc, c.as_mut(), &mut truth, 10, &[], |_| {}).unwrap();
        let s = summarize(&record);
        // Bounded: over the last 2 s the error has settled to an offset (no integral action
        // compensates the unmodelled weight) rather than growing.
        let late: Vec<f64> = record.t.iter().zip(&record.x0_error).filter(|(t, _)| **t >= 8.0).map(|x| *x.1).collect();
        let spread =
            late.iter().copied().fold(f64::NEG_INFINITY, f64::max) - late.iter().copied().fold(f64::INFINITY, f64::min);
        eprintln!(
            "{name} with a 20% heavier, 10% longer hose: final |x0 - x0d| = {:.3e} m, peak {:.3e} m, final max Psi_q = {:.3e}, late max Psi_q = {:.3e}, final quad error {:.3e} m",
            s.final_x0_error, s.peak_x0_error, s.final_psi_q, s.late_psi_q, s.final_quad_error
        );
        eprintln!("  spread of |x0 - x0d| over the last 2 s: {spread:.3e} m");
        assert_eq!(s.outcome, "completed");
        assert!(s.late_x0_error < 2.0 && spread < 0.1 && s.late_psi_q < 0.1, "{name}: {s:?}");
    }
}
