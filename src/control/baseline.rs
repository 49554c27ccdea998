//! The paper's baseline "ff": each quadrotor flies position control with the desired cable
//! force fed forward, and a geometric attitude loop (Lee, Leok & McClamroch 2010), with the
//! gains of the authors' code (k_x = 2, k_v = 1.6, k_R = 400, k_Ω = 80).
//!
//! F_j = m̄_k (g e3 + a_kd) − (T_{k+1,d} − T_{k,d}) − k_x e_x − k_v e_v at its point k. The
//! authors' code feeds forward m_Q instead of the net mass m̄_k = m_k + m_Q, leaving the hose
//! mass at the vertex uncompensated; here the net mass is used (the quirk is fixed).
#![allow(non_snake_case)]

use nalgebra::{Matrix3, Vector3};

use super::{Controller, Limits};
use crate::flatness::{Desired, FlatTrajectory, attitude_from_thrust};
use crate::math::so3::{hat, vee};
use crate::model::{Inputs, State, SystemParams};

/// Gains of the baseline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaselineGains {
    /// Position gain \[N/m\].
    pub k_x: f64,
    /// Velocity gain \[N s/m\].
    pub k_v: f64,
    /// Attitude gain \[N m\].
    pub k_R: f64,
    /// Rate gain \[N m s\].
    pub k_Omega: f64,
}

impl Default for BaselineGains {
    fn default() -> Self {
        Self { k_x: 2.0, k_v: 1.6, k_R: 400.0, k_Omega: 80.0 }
    }
}

/// The geometric attitude law: M = −k_R e_R − k_Ω e_Ω + Ω × JΩ − J(Ω̂ RᵀR_c Ω_c − RᵀR_c Ω̇_c).
pub fn attitude_moment(
    R: &Matrix3<f64>,
    Omega: &Vector3<f64>,
    R_c: &Matrix3<f64>,
    Omega_c: &Vector3<f64>,
    Omega_c_dot: &Vector3<f64>,
    J: &Matrix3<f64>,
    k_R: f64,
    k_Omega: f64,
) -> Vector3<f64> {
    let E = R_c.transpose() * R;
    let e_R = vee(&(E - E.transpose())) * 0.5;
    let RtRc = R.transpose() * R_c;
    let e_W = Omega - RtRc * Omega_c;
    -e_R * k_R - e_W * k_Omega + Omega.cross(&(J * Omega)) - J * (hat(Omega) * RtRc * Omega_c - RtRc * Omega_c_dot)
}

/// The "ff" baseline.
#[derive(Debug, Clone)]
pub struct Baseline {
    p: SystemParams,
    desired: Desired,
    gains: BaselineGains,
    limits: Limits,
}

impl Baseline {
    /// A baseline tracking `trajectory`.
    pub fn new(p: &SystemParams, trajectory: &FlatTrajectory, gains: BaselineGains, limits: Limits) -> Self {
        Self { p: p.clone(), desired: Desired::new(p, trajectory), gains, limits }
    }
}

impl Controller for Baseline {
    fn control(&mut self, t: f64, state: &State, out: &mut Inputs) {
        let Some(d) = self.desired.at(&self.p, t) else { return };
        let (x, v) = (state.positions(&self.p), state.velocities(&self.p));
        let g = self.gains;
        let n = self.p.n();
        for (j, quad) in self.p.quads().iter().enumerate() {
            let k = quad.index;
            let cable =
                if k < n { d.T[k] } else { Vector3::zeros() } - if k > 0 { d.T[k - 1] } else { Vector3::zeros() };
            let F = (d.a[k] + Vector3::z() * self.p.g()) * self.p.m_bar()[k]
                - cable
                - (x[k] - d.x[k]) * g.k_x
                - (v[k] - d.v[k]) * g.k_v;
            let yaw_heading = d.quads[j].R.column(0);
            let yaw = yaw_heading.y.atan2(yaw_heading.x);
            let R_c = attitude_from_thrust(&F, yaw).unwrap_or(d.quads[j].R);
            let R = &state.R[j];
            out.f[j] = F.dot(&R.column(2));
            out.M[j] = attitude_moment(
                R,
                &state.Omega[j],
                &R_c,
                &d.quads[j].Omega,
                &d.quads[j].Omega_dot,
                &quad.J,
                g.k_R,
                g.k_Omega,
            );
        }
        self.limits.apply(out);
    }

    fn name(&self) -> &'static str {
        "ff"
    }
}

/// Open loop: the flat feed-forward inputs alone.
#[derive(Debug, Clone)]
pub struct OpenLoop {
    p: SystemParams,
    trajectory: FlatTrajectory,
    limits: Limits,
}

impl OpenLoop {
    /// Feed-forward of `trajectory`.
    pub fn new(p: &SystemParams, trajectory: &FlatTrajectory, limits: Limits) -> Self {
        Self { p: p.clone(), trajectory: trajectory.clone(), limits }
    }
}

impl Controller for OpenLoop {
    fn control(&mut self, t: f64, _state: &State, out: &mut Inputs) {
        if let Ok(d) = self.trajectory.sample(&self.p, t) {
            *out = d.inputs();
            self.limits.apply(out);
        }
    }

    fn name(&self) -> &'static str {
        "open-loop"
    }
}
