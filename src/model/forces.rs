//! Inputs of the team and the net external force on every point of the hose.
#![allow(non_snake_case)]

use nalgebra::Vector3;

use super::{State, SystemParams};

/// Per-quadrotor inputs, in the order of [`SystemParams::quads`]: thrust f_j \[N\] along the
/// body axis R_j e3, moment M_j \[N m\] in the body frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Inputs {
    /// Thrusts f_j.
    pub f: Vec<f64>,
    /// Moments M_j.
    pub M: Vec<Vector3<f64>>,
}

impl Inputs {
    /// Zero thrust and moment for every quadrotor.
    pub fn zeros(n_q: usize) -> Self {
        Self { f: vec![0.0; n_q], M: vec![Vector3::zeros(); n_q] }
    }

    /// Whether every input is finite.
    pub fn is_finite(&self) -> bool {
        self.f.iter().all(|f| f.is_finite()) && self.M.iter().all(|m| m.iter().all(|c| c.is_finite()))
    }
}

/// Writes u_k = −m̄_k g e3 + f_k R_k e3 1_I(k) + F_ext,k for k ∈ {0..n} (the paper's u_k,
/// plus an optional external force per point such as wind or ground contact; `external` may
/// be empty).
pub fn point_forces(
    p: &SystemParams,
    state: &State,
    inputs: &Inputs,
    external: &[Vector3<f64>],
    u: &mut [Vector3<f64>],
) {
    debug_assert_eq!(u.len(), p.n() + 1);
    let g = p.g();
    for (k, (uk, m)) in u.iter_mut().zip(p.m_bar()).enumerate() {
        *uk = Vector3::new(0.0, 0.0, -m * g);
        if let Some(ext) = external.get(k) {
            *uk += ext;
        }
    }
    for (j, quad) in p.quads().iter().enumerate() {
        u[quad.index] += state.R[j].column(2) * inputs.f[j];
    }
}
