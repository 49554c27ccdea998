//! An operating point from a state and inputs: the same shape as a flat sample (state,
//! inputs and the accelerations the dynamics give), so that the linearisation applies about
//! an estimate as well as about a desired trajectory.
#![allow(non_snake_case)]

use nalgebra::Vector3;

use crate::flatness::{FlatSample, QuadFlat};
use crate::model::{
    Accelerations, ChainDynamics, Dynamics, Inputs, Solve, State, SystemParams, link_tensions, point_accelerations,
    point_forces,
};

/// The operating point at `s` under `inputs` at time `t`; `None` if the dynamics are singular.
pub fn operating_point(p: &SystemParams, t: f64, s: &State, inputs: &Inputs) -> Option<FlatSample> {
    operating_point_with(p, t, s, inputs, &[])
}

/// [`operating_point`] with external forces on the points (`external` may be empty).
pub fn operating_point_with(
    p: &SystemParams,
    t: f64,
    s: &State,
    inputs: &Inputs,
    external: &[Vector3<f64>],
) -> Option<FlatSample> {
    let mut u = vec![Vector3::zeros(); p.n() + 1];
    point_forces(p, s, inputs, external, &mut u);
    let mut acc = Accelerations::zeros(p);
    if ChainDynamics::new().accelerations(p, s, &u, &inputs.M, &mut acc) == Solve::Singular {
        return None;
    }
    let quads = p
        .quads()
        .iter()
        .enumerate()
        .map(|(j, q)| QuadFlat {
            index: q.index,
            thrust_vector: s.R[j].column(2) * inputs.f[j],
            f: inputs.f[j],
            f_dot: 0.0,
            R: s.R[j],
            Omega: s.Omega[j],
            Omega_dot: acc.Omega_dot[j],
            M: inputs.M[j],
        })
        .collect();
    Some(FlatSample {
        t,
        x: s.positions(p),
        v: s.velocities(p),
        a: point_accelerations(p, s, &acc),
        q: s.q.clone(),
        omega: s.omega.clone(),
        omega_dot: acc.omega_dot.clone(),
        T: link_tensions(p, s, &u, &acc),
        quads,
    })
}
