//! The cascaded controller for real autopilots: an LQR on the hose model whose inputs are the
//! quadrotors' thrust vectors F_j = f_j R_j e3 (the vehicles track attitude onboard), mapped
//! to attitude + thrust setpoints (b3 along F_j, yaw from the flat output, body-rate
//! feed-forward from flatness).
//!
//! The translational error state is δx_T = [δx_0, ξ_i, δv_0, δω_i] (6 + 6n). Its dynamics are
//! the corresponding rows and columns of the variation linearisation; the thrust-vector input
//! matrix X = 𝕄⁻¹G_F follows from the attitude form, since δ(f R e3) = [R e3 | −f R ê3] [δf; η]:
//! X [R e3 | −f R ê3] = [B_δf | A_η], a rank-3 system solved exactly by the right
//! pseudo-inverse.
#![allow(non_snake_case)]

use nalgebra::{DMatrix, DVector, Matrix3, Matrix3x4, Vector3};

use super::fine::{EngageRadius, FineGain};
use super::riccati::{GainSchedule, RiccatiStatus, solve_time_invariant_doubling};
use crate::flatness::{Desired, FlatSample, FlatTrajectory, attitude_from_thrust};
use crate::linearize::{Layout, error_state, linearize};
use crate::math::so3::hat;
use crate::model::{State, SystemParams};

/// A thrust-vector command for each quadrotor, ready for an attitude + thrust setpoint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThrustCommand {
    /// Desired thrust vector F \[N\] (world frame).
    pub F: Vector3<f64>,
    /// Attitude setpoint: b3 along F, yaw from the flat output.
    pub R: Matrix3<f64>,
    /// Body-rate feed-forward \[rad/s\] (the flat Ω_d).
    pub Omega: Vector3<f64>,
    /// Collective thrust to command: F projected on the vehicle's measured body axis \[N\].
    pub f: f64,
}

impl ThrustCommand {
    /// Whether every number in the command is finite (a NaN estimate makes NaN commands,
    /// which must never reach a vehicle).
    pub fn is_finite(&self) -> bool {
        self.F.iter().chain(self.R.iter()).chain(self.Omega.iter()).all(|v| v.is_finite()) && self.f.is_finite()
    }
}

/// Indices of the translational part of the full error state.
fn translational(L: &Layout) -> Vec<usize> {
    (0..L.eta(0)).collect()
}

/// The translational linear system about a setpoint: (A_T, B_F) with B_F the thrust-vector
/// input matrix (3 columns per quadrotor).
pub fn thrust_vector_system(p: &SystemParams, d: &FlatSample) -> (DMatrix<f64>, DMatrix<f64>) {
    let lin = linearize(p, d);
    let L = lin.layout;
    let idx = translational(&L);
    let nt = idx.len();
    let A_T = DMatrix::from_fn(nt, nt, |r, c| lin.A[(idx[r], idx[c])]);
    let mut B_F = DMatrix::zeros(nt, 3 * p.n_q());
    for (j, q) in d.quads.iter().enumerate() {
        let e3 = Vector3::z();
        let mut W = Matrix3x4::zeros();
        W.set_column(0, &(q.R * e3));
        W.fixed_view_mut::<3, 3>(0, 1).copy_from(&(-q.R * hat(&e3) * q.f));
        let mut Y = DMatrix::zeros(nt, 4);
        for (r, &row) in idx.iter().enumerate() {
            Y[(r, 0)] = lin.B[(row, L.df(j))];
            for k in 0..3 {
                Y[(r, 1 + k)] = lin.A[(row, L.eta(j) + k)];
            }
        }
        // X W = Y with W of rank 3: X = Y Wᵀ (W Wᵀ)⁻¹.
        let Wd = DMatrix::from_fn(3, 4, |r, c| W[(r, c)]);
        let WWt = (&Wd * Wd.transpose()).try_inverse().expect("the thrust map has rank 3 when f > 0");
        let X = Y * Wd.transpose() * WWt;
        B_F.view_mut((0, 3 * j), (nt, 3)).copy_from(&X);
    }
    (A_T, B_F)
}

