//! Tangent-space reduction: the constrained system (A, B, C) as a plain linear system on the
//! admissible subspace C δx = 0.
//!
//! Per link an orthonormal basis B_i = [b1 b2] of the plane ⊥ q_id: b1 = (e × q_id)/|e × q_id|
//! for a fixed reference axis e (the coordinate axis least aligned with q_id where the
//! reduction is built), b2 = q_id × b1. Reduced coordinates
//! z = [δx_0, ζ_1..ζ_n, δv_0, ϖ_1..ϖ_n, η_j…, δΩ_j…] (n_z = 6 + 4n + 6n_Q; no δx_0, δv_0 when
//! tethered) with ξ_i = B_i ζ_i and δω_i = B_i ϖ_i − q_id (q_id × ω_id)ᵀ B_i ζ_i (the second
//! constraint row solved for the normal part of δω_i). With δx = T z:
//! ż = T⁺ (A T − Ṫ) z + T⁺ B δu, T⁺ the exact left inverse (ζ_i = B_iᵀ ξ_i, ϖ_i = B_iᵀ δω_i).
#![allow(non_snake_case)]

use nalgebra::{Complex, DMatrix, Matrix3, Matrix3x2, Vector3};

use super::{Layout, Linearization};
use crate::flatness::FlatSample;

/// The reduced linear system at one time.
#[derive(Debug, Clone, PartialEq)]
pub struct Reduced {
    /// T: z → δx (n_x × n_z).
    pub T: DMatrix<f64>,
    /// T⁺: δx → z (n_z × n_x), T⁺ T = I.
    pub T_pinv: DMatrix<f64>,
    /// Reduced A (n_z × n_z).
    pub A: DMatrix<f64>,
    /// Reduced B (n_z × n_u).
    pub B: DMatrix<f64>,
    /// The reference axis used for each link's basis.
    pub reference_axes: Vec<Vector3<f64>>,
}

/// The coordinate axis least aligned with `q`.
pub fn reference_axis(q: &Vector3<f64>) -> Vector3<f64> {
    let k = (0..3).min_by(|&a, &b| q[a].abs().total_cmp(&q[b].abs())).unwrap_or(0);
    Vector3::ith(k, 1.0)
}

/// (B_i, Ḃ_i) for link direction q with rate q̇ and reference axis e.
fn basis(q: &Vector3<f64>, q_dot: &Vector3<f64>, e: &Vector3<f64>) -> (Matrix3x2<f64>, Matrix3x2<f64>) {
    let c = e.cross(q);
    let s = c.norm();
    let b1 = c / s;
    let b1_dot = (Matrix3::identity() - b1 * b1.transpose()) * e.cross(q_dot) / s;
    let b2 = q.cross(&b1);
    let b2_dot = q_dot.cross(&b1) + q.cross(&b1_dot);
    (Matrix3x2::from_columns(&[b1, b2]), Matrix3x2::from_columns(&[b1_dot, b2_dot]))
}

/// Reduced-coordinate offsets: [δx_0, ζ_1..ζ_n, δv_0, ϖ_1..ϖ_n, η_j…, δΩ_j…].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ZLayout {
    base: usize,
    n: usize,
    n_q: usize,
}

impl ZLayout {
    /// The reduced layout matching a full one.
    pub fn of(l: &Layout) -> Self {
        Self { base: if l.base { 3 } else { 0 }, n: l.n, n_q: l.n_q }
    }
    /// n_z.
    pub fn nz(&self) -> usize {
        2 * self.base + 4 * self.n + 6 * self.n_q
    }
    /// δx_0 (with a base).
    pub fn dx0(&self) -> usize {
        0
    }
    /// Whether δx_0, δv_0 exist.
    pub fn has_base(&self) -> bool {
        self.base == 3
    }
    /// ζ_i (2 entries), i ∈ {1..n}.
    pub fn zeta(&self, i: usize) -> usize {
        self.base + 2 * (i - 1)
    }
    /// δv_0 (with a base).
    pub fn dv0(&self) -> usize {
        self.base + 2 * self.n
    }
    /// ϖ_i (2 entries).
    pub fn varpi(&self, i: usize) -> usize {
        2 * self.base + 2 * self.n + 2 * (i - 1)
    }
    fn rest(&self) -> usize {
        2 * self.base + 4 * self.n
    }
    /// η_j.
    pub fn eta(&self, j: usize) -> usize {
        self.rest() + 3 * j
    }
    /// δΩ_j.
    pub fn dOmega(&self, j: usize) -> usize {
        self.rest() + 3 * self.n_q + 3 * j
    }
}

