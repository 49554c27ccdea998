//! Cost and round-off of the flatness map versus n.

use std::time::Duration;

use nalgebra::Vector3;

use super::{time_per_call, two_quad_system};
use crate::flatness::{Equilibrium, FlatTrajectory, TransitionShape, required_order};
use crate::model::{Accelerations, ChainDynamics, Dynamics, SystemParams, point_forces};

/// One row of the flatness benchmark.
#[derive(Debug, Clone)]
pub struct FlatnessRow {
    /// Links.
    pub n: usize,
    /// Jet order used.
    pub order: usize,
    /// One flatness sample.
    pub sample: Duration,
    /// Largest dynamics residual along the paper's trajectory \[SI\].
    pub residual: f64,
    /// Largest residual along a 1 m move in 4 s, Gevrey step.
    pub residual_gevrey: f64,
    /// Largest residual along the same move, polynomial step of smoothness = the order.
    pub residual_polynomial: f64,
}

/// A formation move of the two-quadrotor hose by (1, 0.5, 0.3) m in 4 s starting at t = 1.
pub fn transition_like(n: usize, shape: TransitionShape) -> (SystemParams, FlatTrajectory) {
    let (p, _, _) = two_quad_system(n, 1.0, 1.0);
    let at = |shift: Vector3<f64>| {
        let positions = [shift, Vector3::new(0.6, 0.0, 0.0) + shift];
        Equilibrium::from_positions(&p, &positions, &[0.0, 0.0]).expect("reachable")
    };
    let traj = FlatTrajectory::transition(&p, &at(Vector3::zeros()), &at(Vector3::new(1.0, 0.5, 0.3)), 1.0, 4.0, shape);
    (p, traj)
}

/// The paper's trajectory on a 1 m / 1 kg hose of `n` links (quadrotors at both ends).
pub fn paper_like(n: usize) -> (SystemParams, FlatTrajectory) {
    let (p, _, _) = two_quad_system(n, 1.0, 1.0);
    let traj = FlatTrajectory::paper([2.0, 2.5, 1.5], [0.25, 0.2, 1.0 / 7.0], Vector3::new(2.74, 0.0, -3.27));
    (p, traj)
}

/// Largest |dynamics(flat state, flat inputs) − flat accelerations| over `samples` times in
/// [0, 10] s (the chain formulation).
pub fn residual_along(p: &SystemParams, traj: &FlatTrajectory, samples: usize) -> f64 {
    let mut worst = 0.0_f64;
    let mut u = vec![Vector3::zeros(); p.n() + 1];
    for i in 0..samples {
        let t = 10.0 * i as f64 / samples as f64;
        let Ok(s) = traj.sample(p, t) else { return f64::INFINITY };
        let (state, inputs, want) = (s.state(), s.inputs(), s.accelerations());
        point_forces(p, &state, &inputs, &[], &mut u);
        let mut got = Accelerations::zeros(p);
        let _ = ChainDynamics::new().accelerations(p, &state, &u, &inputs.M, &mut got);
        let e = std::iter::once((got.v0_dot - want.v0_dot).norm())
            .chain(got.omega_dot.iter().zip(&want.omega_dot).map(|(a, b)| (a - b).norm()))
            .chain(got.Omega_dot.iter().zip(&want.Omega_dot).map(|(a, b)| (a - b).norm()))
            .fold(0.0, f64::max);
        worst = worst.max(if e.is_finite() { e } else { f64::INFINITY });
    }
    worst
}

/// Measures the flatness map for each n.
pub fn flatness_table(ns: &[usize]) -> Vec<FlatnessRow> {
    ns.iter()
        .map(|&n| {
            let (p, traj) = paper_like(n);
            let sample = time_per_call(|| {
                let _ = std::hint::black_box(traj.sample(&p, std::hint::black_box(1.3)));
            });
            let order = required_order(&p);
            let (pg, gevrey) = transition_like(n, TransitionShape::Gevrey);
            let (pp, poly) = transition_like(n, TransitionShape::Polynomial { smoothness: order });
            FlatnessRow {
                n,
                order,
                sample,
                residual: residual_along(&p, &traj, 20),
                residual_gevrey: residual_along(&pg, &gevrey, 40),
                residual_polynomial: residual_along(&pp, &poly, 40),
            }
        })
        .collect()
}

/// The table as printed by `skyhose bench flatness`.
pub fn flatness_report(rows: &[FlatnessRow]) -> String {
    use std::fmt::Write;
    let mut out = String::from("flatness map on a 1 m / 1 kg hose of n links, quadrotors at both ends, one core\n");
    let _ = writeln!(
        out,
        "{:>6} {:>7} {:>12} {:>16} {:>18} {:>18}",
        "n", "order", "sample us", "residual paper", "residual gevrey", "residual poly"
    );
    for r in rows {
        let _ = writeln!(
            out,
            "{:>6} {:>7} {:>12.2} {:>16.2e} {:>18.2e} {:>18.2e}",
            r.n,
            r.order,
            r.sample.as_secs_f64() * 1e6,
            r.residual,
            r.residual_gevrey,
            r.residual_polynomial
        );
    }
    out.push_str("residual: largest |dynamics(flat state, flat inputs) - flat accelerations| [SI] along 10 s;\n");
    out.push_str("gevrey/poly: a 1 m formation move in 4 s with that transition shape\n");
    out
}