/// The cascade's design model at the desired sample `d`: the thrust-vector system with
/// vehicle j's attitude loop a first-order lag of `lags[j]` \[s\]:
/// [δx_T; δF]' = [[A_T, B_F], [0, −I/τ]] [δx_T; δF] + [0; I/τ] δF_cmd.
pub fn lagged_system(p: &SystemParams, d: &FlatSample, lags: &[f64]) -> (DMatrix<f64>, DMatrix<f64>) {
    let (A_T, B_F) = thrust_vector_system(p, d);
    let (nt, nf) = (A_T.nrows(), B_F.ncols());
    let n = nt + nf;
    let mut A = DMatrix::zeros(n, n);
    A.view_mut((0, 0), (nt, nt)).copy_from(&A_T);
    A.view_mut((0, nt), (nt, nf)).copy_from(&B_F);
    let mut B = DMatrix::zeros(n, nf);
    for k in 0..nf {
        let lag = lags[k / 3];
        A[(nt + k, nt + k)] = -1.0 / lag;
        B[(nt + k, k)] = 1.0 / lag;
    }
    (A, B)
}

/// The longest step of the design's Riccati doubling \[s\] (`solve_time_invariant_doubling`:
/// the step is the horizon over a power of two, 25 s / 64 = 0.39 s). The steps are exact (the
/// Hamiltonian's exponential), so the step trades round-off (the step matrix grows as
/// e^{λ dt}) against the number of doublings, not accuracy. The 25 s gain equals the 0.1 s
/// sweep's to 4e-13 on the paper's systems and 3e-12 on the 10 m hose, coarse and fine
/// weights (tests/riccati.rs).
pub const DESIGN_STEP: f64 = 0.5;

/// Time constant of the onboard attitude loop as seen by the thrust vector \[s\]: the
/// vehicles' thrust direction follows the command with roughly this first-order lag.
pub const ATTITUDE_LAG: f64 = 0.08;

/// The thrust feed-forward's lead (τ Ḟ_d) is at most this share of the desired collective.
/// The README demo's tracking step (the paper's trajectory, speed 0.5; 4 seeds): without a
/// lead, worst ‖x₀ − x₀d‖ 32 mm; capped at 0.05, 16 mm; at 0.1 and 0.2, 13 mm; at 0.4, two
/// flights diverged; uncapped, three of four (the lead drove the thrust into saturation).
pub const LEAD_CAP: f64 = 0.1;

/// LQR on thrust vectors for a setpoint trajectory. The design model includes the onboard
/// attitude loop as a first-order lag of the thrust vector (state δF, input δF_cmd): without
/// it, gains that damp the fast hose modes outrun the vehicles' attitude bandwidth.
#[derive(Debug, Clone)]
pub struct ThrustVectorLqr {
    p: SystemParams,
    desired: Desired,
    /// The gain at the start of the horizon: the converged (steady-state) gain, used at every
    /// time. (Read at t the schedule would fade to the terminal gain R⁻¹BᵀP_T near the end of
    /// its horizon; a service flies for longer than any horizon.)
    K: DMatrix<f64>,
    /// A high gain blended in near the goal (dual mode, module `control::fine`).
    fine: Option<FineGain>,
    /// The gain flown at the last call (`K` with the fine gain's share blended in).
    K_flown: DMatrix<f64>,
    /// The controller's model of each vehicle's actual thrust vector (the lag state).
    F_model: Vec<Vector3<f64>>,
    /// Each vehicle's modelled lag \[s\].
    lags: Vec<f64>,
    last_t: Option<f64>,
}

impl ThrustVectorLqr {
    /// Designs the gains for a constant trajectory (a setpoint) with state weights `q` on
    /// δx_T (6 + 6n entries), input weight `r` per thrust-vector component, terminal `p_t`
    /// and horizon \[s\].
    pub fn new(
        p: &SystemParams,
        trajectory: &FlatTrajectory,
        q: &DVector<f64>,
        r: f64,
        p_t: f64,
        horizon: f64,
    ) -> Result<Self, RiccatiStatus> {
        Self::with_lags(p, trajectory, q, r, p_t, horizon, &vec![ATTITUDE_LAG; p.n_q()])
    }

