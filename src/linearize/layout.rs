//! The error-state and input orderings of the variation-linearised dynamics.
//!
//! δx = [δx_0, ξ_1..ξ_n, δv_0, δω_1..δω_n, η_j…, δΩ_j…] (n_x = 6 + 6n + 6n_Q; without δx_0
//! and δv_0 when tethered, n_x = 6n + 6n_Q), quadrotors in increasing attachment index;
//! δu = [δf_j…, δM_j…] (n_u = 4 n_Q). The definitions (errata 3: plain differences of the
//! rates, for which the analytic A is exact):
//! - δx_0 = x_0 − x_0d, δv_0 = v_0 − v_0d;
//! - ξ_i = q_id × q_i (so that q_i ≈ q_id + ξ_i × q_id), δω_i = ω_i − ω_id;
//! - η_j = ½ (R_jdᵀR_j − R_jᵀR_jd)^∨ (so that R_j ≈ R_jd exp(η_j^×)), δΩ_j = Ω_j − Ω_jd.
#![allow(non_snake_case)]

use crate::model::SystemParams;

/// Offsets of each block in δx and δu.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// Links n.
    pub n: usize,
    /// Quadrotors n_Q.
    pub n_q: usize,
    /// Whether δx_0 and δv_0 are part of the state (false when tethered).
    pub base: bool,
}

impl Layout {
    /// The layout of a system.
    pub fn of(p: &SystemParams) -> Self {
        Self { n: p.n(), n_q: p.n_q(), base: !p.is_tethered() }
    }
    fn b(&self) -> usize {
        if self.base { 3 } else { 0 }
    }
    /// n_x.
    pub fn nx(&self) -> usize {
        2 * self.b() + 6 * self.n + 6 * self.n_q
    }
    /// n_u = 4 n_Q.
    pub fn nu(&self) -> usize {
        4 * self.n_q
    }
    /// δx_0 (only with `base`).
    pub fn dx0(&self) -> usize {
        0
    }
    /// ξ_i, i ∈ {1..n}.
    pub fn xi(&self, i: usize) -> usize {
        self.b() + 3 * (i - 1)
    }
    /// δv_0 (only with `base`).
    pub fn dv0(&self) -> usize {
        self.b() + 3 * self.n
    }
    /// δω_i, i ∈ {1..n}.
    pub fn dw(&self, i: usize) -> usize {
        2 * self.b() + 3 * self.n + 3 * (i - 1)
    }
    /// η_j, j-th quadrotor (0-based).
    pub fn eta(&self, j: usize) -> usize {
        2 * self.b() + 6 * self.n + 3 * j
    }
    /// δΩ_j.
    pub fn dOmega(&self, j: usize) -> usize {
        2 * self.b() + 6 * self.n + 3 * self.n_q + 3 * j
    }
    /// δf_j in δu.
    pub fn df(&self, j: usize) -> usize {
        j
    }
    /// δM_j in δu.
    pub fn dM(&self, j: usize) -> usize {
        self.n_q + 3 * j
    }
}
