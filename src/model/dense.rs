//! Formulation (a): the paper's equations of motion with the mass matrix 𝕄_{q_i}
//! (eq. dyn_q, entries from eq. mass_var), solved densely. O(n³) per evaluation: the
//! readable reference the fast formulation is checked against.
#![allow(non_snake_case)]

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

use super::dynamics::{Accelerations, Dynamics, Solve, rotational};
use super::{State, SystemParams};
use crate::math::so3::hat;

/// Dense mass-matrix dynamics with its reusable storage.
#[derive(Debug, Clone, Default)]
pub struct DenseDynamics {
    suffix_mass: Vec<f64>,
}

impl DenseDynamics {
    /// A new evaluator.
    pub fn new() -> Self {
        Self::default()
    }

    /// M_ij for i, j ∈ {0..n} from suffix sums S_k = Σ_{k' ≥ k} m̄_k' (eq. mass_var).
    fn m(&self, p: &SystemParams, i: usize, j: usize) -> f64 {
        let s = self.suffix_mass[i.max(j)];
        match (i, j) {
            (0, 0) => s,
            (0, j) => p.l(j) * s,
            (i, 0) => p.l(i) * s,
            (i, j) => p.l(i) * p.l(j) * s,
        }
    }

    /// Assembles 𝕄 and the right-hand side of eq. dyn_q. Unknowns: [v̇_0, ω̇_1..ω̇_n], without
    /// v̇_0 (and its row) when tethered (the paper's remark 'tethered').
    fn assemble(&self, p: &SystemParams, s: &State, u: &[Vector3<f64>]) -> (DMatrix<f64>, DVector<f64>) {
        let n = p.n();
        let off = if p.is_tethered() { 0 } else { 3 };
        let dim = off + 3 * n;
        let mut A = DMatrix::<f64>::zeros(dim, dim);
        let mut b = DVector::<f64>::zeros(dim);
        let col = |i: usize| off + 3 * (i - 1);
        let qh: Vec<Matrix3<f64>> = s.q.iter().map(hat).collect();
        let w2: Vec<f64> = s.omega.iter().map(|w| w.norm_squared()).collect();
        let mut u_suffix = vec![Vector3::zeros(); n + 2];
        for k in (0..=n).rev() {
            u_suffix[k] = u_suffix[k + 1] + u[k];
        }
        if off == 3 {
            A.fixed_view_mut::<3, 3>(0, 0).copy_from(&(Matrix3::identity() * self.m(p, 0, 0)));
            let mut r = u_suffix[0];
            for i in 1..=n {
                A.fixed_view_mut::<3, 3>(0, col(i)).copy_from(&(-qh[i - 1] * self.m(p, 0, i)));
                r += s.q[i - 1] * (self.m(p, 0, i) * w2[i - 1]);
            }
            b.fixed_rows_mut::<3>(0).copy_from(&r);
        }
        for i in 1..=n {
            let row = col(i);
            if off == 3 {
                A.fixed_view_mut::<3, 3>(row, 0).copy_from(&(-qh[i - 1] * self.m(p, i, 0)));
            }
            let mut r = -qh[i - 1] * u_suffix[i] * p.l(i);
            for j in 1..=n {
                let block = if i == j {
                    -Matrix3::identity() * self.m(p, i, i)
                } else {
                    qh[i - 1] * qh[j - 1] * self.m(p, i, j)
                };
                A.fixed_view_mut::<3, 3>(row, col(j)).copy_from(&block);
                r -= qh[i - 1] * s.q[j - 1] * (self.m(p, i, j) * w2[j - 1]);
            }
            b.fixed_rows_mut::<3>(row).copy_from(&r);
        }
        (A, b)
    }
}

impl Dynamics for DenseDynamics {
    fn accelerations(
        &mut self,
        p: &SystemParams,
        state: &State,
        u: &[Vector3<f64>],
        M: &[Vector3<f64>],
        out: &mut Accelerations,
    ) -> Solve {
        let n = p.n();
        self.suffix_mass.resize(n + 2, 0.0);
        self.suffix_mass[n + 1] = 0.0;
        for k in (0..=n).rev() {
            self.suffix_mass[k] = self.suffix_mass[k + 1] + p.m_bar()[k];
        }
        let (A, b) = self.assemble(p, state, u);
        let Some(x) = A.lu().solve(&b) else { return Solve::Singular };
        if !x.iter().all(|v| v.is_finite()) {
            return Solve::Singular;
        }
        let off = if p.is_tethered() { 0 } else { 3 };
        out.v0_dot = if off == 3 { x.fixed_rows::<3>(0).into() } else { Vector3::zeros() };
        for i in 0..n {
            out.omega_dot[i] = x.fixed_rows::<3>(off + 3 * i).into();
        }
        rotational(p, state, M, &mut out.Omega_dot);
        Solve::Solved
    }
}