    /// [`Self::new`] with vehicle j's attitude loop modelled as a lag of `lags[j]` \[s\]
    /// (each vehicle's own, as identified; vehicles beyond the list: [`ATTITUDE_LAG`]).
    pub fn with_lags(
        p: &SystemParams,
        trajectory: &FlatTrajectory,
        q: &DVector<f64>,
        r: f64,
        p_t: f64,
        horizon: f64,
        lags: &[f64],
    ) -> Result<Self, RiccatiStatus> {
        let lags: Vec<f64> = (0..p.n_q()).map(|j| lags.get(j).copied().unwrap_or(ATTITUDE_LAG).max(1e-3)).collect();
        let d = trajectory.sample(p, 0.0).map_err(|_| RiccatiStatus::Singular)?;
        let (A, B) = lagged_system(p, &d, &lags);
        let (n, nf) = (A.nrows(), B.ncols());
        let nt = n - nf;
        let mut qa = DVector::zeros(n);
        qa.rows_mut(0, nt).copy_from(q);
        let Q = DMatrix::from_diagonal(&qa);
        let R = DMatrix::identity(nf, nf) * r;
        let P_T = DMatrix::identity(n, n) * p_t;
        let (K, _) = solve_time_invariant_doubling(&A, &B, &Q, &R, &P_T, horizon, DESIGN_STEP)?;
        let F_model = d.quads.iter().map(|q| q.thrust_vector).collect();
        let K_flown = K.clone();
        Ok(Self {
            p: p.clone(),
            desired: Desired::new(p, trajectory),
            K,
            fine: None,
            K_flown,
            F_model,
            lags,
            last_t: None,
        })
    }

    /// Takes over `other`'s lag states and clock (a redesign of the same team swapped in
    /// mid-flight).
    pub fn carry_state_from(&mut self, other: &ThrustVectorLqr) {
        if other.F_model.len() == self.F_model.len() {
            self.F_model.clone_from(&other.F_model);
        }
        self.last_t = other.last_t;
    }

    /// Each vehicle's modelled attitude lag \[s\].
    pub fn lags(&self) -> &[f64] {
        &self.lags
    }

    /// The steady gain (δF_cmd = −K [δx_T; δF]), 3 n_Q × (6 + 6n + 3 n_Q).
    pub fn gain(&self) -> &DMatrix<f64> {
        &self.K
    }

    /// Dual mode: `K_fine` (the gain of another design of the same system, see
    /// [`Self::gain`]) blends in over [`super::fine::FINE_BLEND`] once ‖δx_0‖ ≤ `radius`
    /// \[m\] and out beyond twice that; this design's gain flies outside.
    pub fn with_fine_gain(mut self, K_fine: DMatrix<f64>, radius: f64) -> Self {
        self.set_fine_gain(Some((K_fine, radius)));
        self
    }

    /// Replaces the fine gain (None: the coarse gain alone from now on); a new one blends
    /// in from nothing, as at the start.
    pub fn set_fine_gain(&mut self, fine: Option<(DMatrix<f64>, f64)>) {
        self.fine = fine.map(|(K, radius)| {
            let shape = K.shape();
            FineGain::new(GainSchedule::constant(K, DMatrix::zeros(0, 0)), EngageRadius::constant(radius), shape)
        });
    }

    /// The share of the fine gain in the law now (0 without one).
    pub fn fine_share(&self) -> f64 {
        self.fine.as_ref().map_or(0.0, FineGain::share)
    }

    /// The ‖δx_0‖ whose answer through `K` takes `share` of the thrust room of the
    /// vehicle with the least, the room of vehicle j being `max_thrust[j]` − ‖F_jd‖ at the
    /// design's setpoint (F_jd: its desired thrust vector) \[m\].
    pub fn engage_radius(K: &DMatrix<f64>, desired: &[Vector3<f64>], max_thrust: &[f64], share: f64) -> f64 {
        let mut radius = f64::INFINITY;
        for (j, (F, max)) in desired.iter().zip(max_thrust).enumerate() {
            let gain = K.view((3 * j, 0), (3, 3)).clone_owned().singular_values().max();
            radius = radius.min(share * (max - F.norm()).max(0.0) / gain.max(1e-12));
        }
        radius
    }

    /// The desired thrust vectors at the design's start (t = 0 of its trajectory).
    pub fn desired_thrust(&self) -> Option<Vec<Vector3<f64>>> {
        let d = self.desired.trajectory().sample(&self.p, 0.0).ok()?;
        Some(d.quads.iter().map(|q| q.thrust_vector).collect())
    }

    /// Follows `trajectory` from now on, with the same gains: it must keep the design's
    /// formation shape (the dynamics are invariant under translations of x_0, so the gains
    /// designed about one setpoint hold about any translate of it, and approximately along
    /// slow moves).
    pub fn set_trajectory(&mut self, trajectory: &FlatTrajectory) {
        self.desired = Desired::new(&self.p, trajectory);
    }

