//! Conservation laws and the integrator's order on the shipped systems.

mod common;

use nalgebra::Vector3;
use skyhose::bench::thrust_forces;
use skyhose::model::{ChainDynamics, State, energy};
use skyhose::sim::{Accuracy, ORDER, RunOutcome, RunSettings, run_open_loop};

/// Largest |E(t) − E(0)| / (m g L) over a run, E = 𝒯 + 𝒰 + potential of the constant thrusts
/// (M = 0 and Ω = 0 keep every R_j, hence every thrust vector, constant).
fn energy_drift(name: &str, accuracy: Accuracy) -> f64 {
    let mut sc = common::scenario(name);
    // Constant thrust vectors: no moments and no body rates, so every R_j stays put.
    sc.initial.Omega.iter_mut().for_each(|w| *w = Vector3::zeros());
    sc.inputs.M.iter_mut().for_each(|m| *m = Vector3::zeros());
    let p = &sc.system;
    let forces = thrust_forces(p, &sc.initial, &sc.inputs);
    let total = |s: &State| energy::total(p, s) + energy::constant_force_potential(p, s, &forces);
    let e0 = total(&sc.initial);
    let mut worst = 0.0_f64;
    let settings = RunSettings { duration: 10.0, dt: sc.run.dt, sample_every: 10, accuracy };
    let mut s = sc.initial.clone();
    let outcome = run_open_loop(p, ChainDynamics::new(), &mut s, &sc.inputs, &[], &settings, |sample| {
        worst = worst.max((total(sample.state) - e0).abs());
    });
    assert_eq!(outcome, RunOutcome::Completed { steps: 10_000 });
    worst / energy::energy_scale(p)
}

#[test]
fn energy_is_conserved_at_the_default_step() {
    for name in common::SHIPPED {
        let drift = energy_drift(name, Accuracy::Default);
        eprintln!("{name}: relative energy drift over 10 s at dt = 1 ms: {drift:.3e}");
        assert!(drift <= 1e-6, "{name}: {drift:e}");
    }
}

#[test]
fn energy_is_conserved_in_the_reference_mode() {
    for name in common::SHIPPED {
        let drift = energy_drift(name, Accuracy::Reference);
        eprintln!("{name}: relative energy drift over 10 s, reference mode: {drift:.3e}");
        assert!(drift <= 1e-10, "{name}: {drift:e}");
    }
}

fn positions_after(name: &str, duration: f64, dt: f64, accuracy: Accuracy) -> Vec<Vector3<f64>> {
    let sc = common::scenario(name);
    let settings = RunSettings { duration, dt, sample_every: usize::MAX, accuracy };
    let mut s = sc.initial.clone();
    let _ = run_open_loop(&sc.system, ChainDynamics::new(), &mut s, &sc.inputs, &[], &settings, |_| {});
    s.positions(&sc.system)
}

fn max_distance(a: &[Vector3<f64>], b: &[Vector3<f64>]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).norm()).fold(0.0, f64::max)
}

#[test]
fn measured_convergence_order_matches_the_design_order() {
    for name in common::SHIPPED {
        let t = 1.0;
        let reference = positions_after(name, t, 1e-3 / 4.0, Accuracy::Reference);
        let errors: Vec<f64> = [8e-3, 4e-3, 2e-3]
            .iter()
            .map(|&h| max_distance(&positions_after(name, t, h, Accuracy::Default), &reference))
            .collect();
        for w in errors.windows(2) {
            let order = (w[0] / w[1]).log2();
            eprintln!("{name}: errors {:.3e} -> {:.3e}, order {order:.3}", w[0], w[1]);
            assert!((order - ORDER as f64).abs() <= 0.3, "{name}: measured order {order}");
        }
    }
}

#[test]
fn constraints_hold_to_round_off_over_ten_seconds() {
    let mut rng = common::Rng::new(11);
    for name in common::SHIPPED {
        let mut sc = common::scenario(name);
        // Spin the quadrotors and drive them with moments so that R really moves.
        for j in 0..sc.system.n_q() {
            sc.initial.Omega[j] = rng.vector(3.0);
            sc.inputs.M[j] = rng.vector(0.02);
        }
        let settings = RunSettings { duration: 10.0, dt: sc.run.dt, sample_every: 1, accuracy: Accuracy::Default };
        let mut worst = skyhose::model::ConstraintResiduals::default();
        let mut s = sc.initial.clone();
        let _ = run_open_loop(&sc.system, ChainDynamics::new(), &mut s, &sc.inputs, &[], &settings, |sample| {
            let r = sample.state.residuals();
            worst.unit_q = worst.unit_q.max(r.unit_q);
            worst.tangent_omega = worst.tangent_omega.max(r.tangent_omega);
            worst.orthogonal_R = worst.orthogonal_R.max(r.orthogonal_R);
        });
        eprintln!("{name}: {worst:?}");
        assert!(worst.max() <= 1e-12, "{name}: {worst:?}");
    }
}
