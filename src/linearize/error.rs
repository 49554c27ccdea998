//! Error coordinates about a desired sample: δx from a measured state, the state at a given
//! δx (a retraction), and the exact nonlinear error dynamics d(δx)/dt.
#![allow(non_snake_case)]

use nalgebra::{DVector, Vector3};

use super::Layout;
use crate::flatness::FlatSample;
use crate::math::so3::{self, hat, vee};
use crate::model::{Accelerations, Dynamics, Inputs, Solve, State, SystemParams, point_forces};

fn set3(v: &mut DVector<f64>, at: usize, x: &Vector3<f64>) {
    v.fixed_rows_mut::<3>(at).copy_from(x);
}

fn get3(v: &DVector<f64>, at: usize) -> Vector3<f64> {
    v.fixed_rows::<3>(at).into()
}

/// The paper's link error Ψ_q = 1 − q_dᵀ q (0 aligned, 2 opposite).
pub fn psi_q(q_d: &Vector3<f64>, q: &Vector3<f64>) -> f64 {
    1.0 - q_d.dot(q)
}

/// The paper's attitude error Ψ_R = ½ tr(I − R_dᵀ R).
pub fn psi_R(R_d: &nalgebra::Matrix3<f64>, R: &nalgebra::Matrix3<f64>) -> f64 {
    0.5 * (nalgebra::Matrix3::identity() - R_d.transpose() * R).trace()
}

/// δx of `s` about `d` (definitions in [`Layout`]).
pub fn error_state(p: &SystemParams, s: &State, d: &FlatSample) -> DVector<f64> {
    error_from(p, s, &d.state())
}

/// δx of `s` about the reference state `r`.
pub fn error_from(p: &SystemParams, s: &State, r: &State) -> DVector<f64> {
    let L = Layout::of(p);
    let mut e = DVector::zeros(L.nx());
    if L.base {
        set3(&mut e, L.dx0(), &(s.x0 - r.x0));
        set3(&mut e, L.dv0(), &(s.v0 - r.v0));
    }
    for i in 1..=p.n() {
        set3(&mut e, L.xi(i), &r.q[i - 1].cross(&s.q[i - 1]));
        set3(&mut e, L.dw(i), &(s.omega[i - 1] - r.omega[i - 1]));
    }
    for j in 0..p.n_q() {
        let E = r.R[j].transpose() * s.R[j];
        set3(&mut e, L.eta(j), &(vee(&(E - E.transpose())) * 0.5));
        set3(&mut e, L.dOmega(j), &(s.Omega[j] - r.Omega[j]));
    }
    e
}

/// The state at error `e` about `d`: q_i = exp(ξ_i^×) q_id, R_j = R_jd exp(η_j^×), the rest
/// added.
pub fn retract(p: &SystemParams, d: &FlatSample, e: &DVector<f64>) -> State {
    retract_from(p, &d.state(), e)
}

/// The state at error `e` about the reference state `r` (as [`retract`]).
pub fn retract_from(p: &SystemParams, r: &State, e: &DVector<f64>) -> State {
    let L = Layout::of(p);
    let mut s = r.clone();
    if L.base {
        s.x0 += get3(e, L.dx0());
        s.v0 += get3(e, L.dv0());
    }
    for i in 1..=p.n() {
        s.q[i - 1] = so3::rotate(&get3(e, L.xi(i)), &r.q[i - 1]);
        s.omega[i - 1] += get3(e, L.dw(i));
    }
    for j in 0..p.n_q() {
        s.R[j] = r.R[j] * so3::exp(&get3(e, L.eta(j)));
        s.Omega[j] += get3(e, L.dOmega(j));
    }
    s
}

/// The inputs u_d + δu.
pub fn perturb_inputs(p: &SystemParams, d: &FlatSample, du: &DVector<f64>) -> Inputs {
    let L = Layout::of(p);
    let mut u = d.inputs();
    for j in 0..p.n_q() {
        u.f[j] += du[L.df(j)];
        u.M[j] += get3(du, L.dM(j));
    }
    u
}

/// The exact d(δx)/dt at state `s` under `inputs`, about the desired sample `d` (its
/// derivatives taken from the flat sample).
pub fn error_rate(
    p: &SystemParams,
    d: &FlatSample,
    s: &State,
    inputs: &Inputs,
    dynamics: &mut dyn Dynamics,
) -> Option<DVector<f64>> {
    error_rate_forced(p, d, s, inputs, &[], dynamics)
}

/// [`error_rate`] with `external` forces on the points (index k ∈ 0..=n) beside gravity and
/// thrust.
pub fn error_rate_forced(
    p: &SystemParams,
    d: &FlatSample,
    s: &State,
    inputs: &Inputs,
    external: &[Vector3<f64>],
    dynamics: &mut dyn Dynamics,
) -> Option<DVector<f64>> {
    let L = Layout::of(p);
    let mut u = vec![Vector3::zeros(); p.n() + 1];
    point_forces(p, s, inputs, external, &mut u);
    let mut acc = Accelerations::zeros(p);
    if dynamics.accelerations(p, s, &u, &inputs.M, &mut acc) == Solve::Singular {
        return None;
    }
    let mut r = DVector::zeros(L.nx());
    if L.base {
        set3(&mut r, L.dx0(), &(s.v0 - d.v[0]));
        set3(&mut r, L.dv0(), &(acc.v0_dot - d.a[0]));
    }
    for i in 1..=p.n() {
        let (q, w, qd, wd) = (s.q[i - 1], s.omega[i - 1], d.q[i - 1], d.omega[i - 1]);
        set3(&mut r, L.xi(i), &(wd.cross(&qd).cross(&q) + qd.cross(&w.cross(&q))));
        set3(&mut r, L.dw(i), &(acc.omega_dot[i - 1] - d.omega_dot[i - 1]));
    }
    for (j, q) in d.quads.iter().enumerate() {
        let E = q.R.transpose() * s.R[j];
        let E_dot = -hat(&q.Omega) * E + E * hat(&s.Omega[j]);
        set3(&mut r, L.eta(j), &(vee(&(E_dot - E_dot.transpose())) * 0.5));
        set3(&mut r, L.dOmega(j), &(acc.Omega_dot[j] - q.Omega_dot));
    }
    Some(r)
}