    /// The desired trajectory followed.
    pub fn trajectory(&self) -> &FlatTrajectory {
        self.desired.trajectory()
    }

    /// The paper's translational weights (0.5 on δx_0 and ξ_1, 0.75 on the rest).
    pub fn paper_weights(p: &SystemParams) -> DVector<f64> {
        let n = 6 + 6 * p.n();
        DVector::from_fn(n, |k, _| if k < 6 { 0.5 } else { 0.75 })
    }

    /// The thrust-vector commands at `t` for the (estimated) state `x`; call at the command
    /// rate (the lag model advances between calls).
    pub fn commands(&mut self, t: f64, x: &State) -> Option<Vec<ThrustCommand>> {
        self.commands_against(t, x, &[])
    }

    /// [`Self::commands`] against estimated external forces `disturbance` on the quadrotors'
    /// points (world frame; empty: none): each vehicle's thrust vector also cancels its
    /// own, F_j = F_jd − d̂_j − K e, so a steady wind or a gust on the vehicles leaves no
    /// offset for the LQR to carry (offset-free on what the filter estimates).
    pub fn commands_against(&mut self, t: f64, x: &State, disturbance: &[Vector3<f64>]) -> Option<Vec<ThrustCommand>> {
        let d = self.desired.at(&self.p, t)?.into_owned();
        let L = Layout::of(&self.p);
        let e = error_state(&self.p, x, &d);
        let idx = translational(&L);
        let nq = d.quads.len();
        let mut e_aug = DVector::zeros(idx.len() + 3 * nq);
        for (r, &k) in idx.iter().enumerate() {
            e_aug[r] = e[k];
        }
        let against = |j: usize| disturbance.get(j).copied().unwrap_or_else(Vector3::zeros);
        for (j, q) in d.quads.iter().enumerate() {
            let dF = self.F_model[j] - (q.thrust_vector - against(j));
            e_aug.fixed_rows_mut::<3>(idx.len() + 3 * j).copy_from(&dF);
        }
        self.K_flown.copy_from(&self.K);
        if let Some(fine) = self.fine.as_mut() {
            fine.blend_into(t, e.rows(0, 3).norm(), &mut self.K_flown);
        }
        let dF_cmd = &self.K_flown * e_aug;
        let dt = self.last_t.map_or(0.0, |s| (t - s).max(0.0));
        self.last_t = Some(t);
        Some(
            d.quads
                .iter()
                .enumerate()
                .map(|(j, q)| {
                    // Feed-forward led by the vehicle's lag: for F' = (F_cmd − F)/τ to give F_d,
                    // F_cmd = F_d + τ Ḟ_d, with Ḟ_d = ḟ R e3 + f R (Ω × e3) from flatness (a
                    // dead time inside τ is led to first order). PX4 with MC_ROLL_P 3.25
                    // (τ + d ≈ 0.3 s), faults mission, 8 seeds: worst ‖x₀ − x₀d‖ after the
                    // first step 16.6 → 10.7 mm; PX4 defaults and the geometric loop within
                    // 1 mm of before (the filter's noise).
                    let e3 = Vector3::z();
                    let F_dot = q.R * (e3 * q.f_dot + q.Omega.cross(&e3) * q.f);
                    let lead = F_dot * self.lags[j];
                    let cap = LEAD_CAP * q.f;
                    let lead = if lead.norm() > cap { lead * (cap / lead.norm()) } else { lead };
                    let F = q.thrust_vector + lead
                        - against(j)
                        - Vector3::new(dF_cmd[3 * j], dF_cmd[3 * j + 1], dF_cmd[3 * j + 2]);
                    // The lag model: the vehicle's thrust vector follows the command.
                    let alpha = (dt / self.lags[j]).min(1.0);
                    let lagged = self.F_model[j];
                    self.F_model[j] = lagged + (F - lagged) * alpha;
                    let heading = q.R.column(0);
                    let yaw = heading.y.atan2(heading.x);
                    let R = attitude_from_thrust(&F, yaw).unwrap_or(q.R);
                    let f = F.dot(&(x.R[j] * Vector3::z())).max(0.0);
                    ThrustCommand { F, R, Omega: q.Omega, f }
                })
                .collect(),
        )
    }
}
