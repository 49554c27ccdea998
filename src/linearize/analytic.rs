//! The analytic variation-linearised dynamics (eq. var_linA, var_linB, var_lin_const and
//! Appendix C), with the errata: the F and G blocks belong to the mass matrix whose link rows
//! are negated (erratum 2), q_i means q_id throughout (erratum 7), the rates' errors are plain
//! differences (erratum 3), and ν uses each quadrotor's own J_j.
#![allow(non_snake_case)]

use nalgebra::{DMatrix, Matrix3, Vector3};

use super::Layout;
use crate::flatness::FlatSample;
use crate::math::so3::hat;
use crate::model::SystemParams;

/// δẋ = A δx + B δu with the constraint C δx = 0.
#[derive(Debug, Clone, PartialEq)]
pub struct Linearization {
    /// The ordering.
    pub layout: Layout,
    /// A(t), n_x × n_x.
    pub A: DMatrix<f64>,
    /// B(t), n_x × n_u.
    pub B: DMatrix<f64>,
    /// C(t), 2n × n_x: q_idᵀ ξ_i = 0 and (q_id × ω_id)ᵀ ξ_i + q_idᵀ δω_i = 0.
    pub C: DMatrix<f64>,
}

fn put(m: &mut DMatrix<f64>, r: usize, c: usize, block: &Matrix3<f64>) {
    let mut v = m.fixed_view_mut::<3, 3>(r, c);
    v += block;
}

