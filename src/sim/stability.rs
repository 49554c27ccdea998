//! A step size the explicit integrator can take for a given hose.
//!
//! The stiffest motion of a hanging hose is the zig-zag mode of its point masses under link
//! tension. By Gershgorin's bound on the transverse stiffness, its frequency satisfies
//! ω_max² ≤ max_k 2 (τ_k / l_k + τ_{k+1} / l_{k+1}) / m̄_k. RK4 is stable for |h ω| < 2√2 on
//! the imaginary axis; [`stable_step`] keeps h ω_max ≤ [`H_OMEGA_MAX`].

use nalgebra::Vector3;

use crate::model::{Accelerations, ChainDynamics, Dynamics, Inputs, Solve, State, SystemParams, point_forces};

/// Bound on h ω_max: well inside RK4's stability interval (2√2) so the stiffest modes are
/// also resolved (RK4's amplitude error per step at h ω = 1 is about 1.4e-3).
pub const H_OMEGA_MAX: f64 = 1.0;

/// Upper bound on the hose's highest natural frequency at `state` under `inputs` \[rad/s\].
pub fn highest_frequency(p: &SystemParams, state: &State, inputs: &Inputs) -> f64 {
    let mut u = vec![Vector3::zeros(); p.n() + 1];
    point_forces(p, state, inputs, &[], &mut u);
    let mut chain = ChainDynamics::new();
    let mut acc = Accelerations::zeros(p);
    if chain.accelerations(p, state, &u, &inputs.M, &mut acc) == Solve::Singular {
        return f64::INFINITY;
    }
    let tau = chain.tensions();
    let n = p.n();
    let mut worst = 0.0_f64;
    for k in 0..=n {
        let below = if k > 0 { tau[k - 1].abs() / p.l(k) } else { 0.0 };
        let above = if k < n { tau[k].abs() / p.l(k + 1) } else { 0.0 };
        let fixed = k == 0 && p.is_tethered();
        if !fixed {
            worst = worst.max(2.0 * (below + above) / p.m_bar()[k]);
        }
    }
    worst.sqrt()
}

/// The largest step ≤ `max_dt` with h ω_max ≤ [`H_OMEGA_MAX`] (an estimate at `state`).
pub fn stable_step(p: &SystemParams, state: &State, inputs: &Inputs, max_dt: f64) -> f64 {
    let w = highest_frequency(p, state, inputs);
    if w.is_finite() && w > 0.0 { max_dt.min(H_OMEGA_MAX / w) } else { max_dt }
}
