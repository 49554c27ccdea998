//! Analytic cases: a spherical pendulum, momentum in zero gravity, free fall.
#![allow(non_snake_case)]

mod common;

use std::f64::consts::PI;

use common::{Rng, paper_quad, random_state, random_system};
use nalgebra::Vector3;
use skyhose::model::{
    Accelerations, ChainDynamics, DenseDynamics, Dynamics, Inputs, Solve, State, SystemParams, SystemSpec, energy,
    point_accelerations, point_forces,
};
use skyhose::sim::{Accuracy, RunSettings, run_open_loop};

/// A tethered single link with a (thrustless) quadrotor's mass at its end.
fn pendulum(l: f64) -> SystemParams {
    let mut bob = paper_quad(1);
    bob.mass = 0.5;
    SystemParams::new(SystemSpec {
        lengths: vec![l],
        masses: vec![0.0, 0.1],
        quadrotors: vec![bob],
        gravity: 9.81,
        tether: Some(Vector3::new(0.0, 0.0, 2.0)),
    })
    .unwrap()
}

#[test]
fn tethered_single_link_is_a_spherical_pendulum() {
    let (l, theta0): (f64, f64) = (0.7, 0.01);
    let p = pendulum(l);
    let mut s = State::hanging_straight(&p, Vector3::zeros());
    s.q[0] = Vector3::new(theta0.sin(), 0.0, -theta0.cos());
    // Period of a plane pendulum of amplitude θ0: 2π√(l/g) (1 + θ0²/16 + …).
    let expected = 2.0 * PI * (l / p.g()).sqrt() * (1.0 + theta0 * theta0 / 16.0);
    let settings = RunSettings { duration: 6.0, dt: 1e-3, sample_every: 1, accuracy: Accuracy::Default };
    let mut crossings = Vec::new();
    let mut last: Option<(f64, f64)> = None;
    let _ = run_open_loop(&p, ChainDynamics::new(), &mut s, &Inputs::zeros(1), &[], &settings, |sample| {
        let x = sample.state.q[0].x;
        if let Some((t0, x0)) = last {
            if x0 > 0.0 && x <= 0.0 {
                crossings.push(t0 + (sample.t - t0) * x0 / (x0 - x));
            }
        }
        last = Some((sample.t, x));
    });
    assert!(crossings.len() >= 3, "{crossings:?}");
    let period = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
    let rel = (period - expected).abs() / expected;
    eprintln!("pendulum period {period:.9} s, expected {expected:.9} s, relative error {rel:.2e}");
    assert!(rel <= 1e-4, "{rel:e}");
}

#[test]
fn momentum_is_conserved_in_zero_gravity() {
    let mut rng = Rng::new(99);
    for (n, attach) in [(5, vec![0, 5]), (10, vec![0, 5, 10]), (3, vec![3])] {
        let p = random_system(&mut rng, n, &attach, false);
        let mut s = random_state(&mut rng, &p);
        // Zero gravity: an external field cancelling gravity exactly on every point.
        let anti_gravity: Vec<Vector3<f64>> = p.m_bar().iter().map(|m| Vector3::new(0.0, 0.0, m * p.g())).collect();
        let (P0, L0) = (energy::linear_momentum(&p, &s), energy::angular_momentum(&p, &s));
        let settings = RunSettings { duration: 2.0, dt: 2.5e-4, sample_every: 4, accuracy: Accuracy::Reference };
        let (mut dP, mut dL) = (0.0_f64, 0.0_f64);
        let _ =
            run_open_loop(&p, ChainDynamics::new(), &mut s, &Inputs::zeros(p.n_q()), &anti_gravity, &settings, |x| {
                dP = dP.max((energy::linear_momentum(&p, x.state) - P0).norm());
                dL = dL.max((energy::angular_momentum(&p, x.state) - L0).norm());
            });
        eprintln!("n = {n}: |P| = {:.3}, |L| = {:.3}, max |dP| = {dP:.2e}, max |dL| = {dL:.2e}", P0.norm(), L0.norm());
        assert!(dP <= 1e-10 * P0.norm().max(1.0), "linear momentum drift {dP:e}");
        assert!(dL <= 1e-10 * L0.norm().max(1.0), "angular momentum drift {dL:e}");
    }
}

#[test]
fn a_hose_without_thrust_falls_with_its_centre_of_mass_at_minus_g() {
    let mut rng = Rng::new(5);
    let p = random_system(&mut rng, 8, &[0, 4, 8], false);
    let s = random_state(&mut rng, &p);
    let inputs = Inputs { f: vec![0.0; 3], M: vec![Vector3::zeros(); 3] };
    let mut u = vec![Vector3::zeros(); p.n() + 1];
    point_forces(&p, &s, &inputs, &[], &mut u);
    for d in [&mut DenseDynamics::new() as &mut dyn Dynamics, &mut ChainDynamics::new()] {
        let mut acc = Accelerations::zeros(&p);
        assert_eq!(d.accelerations(&p, &s, &u, &inputs.M, &mut acc), Solve::Solved);
        let a = point_accelerations(&p, &s, &acc);
        let a_com: Vector3<f64> = a.iter().zip(p.m_bar()).map(|(a, m)| a * *m).sum::<Vector3<f64>>() / p.total_mass();
        assert!((a_com + Vector3::z() * p.g()).norm() < 1e-12, "{a_com:?}");
    }
    // Integrated: the centre of mass follows x_c(0) + v_c(0) t − ½ g t² e3.
    let (x_c0, v_c0) = (energy::centre_of_mass(&p, &s), energy::linear_momentum(&p, &s) / p.total_mass());
    let mut end = s.clone();
    let t = 1.5;
    let settings = RunSettings { duration: t, dt: 1e-3, sample_every: usize::MAX, accuracy: Accuracy::Reference };
    let _ = run_open_loop(&p, ChainDynamics::new(), &mut end, &inputs, &[], &settings, |_| {});
    let expected = x_c0 + v_c0 * t - Vector3::z() * (0.5 * p.g() * t * t);
    let err = (energy::centre_of_mass(&p, &end) - expected).norm();
    eprintln!("free fall: centre-of-mass error after {t} s = {err:.2e} m");
    assert!(err < 1e-10, "{err:e}");
}