/// Linearises about the desired sample `d`.
pub fn linearize(p: &SystemParams, d: &FlatSample) -> Linearization {
    let L = Layout::of(p);
    let (n, nx, nu) = (p.n(), L.nx(), L.nu());
    let e3 = Vector3::z();
    let I = Matrix3::identity();
    let q: Vec<Matrix3<f64>> = d.q.iter().map(hat).collect();
    let mut suffix = vec![0.0; n + 2];
    for k in (0..=n).rev() {
        suffix[k] = suffix[k + 1] + p.m_bar()[k];
    }
    let m0 = |i: usize| p.l(i) * suffix[i];
    let mij = |i: usize, j: usize| p.l(i) * p.l(j) * suffix[i.max(j)];
    // u_kd and U_i = Σ_{k ≥ i} u_kd.
    let mut u = vec![-e3 * 0.0; n + 1];
    for k in 0..=n {
        u[k] = -e3 * (p.m_bar()[k] * p.g());
    }
    for (j, quad) in d.quads.iter().enumerate() {
        u[p.quads()[j].index] += quad.R * e3 * quad.f;
    }
    let mut U = vec![Vector3::zeros(); n + 2];
    for k in (0..=n).rev() {
        U[k] = U[k + 1] + u[k];
    }

    // Dynamic rows: 𝕄⁺ [δv̇_0; δω̇] = F δx + G δu, 𝕄⁺ with negated link rows.
    let dyn_dim = if L.base { 3 } else { 0 } + 3 * n;
    let row = |i: usize| if L.base { 3 * i } else { 3 * (i - 1) };
    let mut Mp = DMatrix::<f64>::zeros(dyn_dim, dyn_dim);
    let mut F = DMatrix::<f64>::zeros(dyn_dim, nx);
    let mut G = DMatrix::<f64>::zeros(dyn_dim, nu);
    if L.base {
        put(&mut Mp, 0, 0, &(I * suffix[0]));
        for i in 1..=n {
            let (qi, w, wd) = (&q[i - 1], d.omega[i - 1], d.omega_dot[i - 1]);
            put(&mut Mp, 0, row(i), &(-qi * m0(i)));
            put(&mut F, 0, L.xi(i), &((hat(&wd) - I * w.norm_squared()) * qi * m0(i))); // a_i
            put(&mut F, 0, L.dw(i), &(d.q[i - 1] * w.transpose() * (2.0 * m0(i)))); // b_i
        }
        for (j, quad) in d.quads.iter().enumerate() {
            put(&mut F, 0, L.eta(j), &(-quad.R * hat(&e3) * quad.f)); // e_j
            G.fixed_view_mut::<3, 1>(0, L.df(j)).copy_from(&(quad.R * e3)); // g_j
        }
    }
    for i in 1..=n {
        let r = row(i);
        let qi = &q[i - 1];
        if L.base {
            put(&mut Mp, r, 0, &(qi * m0(i)));
        }
        let mut c_ii = -hat(&d.a[0]) * qi * m0(i) + hat(&U[i]) * qi * p.l(i);
        for j in 1..=n {
            if j == i {
                put(&mut Mp, r, row(j), &(I * mij(i, i)));
                continue;
            }
            let (qj, wj, wdj) = (&q[j - 1], d.omega[j - 1], d.omega_dot[j - 1]);
            put(&mut Mp, r, row(j), &(-qi * qj * mij(i, j)));
            c_ii += (hat(&(qj * wdj)) + qj * wj.norm_squared()) * qi * mij(i, j);
            put(&mut F, r, L.xi(j), &(qi * (hat(&wdj) - I * wj.norm_squared()) * qj * mij(i, j))); // c_ij
            put(&mut F, r, L.dw(j), &(qi * d.q[j - 1] * wj.transpose() * (2.0 * mij(i, j)))); // d_ij
        }
        put(&mut F, r, L.xi(i), &c_ii);
        for (j, quad) in d.quads.iter().enumerate() {
            if p.quads()[j].index >= i {
                put(&mut F, r, L.eta(j), &(-qi * quad.R * hat(&e3) * (quad.f * p.l(i)))); // f_ij
                G.fixed_view_mut::<3, 1>(r, L.df(j)).copy_from(&(qi * quad.R * e3 * p.l(i))); // h_ij
            }
        }
    }
    let Minv = Mp.try_inverse().expect("the mass matrix is positive definite");
    let (MF, MG) = (&Minv * F, &Minv * G);

    let mut A = DMatrix::<f64>::zeros(nx, nx);
    let mut B = DMatrix::<f64>::zeros(nx, nu);
    if L.base {
        put(&mut A, L.dx0(), L.dv0(), &I);
    }
    for i in 1..=n {
        let (qd, w) = (d.q[i - 1], d.omega[i - 1]);
        put(&mut A, L.xi(i), L.xi(i), &(qd * qd.transpose() * hat(&w))); // α
        put(&mut A, L.xi(i), L.dw(i), &(I - qd * qd.transpose())); // β
    }
    let first_dyn = if L.base { L.dv0() } else { L.dw(1) };
    // δv_0 and δω_i rows are contiguous in the layout, in the order of the dynamic rows.
    A.view_mut((first_dyn, 0), (dyn_dim, nx)).copy_from(&MF);
    B.view_mut((first_dyn, 0), (dyn_dim, nu)).copy_from(&MG);
    for (j, (quad, model)) in d.quads.iter().zip(p.quads()).enumerate() {
        let W = quad.Omega;
        put(&mut A, L.eta(j), L.eta(j), &(-hat(&W))); // γ
        put(&mut A, L.eta(j), L.dOmega(j), &I);
        put(&mut A, L.dOmega(j), L.dOmega(j), &(model.J_inv * (hat(&(model.J * W)) - hat(&W) * model.J))); // ν
        put(&mut B, L.dOmega(j), L.dM(j), &model.J_inv); // μ
    }
    Linearization { layout: L, A, B, C: constraint(p, d, &L) }
}

/// C(t) (eq. var_lin_const): per link q_idᵀ ξ_i = 0 and (q_id × ω_id)ᵀ ξ_i + q_idᵀ δω_i = 0.
pub fn constraint(p: &SystemParams, d: &FlatSample, L: &Layout) -> DMatrix<f64> {
    let n = p.n();
    let mut C = DMatrix::<f64>::zeros(2 * n, L.nx());
    for i in 1..=n {
        let (qd, w) = (d.q[i - 1], d.omega[i - 1]);
        C.fixed_view_mut::<1, 3>(i - 1, L.xi(i)).copy_from(&qd.transpose());
        C.fixed_view_mut::<1, 3>(n + i - 1, L.xi(i)).copy_from(&qd.cross(&w).transpose());
        C.fixed_view_mut::<1, 3>(n + i - 1, L.dw(i)).copy_from(&qd.transpose());
    }
    C
}
