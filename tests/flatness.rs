//! The flatness map against the physics: flat states and inputs fed to both formulations of
//! the dynamics reproduce the flat accelerations.
#![allow(non_snake_case)]

mod common;

use nalgebra::Vector3;
use skyhose::flatness::{Equilibrium, FlatSample, FlatTrajectory, Signal, TransitionShape, VectorSignal};
use skyhose::model::{
    Accelerations, ChainDynamics, DenseDynamics, Dynamics, Solve, SystemParams, SystemSpec, point_forces,
};

/// Largest |accelerations(dynamics) − accelerations(flatness)| over both formulations.
fn residual(p: &SystemParams, s: &FlatSample) -> f64 {
    let state = s.state();
    let inputs = s.inputs();
    let want = s.accelerations();
    let mut u = vec![Vector3::zeros(); p.n() + 1];
    point_forces(p, &state, &inputs, &[], &mut u);
    let mut worst = 0.0_f64;
    for d in [&mut DenseDynamics::new() as &mut dyn Dynamics, &mut ChainDynamics::new()] {
        let mut got = Accelerations::zeros(p);
        assert_eq!(d.accelerations(p, &state, &u, &inputs.M, &mut got), Solve::Solved);
        worst = worst.max((got.v0_dot - want.v0_dot).norm());
        for (a, b) in got.omega_dot.iter().zip(&want.omega_dot).chain(got.Omega_dot.iter().zip(&want.Omega_dot)) {
            worst = worst.max((a - b).norm());
        }
    }
    // The flat state itself lies on the manifold.
    assert!(state.residuals().max() < 1e-12, "{:?}", state.residuals());
    worst
}

fn check_along(name: &str, p: &SystemParams, traj: &FlatTrajectory, t0: f64, t1: f64, samples: usize, tol: f64) -> f64 {
    traj.validate(p).unwrap();
    let mut worst = 0.0_f64;
    for i in 0..samples {
        let t = t0 + (t1 - t0) * i as f64 / (samples - 1) as f64;
        let s = traj.sample(p, t).unwrap();
        let r = residual(p, &s);
        worst = worst.max(r);
        assert!(r <= tol, "{name}: residual {r:e} at t = {t}");
    }
    eprintln!("{name}: largest residual {worst:.2e} over {samples} samples");
    worst
}

fn paper_trajectory() -> FlatTrajectory {
    FlatTrajectory::paper([2.0, 2.5, 1.5], [0.25, 0.2, 1.0 / 7.0], Vector3::new(2.74, 0.0, -3.27))
}

#[test]
fn the_paper_trajectory_satisfies_the_dynamics() {
    let sc = common::scenario("trajectory-2quad");
    check_along("paper trajectory, n = 5", &sc.system, &paper_trajectory(), 0.0, 10.0, 41, 1e-9);
}

fn moved(p: &SystemParams, eq: &Equilibrium, shift: Vector3<f64>, yaw: f64) -> Equilibrium {
    let positions: Vec<Vector3<f64>> = eq.quads.iter().map(|q| q.position + shift).collect();
    Equilibrium::from_positions(p, &positions, &vec![yaw; p.n_q()]).unwrap()
}

#[test]
fn transitions_between_formations_satisfy_the_dynamics() {
    for name in ["setpoint-2quad", "setpoint-3quad"] {
        let sc = common::scenario(name);
        let p = &sc.system;
        let a = sc.equilibrium.clone().unwrap();
        let b = moved(p, &a, Vector3::new(1.0, 0.5, 0.3), 0.4);
        for shape in [TransitionShape::Polynomial { smoothness: 24 }, TransitionShape::Gevrey] {
            let traj = FlatTrajectory::transition(p, &a, &b, 1.0, 8.0, shape);
            check_along(&format!("{name} {shape:?}"), p, &traj, 0.0, 10.0, 41, 1e-9);
        }
    }
}

#[test]
fn a_tethered_hose_follows_its_flat_tension() {
    let mut quad = common::paper_quad(6);
    quad.mass = 0.7;
    let p = SystemParams::new(SystemSpec {
        lengths: vec![0.15; 6],
        masses: vec![0.0, 0.05, 0.05, 0.05, 0.05, 0.05, 0.05],
        quadrotors: vec![quad],
        gravity: 9.81,
        tether: Some(Vector3::new(0.0, 0.0, 0.0)),
    })
    .unwrap();
    let sine = |amplitude, frequency, phase| Signal::Sine { amplitude, frequency, phase };
    let traj = FlatTrajectory {
        x0: VectorSignal::constant(Vector3::zeros()),
        tensions: vec![VectorSignal([
            Signal::Sum(vec![Signal::Constant(1.5), sine(0.3, 0.3, 0.0)]),
            sine(0.4, 0.2, 1.0),
            Signal::Sum(vec![Signal::Constant(2.0), sine(0.2, 0.25, 0.5)]),
        ])],
        yaws: vec![sine(0.3, 0.1, 0.0)],
    };
    check_along("tethered, n = 6", &p, &traj, 0.0, 10.0, 21, 1e-9);
}