/// The normal part of δω_i per unit ζ_i: N = −q (q × ω)ᵀ B.
fn normal_part(q: &Vector3<f64>, w: &Vector3<f64>, B: &Matrix3x2<f64>) -> Matrix3x2<f64> {
    -(q * q.cross(w).transpose()) * B
}

/// T: z → δx at `d` with reference axes `axes` (one per link), without the rest of the
/// reduction: what a filter needs to apply a correction in z (O(n) to fill).
pub fn tangent(L: &Layout, d: &FlatSample, axes: &[Vector3<f64>]) -> DMatrix<f64> {
    let z = ZLayout::of(L);
    let mut T = DMatrix::<f64>::zeros(L.nx(), L.nx() - 2 * L.n);
    if L.base {
        for k in 0..3 {
            T[(L.dx0() + k, k)] = 1.0;
            T[(L.dv0() + k, z.dv0() + k)] = 1.0;
        }
    }
    for i in 1..=L.n {
        let (q, w) = (d.q[i - 1], d.omega[i - 1]);
        let (Bi, _) = basis(&q, &w.cross(&q), &axes[i - 1]);
        T.fixed_view_mut::<3, 2>(L.xi(i), z.zeta(i)).copy_from(&Bi);
        T.fixed_view_mut::<3, 2>(L.dw(i), z.varpi(i)).copy_from(&Bi);
        T.fixed_view_mut::<3, 2>(L.dw(i), z.zeta(i)).copy_from(&normal_part(&q, &w, &Bi));
    }
    for k in 0..6 * L.n_q {
        T[(L.eta(0) + k, z.rest() + k)] = 1.0;
    }
    T
}

/// Reduces `lin` (built about `d`); `axes` fixes the basis reference per link (pass the
/// same axes along a trajectory so that the bases vary smoothly), `None` picks them from `d`.
pub fn reduce(lin: &Linearization, d: &FlatSample, axes: Option<&[Vector3<f64>]>) -> Reduced {
    let L: Layout = lin.layout;
    let n = L.n;
    let z = ZLayout::of(&L);
    let (nx, nz) = (L.nx(), L.nx() - 2 * n);
    let reference_axes: Vec<Vector3<f64>> = match axes {
        Some(a) => a.to_vec(),
        None => d.q.iter().map(reference_axis).collect(),
    };
    let T = tangent(&L, d, &reference_axes);
    let mut T_dot = DMatrix::<f64>::zeros(nx, nz);
    let mut T_pinv = DMatrix::<f64>::zeros(nz, nx);
    if L.base {
        for k in 0..3 {
            T_pinv[(k, L.dx0() + k)] = 1.0;
            T_pinv[(z.dv0() + k, L.dv0() + k)] = 1.0;
        }
    }
    for i in 1..=n {
        let (q, w, w_dot) = (d.q[i - 1], d.omega[i - 1], d.omega_dot[i - 1]);
        let q_dot = w.cross(&q);
        let (Bi, Bi_dot) = basis(&q, &q_dot, &reference_axes[i - 1]);
        let qw = q.cross(&w);
        let qw_dot = q_dot.cross(&w) + q.cross(&w_dot);
        // The derivative of the normal part N ([`normal_part`]).
        let N_dot = -(q_dot * qw.transpose()) * Bi - (q * qw_dot.transpose()) * Bi - (q * qw.transpose()) * Bi_dot;
        T_dot.fixed_view_mut::<3, 2>(L.xi(i), z.zeta(i)).copy_from(&Bi_dot);
        T_dot.fixed_view_mut::<3, 2>(L.dw(i), z.varpi(i)).copy_from(&Bi_dot);
        T_dot.fixed_view_mut::<3, 2>(L.dw(i), z.zeta(i)).copy_from(&N_dot);
        T_pinv.fixed_view_mut::<2, 3>(z.zeta(i), L.xi(i)).copy_from(&Bi.transpose());
        T_pinv.fixed_view_mut::<2, 3>(z.varpi(i), L.dw(i)).copy_from(&Bi.transpose());
    }
    let quad_block = 6 * L.n_q;
    for k in 0..quad_block {
        T_pinv[(z.rest() + k, L.eta(0) + k)] = 1.0;
    }
    // T has at most 6 entries per column and T⁺ 3 per row: the products in O(n_x n_z), not
    // O(n_x² n_z) (a third of the hose filter's cycle at n = 50 when dense).
    let mut M = sparse_right(&lin.A, &T);
    M -= &T_dot;
    let A = sparse_left(&T_pinv, &M);
    let B = sparse_left(&T_pinv, &lin.B);
    Reduced { T, T_pinv, A, B, reference_axes }
}

