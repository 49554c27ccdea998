//! The state on R³ × (S²)ⁿ × SO(3)^{n_Q} and what is derived from it.
#![allow(non_snake_case)]

use nalgebra::{Matrix3, Vector3};

use super::SystemParams;
use crate::math::so3;

/// State of hose and team: x_0, v_0; per link q_i ∈ S², ω_i ⊥ q_i; per quadrotor R_j, Ω_j
/// (body frame). Vectors over links are indexed `[i - 1]` for link i; vectors over
/// quadrotors follow [`SystemParams::quads`].
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    /// Start of the hose x_0 \[m\] (fixed when tethered).
    pub x0: Vector3<f64>,
    /// v_0 \[m/s\] (zero when tethered).
    pub v0: Vector3<f64>,
    /// Link directions q_i = (x_i − x_{i−1}) / l_i.
    pub q: Vec<Vector3<f64>>,
    /// Link angular velocities ω_i (q̇_i = ω_i × q_i) \[rad/s\].
    pub omega: Vec<Vector3<f64>>,
    /// Quadrotor attitudes R_j (body to world).
    pub R: Vec<Matrix3<f64>>,
    /// Quadrotor body rates Ω_j \[rad/s\].
    pub Omega: Vec<Vector3<f64>>,
}

/// Constraint residuals of a state: how far it is from the manifold.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ConstraintResiduals {
    /// max_i | |q_i| − 1 |.
    pub unit_q: f64,
    /// max_i |q_i · ω_i| \[rad/s\].
    pub tangent_omega: f64,
    /// max_j ‖R_jᵀ R_j − I‖.
    pub orthogonal_R: f64,
}

impl ConstraintResiduals {
    /// The largest of the three.
    pub fn max(&self) -> f64 {
        self.unit_q.max(self.tangent_omega).max(self.orthogonal_R)
    }
}

impl State {
    /// A hose hanging straight down from `x0` at rest, quadrotors level.
    pub fn hanging_straight(p: &SystemParams, x0: Vector3<f64>) -> Self {
        let n = p.n();
        Self {
            x0: p.tether().unwrap_or(x0),
            v0: Vector3::zeros(),
            q: vec![-Vector3::z(); n],
            omega: vec![Vector3::zeros(); n],
            R: vec![Matrix3::identity(); p.n_q()],
            Omega: vec![Vector3::zeros(); p.n_q()],
        }
    }

    /// Point positions x_k = x_0 + Σ_{i ≤ k} l_i q_i (eq. link-positions), k ∈ {0..n}.
    pub fn positions(&self, p: &SystemParams) -> Vec<Vector3<f64>> {
        let mut x = Vec::with_capacity(self.q.len() + 1);
        x.push(self.x0);
        for (i, q) in self.q.iter().enumerate() {
            let next = x[i] + q * p.l(i + 1);
            x.push(next);
        }
        x
    }

    /// Point velocities v_k = v_0 + Σ_{i ≤ k} l_i ω_i × q_i, k ∈ {0..n}.
    pub fn velocities(&self, p: &SystemParams) -> Vec<Vector3<f64>> {
        let mut v = Vec::with_capacity(self.q.len() + 1);
        v.push(self.v0);
        for i in 0..self.q.len() {
            let next = v[i] + self.omega[i].cross(&self.q[i]) * p.l(i + 1);
            v.push(next);
        }
        v
    }

    /// Residuals of |q_i| = 1, q_i·ω_i = 0 and R_jᵀR_j = I.
    pub fn residuals(&self) -> ConstraintResiduals {
        let max = |it: &mut dyn Iterator<Item = f64>| it.fold(0.0_f64, f64::max);
        ConstraintResiduals {
            unit_q: max(&mut self.q.iter().map(|q| (q.norm() - 1.0).abs())),
            tangent_omega: max(&mut self.q.iter().zip(&self.omega).map(|(q, w)| q.dot(w).abs())),
            orthogonal_R: max(&mut self.R.iter().map(so3::orthogonality_error)),
        }
    }

    /// Whether every number in the state is finite.
    pub fn is_finite(&self) -> bool {
        let v3 = |v: &Vector3<f64>| v.iter().all(|c| c.is_finite());
        v3(&self.x0)
            && v3(&self.v0)
            && self.q.iter().all(v3)
            && self.omega.iter().all(v3)
            && self.Omega.iter().all(v3)
            && self.R.iter().all(|r| r.iter().all(|c| c.is_finite()))
    }

    /// Projects ω_i onto the tangent plane of q_i: ω_i ← (I − q_i q_iᵀ) ω_i.
    pub fn project_omega(&mut self) {
        for (q, w) in self.q.iter().zip(self.omega.iter_mut()) {
            *w -= q * q.dot(w);
        }
    }
}
