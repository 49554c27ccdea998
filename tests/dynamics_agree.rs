//! The two formulations of the equations of motion agree: the paper's dense mass matrix
//! (eq. dyn_q) and the O(n) tension chain.
#![allow(non_snake_case)]

mod common;

use common::{Rng, random_inputs, random_state, random_system};
use nalgebra::Vector3;
use skyhose::model::{
    Accelerations, ChainDynamics, DenseDynamics, Dynamics, Solve, SystemParams, link_tensions, point_forces,
};

fn attachment_sets(n: usize) -> Vec<(Vec<usize>, bool)> {
    let mut sets = vec![(vec![n], false), (vec![0, n], false), (vec![n], true), (vec![0, n], true)];
    if n >= 2 {
        sets.push((vec![0, n / 2, n], false));
        sets.push((vec![0, n / 2, n], true));
    }
    sets
}

fn flat(a: &Accelerations) -> Vec<f64> {
    let mut v: Vec<f64> = a.v0_dot.iter().copied().collect();
    for w in a.omega_dot.iter().chain(&a.Omega_dot) {
        v.extend(w.iter());
    }
    v
}

fn evaluate(
    p: &SystemParams,
    d: &mut dyn Dynamics,
    s: &skyhose::model::State,
    u: &[Vector3<f64>],
    M: &[Vector3<f64>],
) -> Accelerations {
    let mut acc = Accelerations::zeros(p);
    assert_eq!(d.accelerations(p, s, u, M, &mut acc), Solve::Solved);
    acc
}

#[test]
fn dense_and_chain_formulations_agree_on_random_states() {
    let mut rng = Rng::new(2020);
    let mut worst = 0.0_f64;
    for n in [1, 2, 5, 10, 50] {
        for (attach, tether) in attachment_sets(n) {
            let p = random_system(&mut rng, n, &attach, tether);
            for _ in 0..5 {
                let s = random_state(&mut rng, &p);
                let inputs = random_inputs(&mut rng, &p);
                let mut u = vec![Vector3::zeros(); n + 1];
                point_forces(&p, &s, &inputs, &[], &mut u);
                let a = evaluate(&p, &mut DenseDynamics::new(), &s, &u, &inputs.M);
                let b = evaluate(&p, &mut ChainDynamics::new(), &s, &u, &inputs.M);
                let (fa, fb) = (flat(&a), flat(&b));
                let scale = fa.iter().fold(0.0_f64, |m, v| m.max(v.abs())).max(1.0);
                let err = fa.iter().zip(&fb).fold(0.0_f64, |m, (x, y)| m.max((x - y).abs())) / scale;
                worst = worst.max(err);
                assert!(err <= 1e-9, "n = {n}, I = {attach:?}, tethered = {tether}: relative difference {err:e}");
                if tether {
                    assert_eq!(a.v0_dot, Vector3::zeros());
                    assert_eq!(b.v0_dot, Vector3::zeros());
                }
            }
        }
    }
    eprintln!("largest relative difference: {worst:e}");
}

#[test]
fn both_formulations_expose_the_same_link_tensions() {
    let mut rng = Rng::new(7);
    for (n, attach, tether) in [(10, vec![0, 10], false), (6, vec![0, 3, 6], false), (4, vec![4], true)] {
        let p = random_system(&mut rng, n, &attach, tether);
        let s = random_state(&mut rng, &p);
        let inputs = random_inputs(&mut rng, &p);
        let mut u = vec![Vector3::zeros(); n + 1];
        point_forces(&p, &s, &inputs, &[], &mut u);
        let a = evaluate(&p, &mut DenseDynamics::new(), &s, &u, &inputs.M);
        let mut chain = ChainDynamics::new();
        let b = evaluate(&p, &mut chain, &s, &u, &inputs.M);
        let Ta = link_tensions(&p, &s, &u, &a);
        let Tb = link_tensions(&p, &s, &u, &b);
        for i in 0..n {
            let tau = chain.tensions()[i];
            let scale = tau.abs().max(1.0);
            // Links carry force along themselves only: T_i = τ_i q_i.
            assert!((Ta[i] - s.q[i] * tau).norm() <= 1e-8 * scale, "link {}: {:?} vs {}", i + 1, Ta[i], tau);
            assert!((Tb[i] - s.q[i] * tau).norm() <= 1e-8 * scale);
        }
    }
}

#[test]
fn a_hanging_hose_at_rest_has_no_acceleration_in_either_formulation() {
    // Independent check of the statics: the equilibrium solver's shape and thrusts.
    for name in common::SHIPPED {
        let sc = common::scenario(name);
        let eq = sc.equilibrium.clone().unwrap();
        let p = &sc.system;
        let s = eq.state(p);
        let inputs = eq.inputs();
        let mut u = vec![Vector3::zeros(); p.n() + 1];
        point_forces(p, &s, &inputs, &[], &mut u);
        for d in [&mut DenseDynamics::new() as &mut dyn Dynamics, &mut ChainDynamics::new()] {
            let a = evaluate(p, d, &s, &u, &inputs.M);
            let worst = flat(&a).iter().fold(0.0_f64, |m, v| m.max(v.abs()));
            assert!(worst < 1e-10, "{name}: |acceleration| = {worst:e}");
        }
    }
}