/// X S for a sparse S (stored dense): each column of the product sums the columns of X at
/// S's few nonzero rows.
pub fn sparse_right(X: &DMatrix<f64>, S: &DMatrix<f64>) -> DMatrix<f64> {
    let mut out = DMatrix::<f64>::zeros(X.nrows(), S.ncols());
    for c in 0..S.ncols() {
        for (r, &v) in S.column(c).iter().enumerate() {
            if v != 0.0 {
                out.column_mut(c).axpy(v, &X.column(r), 1.0);
            }
        }
    }
    out
}

/// S X for a sparse S (stored dense): each row of the product sums the rows of X at S's few
/// nonzero columns.
pub fn sparse_left(S: &DMatrix<f64>, X: &DMatrix<f64>) -> DMatrix<f64> {
    // (S X)ᵀ = Xᵀ Sᵀ: columns again, on contiguous storage.
    sparse_right(&X.transpose(), &S.transpose()).transpose()
}

/// Popov–Belevitch–Hautus test: the smallest, over the eigenvalues λ of A, of
/// σ_min([A − λI, B]) / ‖[A, B]‖. Zero (to round-off) means an uncontrollable mode; the
/// second value is the eigenvalue where it occurs.
pub fn pbh_margin(A: &DMatrix<f64>, B: &DMatrix<f64>) -> (f64, Complex<f64>) {
    let n = A.nrows();
    let scale = A.norm().max(B.norm()).max(1e-300);
    let mut worst = (f64::INFINITY, Complex::new(0.0, 0.0));
    for lambda in A.complex_eigenvalues().iter() {
        let mut M = DMatrix::<Complex<f64>>::zeros(n, n + B.ncols());
        for r in 0..n {
            for c in 0..n {
                M[(r, c)] = Complex::new(A[(r, c)], 0.0) - if r == c { *lambda } else { Complex::new(0.0, 0.0) };
            }
            for c in 0..B.ncols() {
                M[(r, n + c)] = Complex::new(B[(r, c)], 0.0);
            }
        }
        let sv = M.singular_values();
        let smallest = sv.iter().copied().fold(f64::INFINITY, f64::min) / scale;
        if smallest < worst.0 {
            worst = (smallest, *lambda);
        }
    }
    worst
}
/// Largest |d/dt (C δx)| = |(Ċ + C A) δx + C B δu| over unit admissible δx and unit δu at `t`
/// along `traj` (Ċ by central differences of C(t)): zero when the linear flow preserves the
/// constraint (Wu et al. 2015, Lemma 1). A check for tests and diagnostics.
pub fn constraint_rate_check(p: &crate::model::SystemParams, traj: &crate::flatness::FlatTrajectory, t: f64) -> f64 {
    const H: f64 = 1e-5;
    let sample = |t: f64| traj.sample(p, t).expect("trajectory validated");
    let d = sample(t);
    let lin = super::analytic::linearize(p, &d);
    let L = lin.layout;
    let C_dot = (super::analytic::constraint(p, &sample(t + H), &L)
        - super::analytic::constraint(p, &sample(t - H), &L))
        / (2.0 * H);
    let T = reduce(&lin, &d, None).T;
    let drift = (C_dot + &lin.C * &lin.A) * T;
    let input = &lin.C * &lin.B;
    drift.abs().max().max(input.abs().max())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sparse_products_are_the_dense_ones() {
        let X = DMatrix::from_fn(9, 7, |r, c| ((r * 5 + c * 3) % 7) as f64 - 3.1);
        let S = DMatrix::from_fn(7, 4, |r, c| if (r + c) % 3 == 0 { (r as f64) - 1.5 } else { 0.0 });
        assert!((sparse_right(&X, &S) - &X * &S).norm() < 1e-12);
        let S2 = DMatrix::from_fn(5, 9, |r, c| if (2 * r + c) % 4 == 0 { 0.5 + c as f64 } else { 0.0 });
        assert!((sparse_left(&S2, &X) - &S2 * &X).norm() < 1e-12);
    }
}
