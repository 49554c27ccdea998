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
