//! Formulation (b): maximal coordinates with link tensions, O(n) per evaluation.
//!
//! Each point obeys m̄_k a_k = u_k + τ_{k+1} q_{k+1} − τ_k q_k (τ_0 = τ_{n+1} = 0), and each
//! rigid link keeps its length: q_k · (a_k − a_{k−1}) = −l_k |ω_k|². Substituting the first
//! into the second gives a symmetric positive definite tridiagonal system in the scalar
//! tensions τ_k; then ω̇_k = q_k × (a_k − a_{k−1}) / l_k. A tethered start point has a_0 = 0,
//! which is the same system with 1/m̄_0 = 0.
#![allow(non_snake_case)]

use nalgebra::Vector3;

use super::dynamics::{Accelerations, Dynamics, Solve, rotational};
use super::{State, SystemParams};
use crate::math::tridiagonal;

/// Tension-based dynamics with reusable storage (no allocation after the first call).
#[derive(Debug, Clone, Default)]
pub struct ChainDynamics {
    inv_m: Vec<f64>,
    sub: Vec<f64>,
    diag: Vec<f64>,
    sup: Vec<f64>,
    tau: Vec<f64>,
    a: Vec<Vector3<f64>>,
}

impl ChainDynamics {
    /// A new evaluator.
    pub fn new() -> Self {
        Self::default()
    }

    /// Scalar link tensions τ_i (`[i - 1]`) of the last evaluation \[N\].
    pub fn tensions(&self) -> &[f64] {
        &self.tau
    }

    /// Point accelerations a_k of the last evaluation.
    pub fn point_accelerations(&self) -> &[Vector3<f64>] {
        &self.a
    }

    fn resize(&mut self, p: &SystemParams) {
        let n = p.n();
        self.inv_m.clear();
        self.inv_m.extend(p.m_bar().iter().map(|m| 1.0 / m));
        if p.is_tethered() {
            self.inv_m[0] = 0.0;
        }
        for v in [&mut self.sub, &mut self.diag, &mut self.sup, &mut self.tau] {
            v.resize(n, 0.0);
        }
        self.a.resize(n + 1, Vector3::zeros());
    }
}

impl Dynamics for ChainDynamics {
    fn accelerations(
        &mut self,
        p: &SystemParams,
        s: &State,
        u: &[Vector3<f64>],
        M: &[Vector3<f64>],
        out: &mut Accelerations,
    ) -> Solve {
        self.resize(p);
        let n = p.n();
        let w = &self.inv_m;
        // Row k (link k = r + 1), negated so that the matrix is positive definite.
        for r in 0..n {
            let k = r + 1;
            let q = &s.q[r];
            self.diag[r] = w[k] + w[k - 1];
            self.sub[r] = if r > 0 { -q.dot(&s.q[r - 1]) * w[k - 1] } else { 0.0 };
            self.sup[r] = if k < n { -q.dot(&s.q[r + 1]) * w[k] } else { 0.0 };
            self.tau[r] = p.l(k) * s.omega[r].norm_squared() + q.dot(&u[k]) * w[k] - q.dot(&u[k - 1]) * w[k - 1];
        }
        if !tridiagonal::solve_in_place(&self.sub, &mut self.diag, &self.sup, &mut self.tau) {
            return Solve::Singular;
        }
        for k in 0..=n {
            let mut f = u[k];
            if k < n {
                f += s.q[k] * self.tau[k];
            }
            if k > 0 {
                f -= s.q[k - 1] * self.tau[k - 1];
            }
            self.a[k] = f * w[k];
        }
        out.v0_dot = self.a[0];
        for r in 0..n {
            out.omega_dot[r] = s.q[r].cross(&(self.a[r + 1] - self.a[r])) / p.l(r + 1);
        }
        rotational(p, s, M, &mut out.Omega_dot);
        if !(out.v0_dot.iter().all(|c| c.is_finite()) && out.omega_dot.iter().all(|v| v.iter().all(|c| c.is_finite())))
        {
            return Solve::Singular;
        }
        Solve::Solved
    }
}
