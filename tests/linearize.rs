//! The analytic variation linearisation against a numerical Jacobian of the nonlinear model
//! (through the other dynamics formulation), and the invariance of the constraint.
#![allow(non_snake_case)]

mod common;

use nalgebra::DMatrix;
use skyhose::flatness::{FlatSample, FlatTrajectory};
use skyhose::linearize::{constraint_rate_check, linearize, numeric_jacobian, pbh_margin, reduce};
use skyhose::model::SystemParams;

fn relative(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    (a - b).norm() / b.norm().max(1e-300)
}

fn compare(name: &str, p: &SystemParams, d: &FlatSample) {
    let lin = linearize(p, d);
    let (An, Bn) = numeric_jacobian(p, d).unwrap();
    let T = reduce(&lin, d, None).T;
    let ea = relative(&(&lin.A * &T), &(&An * &T));
    let eb = relative(&lin.B, &Bn);
    eprintln!("{name}: relative difference on the admissible subspace: A {ea:.2e}, B {eb:.2e}");
    assert!(ea <= 1e-6 && eb <= 1e-6, "{name}: A {ea:e}, B {eb:e}");
    // The constraint's null space is what T spans.
    assert!((&lin.C * &T).norm() < 1e-12);
}

#[test]
fn analytic_matches_numeric_at_the_setpoint() {
    let sc = common::scenario("setpoint-2quad");
    let d = sc.trajectory.as_ref().unwrap().sample(&sc.system, 0.0).unwrap();
    compare("setpoint-2quad", &sc.system, &d);
    let sc = common::scenario("setpoint-3quad");
    let d = sc.trajectory.as_ref().unwrap().sample(&sc.system, 0.0).unwrap();
    compare("setpoint-3quad", &sc.system, &d);
}

#[test]
fn analytic_matches_numeric_along_the_trajectory() {
    let sc = common::scenario("trajectory-2quad");
    let traj: &FlatTrajectory = sc.trajectory.as_ref().unwrap();
    for t in [0.0, 1.3, 4.1, 7.7] {
        let d = traj.sample(&sc.system, t).unwrap();
        compare(&format!("trajectory-2quad at t = {t}"), &sc.system, &d);
    }
}

#[test]
fn the_linear_flow_preserves_the_constraint() {
    for name in ["setpoint-2quad", "trajectory-2quad"] {
        let sc = common::scenario(name);
        let traj = sc.trajectory.as_ref().unwrap();
        for t in [0.5, 3.0] {
            let worst = constraint_rate_check(&sc.system, traj, t);
            eprintln!("{name} at t = {t}: |d/dt (C dx)| on the admissible subspace {worst:.2e}");
            assert!(worst < 1e-7, "{worst:e}");
        }
    }
}

#[test]
fn the_reduced_setpoint_systems_are_controllable() {
    for name in ["setpoint-2quad", "setpoint-3quad"] {
        let sc = common::scenario(name);
        let d = sc.trajectory.as_ref().unwrap().sample(&sc.system, 0.0).unwrap();
        let lin = linearize(&sc.system, &d);
        let r = reduce(&lin, &d, None);
        assert_eq!(r.A.nrows(), 6 + 4 * sc.system.n() + 6 * sc.system.n_q());
        let (margin, at) = pbh_margin(&r.A, &r.B);
        eprintln!("{name}: PBH margin {margin:.2e} (at eigenvalue {at})");
        assert!(margin > 1e-8, "{name}: uncontrollable mode at {at}");
        // The full redundant system is not: the constraint directions are uncontrollable.
        let (full, _) = pbh_margin(&lin.A, &lin.B);
        assert!(full < 1e-10, "{name}: full system margin {full:e}");
    }
}
