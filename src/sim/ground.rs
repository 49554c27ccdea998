//! A ground plane under the hose and the quadrotors: unilateral contact (a stiff, critically
//! damped penalty spring on each point below the plane) with regularised Coulomb friction.
//! The forces enter the dynamics as external point forces u_k (paper eq. for ẍ_k), computed
//! from the state at the start of each plant step and held over it.
#![allow(non_snake_case)]

use nalgebra::{Matrix3, Vector3};

use crate::model::{State, SystemParams};

/// A horizontal ground at height `height` (model z, up).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ground {
    /// Height of the plane \[m\].
    pub height: f64,
    /// Coulomb friction coefficient μ.
    pub friction: f64,
    /// Below this sliding speed friction is viscous (regularisation) \[m/s\].
    pub slip_speed: f64,
    /// Contact natural frequency of a point on the ground \[rad/s\]: stiffness k = m ω²,
    /// damping c = 2 m ω (critically damped), per point mass m.
    pub contact_frequency: f64,
}

impl Ground {
    /// Flat ground at `height` with μ = 0.5, stiff enough for a 1 ms plant step
    /// (h ω = 0.3: the explicit hold of the contact force stays stable).
    pub fn at(height: f64) -> Self {
        Self { height, friction: 0.5, slip_speed: 0.05, contact_frequency: 300.0 }
    }

    /// The contact force on every point (k ∈ {0..n}) at `state`, written into `out`.
    pub fn forces(&self, p: &SystemParams, state: &State, out: &mut Vec<Vector3<f64>>) {
        let (x, v) = (state.positions(p), state.velocities(p));
        out.clear();
        let w = self.contact_frequency;
        for ((xk, vk), m) in x.iter().zip(&v).zip(p.m_bar()) {
            let depth = self.height - xk.z;
            if depth <= 0.0 {
                out.push(Vector3::zeros());
                continue;
            }
            // Normal: spring-damper, never pulling (unilateral).
            let normal = (m * w * w * depth - 2.0 * m * w * vk.z).max(0.0);
            let slide = Vector3::new(vk.x, vk.y, 0.0);
            let speed = slide.norm();
            let friction = if speed > 0.0 {
                -slide * (self.friction * normal / speed.max(self.slip_speed))
            } else {
                Vector3::zeros()
            };
            out.push(Vector3::new(friction.x, friction.y, normal));
        }
    }

    /// Points on the ground (within a millimetre of it, or in it).
    pub fn contacts(&self, p: &SystemParams, state: &State) -> usize {
        state.positions(p).iter().filter(|x| x.z <= self.height + 1e-3).count()
    }
}

/// The hose lying flat on the ground under the quadrotors of `hanging` (a hanging state of
/// the same system): each span's hanging shape rotated about the line between its ends into
/// the ground plane, everything at rest, vehicles level with their yaw kept, the whole lifted
/// so that its lowest point is on `ground`.
pub fn lying_on_ground(p: &SystemParams, hanging: &State, ground: f64) -> State {
    let x = hanging.positions(p);
    let ends: Vec<usize> = p.quads().iter().map(|q| q.index).collect();
    let mut flat = x.clone();
    for k in 0..x.len() {
        // The span [a, b] holding point k (points outside any span hang from one end).
        let a = ends.iter().rev().find(|&&e| e <= k).copied().unwrap_or(ends[0]);
        let b = ends.iter().find(|&&e| e >= k).copied().unwrap_or(*ends.last().expect("a quadrotor"));
        let axis = if a == b { Vector3::x() } else { (x[b] - x[a]).normalize() };
        // Rotate the offset from the span's line by +90° about it: down becomes sideways.
        let d = x[k] - x[a];
        let along = axis * axis.dot(&d);
        let across = d - along;
        flat[k] = x[a] + along + axis.cross(&across);
    }
    let lowest = flat.iter().map(|v| v.z).fold(f64::INFINITY, f64::min);
    let lift = Vector3::new(0.0, 0.0, ground - lowest);
    let mut s = hanging.clone();
    s.x0 = flat[0] + lift;
    for i in 0..p.n() {
        s.q[i] = (flat[i + 1] - flat[i]).normalize();
        s.omega[i] = Vector3::zeros();
    }
    s.v0 = Vector3::zeros();
    for (R, W) in s.R.iter_mut().zip(&mut s.Omega) {
        let yaw = R[(1, 0)].atan2(R[(0, 0)]);
        *R = Matrix3::new(yaw.cos(), -yaw.sin(), 0.0, yaw.sin(), yaw.cos(), 0.0, 0.0, 0.0, 1.0);
        *W = Vector3::zeros();
    }
    s
}