/// Runs open loop with the flat feed-forward from the flat state at t = 0; returns the
/// largest deviation of every point from its flat position up to `check`, and the time the
/// deviation first exceeds 1 cm (up to `horizon`).
fn open_loop_deviation(p: &SystemParams, traj: &FlatTrajectory, check: f64, horizon: f64) -> (f64, f64) {
    use skyhose::sim::{Accuracy, RunSettings, run};
    let mut state = traj.sample(p, 0.0).unwrap().state();
    let mut law = |t: f64, _: &skyhose::model::State, out: &mut skyhose::model::Inputs| {
        *out = traj.sample(p, t).expect("trajectory validated").inputs();
    };
    let settings = RunSettings { duration: horizon, dt: 1e-3, sample_every: 10, accuracy: Accuracy::Default };
    let (mut early, mut left) = (0.0_f64, f64::INFINITY);
    let _ = run(p, ChainDynamics::new(), &mut state, &mut law, &[], &settings, |s| {
        let want = traj.sample(p, s.t).unwrap();
        let dev = s.state.positions(p).iter().zip(&want.x).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
        if s.t <= check + 1e-12 {
            early = early.max(dev);
        }
        if dev > 0.01 && left.is_infinite() {
            left = s.t;
        }
    });
    (early, left)
}

#[test]
fn open_loop_feed_forward_follows_the_flat_trajectory_until_the_instability_grows() {
    let sc = common::scenario("trajectory-2quad");
    let (early, left) = open_loop_deviation(&sc.system, &paper_trajectory(), 0.5, 10.0);
    eprintln!("paper trajectory open loop: max deviation over 0.5 s {early:.2e} m; leaves 1 cm at t = {left} s");
    assert!(early <= 1e-6, "{early:e}");
    let sc = common::scenario("setpoint-2quad");
    let a = sc.equilibrium.clone().unwrap();
    let b = moved(&sc.system, &a, Vector3::new(1.0, 0.5, 0.3), 0.4);
    let traj = FlatTrajectory::transition(&sc.system, &a, &b, 0.0, 8.0, TransitionShape::Polynomial { smoothness: 24 });
    let (early, left) = open_loop_deviation(&sc.system, &traj, 0.5, 10.0);
    eprintln!(
        "setpoint-2quad transition open loop: max deviation over 0.5 s {early:.2e} m; leaves 1 cm at t = {left} s"
    );
    assert!(early <= 1e-6, "{early:e}");
}

#[test]
fn trajectories_that_are_not_smooth_enough_are_rejected() {
    use skyhose::flatness::{Piece, TrajectoryError};
    let sc = common::scenario("setpoint-2quad");
    let p = &sc.system;
    let a = sc.equilibrium.clone().unwrap();
    let b = moved(p, &a, Vector3::new(1.0, 0.0, 0.0), 0.0);
    let rough = FlatTrajectory::transition(p, &a, &b, 0.0, 8.0, TransitionShape::Polynomial { smoothness: 5 });
    let e = rough.validate(p).unwrap_err();
    assert!(matches!(e, TrajectoryError::NotSmooth { got: 5, needed: 22, .. }), "{e}");
    assert!(e.to_string().contains("x0.x") && e.to_string().contains("22"), "{e}");
    // A polynomial path with a kink (continuous value, jumping slope) at t = 2.
    let mut kinked = FlatTrajectory::hold(p, &a);
    kinked.x0.0[0] = Signal::Piecewise(vec![
        Piece { start: 0.0, coefficients: vec![0.0, 0.1] },
        Piece { start: 2.0, coefficients: vec![0.2, 0.0] },
    ]);
    let e = kinked.validate(p).unwrap_err();
    assert!(matches!(e, TrajectoryError::NotSmooth { got: 0, .. }), "{e}");
    // A jump is an error of its own.
    kinked.x0.0[0] = Signal::Piecewise(vec![
        Piece { start: 0.0, coefficients: vec![0.0] },
        Piece { start: 2.0, coefficients: vec![1.0] },
    ]);
    assert!(kinked.validate(p).unwrap_err().to_string().contains("jumps at t = 2"));
    // Smooth pieces (the same polynomial continued) pass.
    kinked.x0.0[0] = Signal::Piecewise(vec![
        Piece { start: 0.0, coefficients: vec![0.0, 0.1, 0.01] },
        Piece { start: 2.0, coefficients: vec![0.24, 0.14, 0.01] },
    ]);
    kinked.validate(p).unwrap();
    // Wrong number of outputs.
    let mut short = FlatTrajectory::hold(p, &a);
    short.tensions.clear();
    assert!(matches!(short.validate(p), Err(TrajectoryError::Count { field: "tensions", expected: 1, got: 0 })));
}

#[test]
fn a_slack_tension_is_a_singularity_not_a_panic() {
    let sc = common::scenario("trajectory-2quad");
    let traj = FlatTrajectory::paper([2.0, 2.5, 1.5], [0.25, 0.2, 1.0 / 7.0], Vector3::zeros());
    let e = traj.sample(&sc.system, 1.0).unwrap_err();
    assert!(e.to_string().contains("T_1 = 0"), "{e}");
}
