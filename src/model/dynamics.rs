//! The equations of motion (eq. dyn_pos – dyn_R) behind one trait, with two independent
//! formulations: [`super::DenseDynamics`] (the paper's mass matrix, the readable reference)
//! and [`super::ChainDynamics`] (link tensions, linear in n).
#![allow(non_snake_case)]

use nalgebra::Vector3;

use super::{State, SystemParams};

/// Time derivatives of the velocity part of the state. (The configuration part is given by
/// the state itself: ẋ_0 = v_0, q̇_i = ω_i × q_i, Ṙ_j = R_j Ω_j^×.)
#[derive(Debug, Clone, PartialEq)]
pub struct Accelerations {
    /// v̇_0 (zero when tethered).
    pub v0_dot: Vector3<f64>,
    /// ω̇_i, `[i - 1]` for link i.
    pub omega_dot: Vec<Vector3<f64>>,
    /// Ω̇_j, in the order of [`SystemParams::quads`].
    pub Omega_dot: Vec<Vector3<f64>>,
}

impl Accelerations {
    /// Zeroed accelerations sized for `p`.
    pub fn zeros(p: &SystemParams) -> Self {
        Self {
            v0_dot: Vector3::zeros(),
            omega_dot: vec![Vector3::zeros(); p.n()],
            Omega_dot: vec![Vector3::zeros(); p.n_q()],
        }
    }
}

/// Outcome of a dynamics evaluation: a numeric status, not an error.
#[must_use]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Solve {
    /// The accelerations were written.
    Solved,
    /// The linear system was singular or produced non-finite numbers; the output is not valid.
    Singular,
}

/// A formulation of the equations of motion. `u` are the net point forces of
/// [`super::point_forces`] (k ∈ {0..n}), `M` the quadrotor moments.
pub trait Dynamics {
    /// Writes v̇_0, ω̇_i and Ω̇_j for `state` under `u` and `M`.
    fn accelerations(
        &mut self,
        p: &SystemParams,
        state: &State,
        u: &[Vector3<f64>],
        M: &[Vector3<f64>],
        out: &mut Accelerations,
    ) -> Solve;
}

/// Ω̇_j = J_j⁻¹ (M_j − Ω_j × J_j Ω_j) (eq. dyn_R), shared by both formulations.
pub fn rotational(p: &SystemParams, state: &State, M: &[Vector3<f64>], Omega_dot: &mut [Vector3<f64>]) {
    for (j, quad) in p.quads().iter().enumerate() {
        let W = state.Omega[j];
        Omega_dot[j] = quad.J_inv * (M[j] - W.cross(&(quad.J * W)));
    }
}

/// Point accelerations a_k = a_0 + Σ_{i ≤ k} l_i q̈_i with q̈_i = ω̇_i × q_i − |ω_i|² q_i.
pub fn point_accelerations(p: &SystemParams, state: &State, acc: &Accelerations) -> Vec<Vector3<f64>> {
    let mut a = Vec::with_capacity(p.n() + 1);
    a.push(acc.v0_dot);
    for i in 0..p.n() {
        let (q, w) = (state.q[i], state.omega[i]);
        let q_ddot = acc.omega_dot[i].cross(&q) - q * w.norm_squared();
        let next = a[i] + q_ddot * p.l(i + 1);
        a.push(next);
    }
    a
}

/// Link tension vectors T_i, i ∈ {1..n} (`[i - 1]`): the force link i exerts on point i−1
/// (it exerts −T_i on point i), from m̄_k a_k = u_k + T_{k+1} − T_k with T_{n+1} = 0.
/// The scalar tension is T_i · q_i (positive when the link pulls).
pub fn link_tensions(p: &SystemParams, state: &State, u: &[Vector3<f64>], acc: &Accelerations) -> Vec<Vector3<f64>> {
    let a = point_accelerations(p, state, acc);
    let n = p.n();
    let mut T = vec![Vector3::zeros(); n];
    let mut next = Vector3::zeros();
    for k in (1..=n).rev() {
        T[k - 1] = next + u[k] - a[k] * p.m_bar()[k];
        next = T[k - 1];
    }
    T
}
