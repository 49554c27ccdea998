//! The paper's LQR tracking law (Section 'Finite-Horizon LQR'): u = u_d − K(t) δx, with δx the
//! error of the measured state about the flat desired state and K = R⁻¹ Bᵀ P (erratum 4).
#![allow(non_snake_case)]

use nalgebra::{DMatrix, DVector, Vector3};

use super::fine::{EngageRadius, FineGain};
use super::offset::shifted_attitude;
use super::riccati::{GainSchedule, RiccatiStatus, solve_time_invariant, solve_time_varying};
use super::{Controller, Limits};
use crate::flatness::{Desired, FlatTrajectory};
use crate::linearize::{Layout, error_state, linearize};
use crate::model::{Inputs, State, SystemParams};

/// Gain grid of time-invariant sweeps \[s\]: their steps are exact at any size, and K varies
/// slowly except near the horizon's end.
const TI_GRID: f64 = 0.1;

/// The LQR weights and horizon.
#[derive(Debug, Clone, PartialEq)]
pub struct LqrWeights {
    /// diag(Q), n_x.
    pub Q: DVector<f64>,
    /// diag(R), n_u.
    pub R: DVector<f64>,
    /// P_T = this × I.
    pub P_T: f64,
    /// Horizon end T \[s\].
    pub horizon: f64,
    /// Spacing of the stored gains \[s\].
    pub grid: f64,
}

impl LqrWeights {
    /// The paper's weights in its code's block layout: Q = blkdiag(0.5 I_6, 0.75 I_6n, I_3nQ,
    /// 0.75 I_3nQ) over [δx_0, ξ, δv_0, δω, η, δΩ] (so 0.5 on δx_0 and ξ_1), R = 0.2 I,
    /// P_T = 0.01 I, horizon 25 s.
    pub fn paper(L: &Layout) -> Self {
        let (nx, nq) = (L.nx(), L.n_q);
        let Q = DVector::from_fn(nx, |k, _| {
            if k < 6 {
                0.5
            } else if k < nx - 6 * nq {
                0.75
            } else if k < nx - 3 * nq {
                1.0
            } else {
                0.75
            }
        });
        Self { Q, R: DVector::from_element(L.nu(), 0.2), P_T: 0.01, horizon: 25.0, grid: 0.01 }
    }
}

/// LQR tracking of a flat trajectory.
#[derive(Debug, Clone)]
pub struct Lqr {
    p: SystemParams,
    desired: Desired,
    schedule: GainSchedule,
    limits: Limits,
    K: DMatrix<f64>,
    /// ΔF_j added to each desired thrust vector (module `offset`); zeros: the paper's law.
    offsets: Vec<Vector3<f64>>,
    /// A high gain near the goal (module `fine`); None: the one schedule.
    fine: Option<FineGain>,
}

impl Lqr {
    /// Solves the Riccati equation for `trajectory` on [0, horizon] (time-invariant sweep
    /// for a constant trajectory, time-varying otherwise). `progress` gets the fraction done.
    pub fn new(
        p: &SystemParams,
        trajectory: &FlatTrajectory,
        weights: &LqrWeights,
        limits: Limits,
        progress: impl FnMut(f64),
    ) -> Result<Self, RiccatiStatus> {
        let L = Layout::of(p);
        let Q = DMatrix::from_diagonal(&weights.Q);
        let R = DMatrix::from_diagonal(&weights.R);
        let P_T = DMatrix::identity(L.nx(), L.nx()) * weights.P_T;
        let sample = |t: f64| trajectory.sample(p, t).expect("trajectory validated at load");
        let schedule = if trajectory.is_constant() {
            let lin = linearize(p, &sample(0.0));
            // Stored on a coarser grid: the solution is exact at any step (module riccati).
            solve_time_invariant(&lin.A, &lin.B, &Q, &R, &P_T, weights.horizon, weights.grid.max(TI_GRID))?
        } else {
            let system = |t: f64| {
                let lin = linearize(p, &sample(t));
                (lin.A, lin.B)
            };
            solve_time_varying(system, &Q, &R, &P_T, (0.0, weights.horizon), weights.grid, progress)?
        };
        let K = DMatrix::zeros(L.nu(), L.nx());
        let offsets = vec![Vector3::zeros(); p.n_q()];
        Ok(Self { p: p.clone(), desired: Desired::new(p, trajectory), schedule, limits, K, offsets, fine: None })
    }

    /// Flies `fine` instead of this law's schedule once ‖δx_0‖ ≤ `engage` \[m\] (dual
    /// mode, module `fine`).
    pub fn with_fine_gain(mut self, fine: GainSchedule, engage: EngageRadius) -> Self {
        self.fine = Some(FineGain::new(fine, engage, self.K.shape()));
        self
    }

    /// The share of the fine gain in the law now (0 without one).
    pub fn fine_share(&self) -> f64 {
        self.fine.as_ref().map_or(0.0, FineGain::share)
    }

    /// The gain schedule.
    pub fn schedule(&self) -> &GainSchedule {
        &self.schedule
    }
}

impl Controller for Lqr {
    fn control(&mut self, t: f64, state: &State, out: &mut Inputs) {
        let Some(d) = self.desired.at(&self.p, t) else {
            // Beyond a regular trajectory: nothing safe to track; cut the moments.
            out.M.iter_mut().for_each(|m| *m = Vector3::zeros());
            return;
        };
        let mut d = d;
        if self.offsets.iter().any(|o| *o != Vector3::zeros()) {
            for (q, delta) in d.to_mut().quads.iter_mut().zip(&self.offsets) {
                if let Some((f, R)) = shifted_attitude(q.f, &q.R, delta) {
                    (q.f, q.R) = (f, R);
                }
            }
        }
        let e = error_state(&self.p, state, &d);
        self.schedule.gain_into(t, &mut self.K);
        if let Some(fine) = self.fine.as_mut() {
            fine.blend_into(t, e.rows(0, 3).norm(), &mut self.K);
        }
        let du = &self.K * e;
        let L = Layout::of(&self.p);
        for (j, q) in d.quads.iter().enumerate() {
            out.f[j] = q.f - du[L.df(j)];
            out.M[j] = q.M - Vector3::new(du[L.dM(j)], du[L.dM(j) + 1], du[L.dM(j) + 2]);
        }
        self.limits.apply(out);
    }

    fn name(&self) -> &'static str {
        "lqr"
    }

    /// The desired thrust vectors shifted by ΔF_j: F_jd' = F_jd + ΔF_j, R_jd' the attitude
    /// that points it (re-planned equilibrium of the vehicle; the hose's desired state, and
    /// so the force it feels, unchanged).
    fn set_force_offsets(&mut self, offsets: &[Vector3<f64>]) {
        for (o, d) in self.offsets.iter_mut().zip(offsets) {
            *o = if d.iter().all(|v| v.is_finite()) { *d } else { Vector3::zeros() };
        }
    }

    /// With a fine gain, the gain flown now (the two blended at the switch's share).
    fn gain_at(&self, t: f64) -> Option<DMatrix<f64>> {
        let mut K = self.K.clone();
        self.schedule.gain_into(t, &mut K);
        if let Some(fine) = &self.fine {
            fine.blend_at(t, &mut K);
        }
        Some(K)
    }
}
