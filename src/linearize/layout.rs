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

    /// Names of the entries of δx, in order: `dx0_x`, `xi{i}_x`, `dv0_x`, `dw{i}_x`,
    /// `eta{j}_x`, `dOmega{j}_x` (… `_y`, `_z`; i = 1..n, j = 0..n_Q − 1).
    pub fn state_names(&self) -> Vec<String> {
        let axes = ["x", "y", "z"];
        let mut names = Vec::with_capacity(self.nx());
        let mut block = |prefix: String| names.extend(axes.iter().map(|a| format!("{prefix}_{a}")));
        if self.base {
            block("dx0".into());
        }
        (1..=self.n).for_each(|i| block(format!("xi{i}")));
        if self.base {
            block("dv0".into());
        }
        (1..=self.n).for_each(|i| block(format!("dw{i}")));
        (0..self.n_q).for_each(|j| block(format!("eta{j}")));
        (0..self.n_q).for_each(|j| block(format!("dOmega{j}")));
        names
    }

    /// Names of the entries of z (reduced): as [`Self::state_names`] with `zeta{i}_{1,2}` and
    /// `varpi{i}_{1,2}` (coordinates in the basis B_i) in place of ξ_i and δω_i.
    pub fn reduced_state_names(&self) -> Vec<String> {
        self.state_names()
            .into_iter()
            .filter_map(|name| {
                let rename = |from: &str, to: &str| -> Option<Option<String>> {
                    let rest = name.strip_prefix(from)?;
                    let (i, axis) = rest.split_once('_')?;
                    Some(match axis {
                        "x" => Some(format!("{to}{i}_1")),
                        "y" => Some(format!("{to}{i}_2")),
                        _ => None,
                    })
                };
                if name.starts_with("xi") {
                    rename("xi", "zeta").flatten()
                } else if name.starts_with("dw") {
                    rename("dw", "varpi").flatten()
                } else {
                    Some(name)
                }
            })
            .collect()
    }

    /// Names of the entries of δu: `df{j}`, then `dM{j}_{x,y,z}`.
    pub fn input_names(&self) -> Vec<String> {
        let mut names: Vec<String> = (0..self.n_q).map(|j| format!("df{j}")).collect();
        for j in 0..self.n_q {
            names.extend(["x", "y", "z"].iter().map(|a| format!("dM{j}_{a}")));
        }
        names
    }
}
