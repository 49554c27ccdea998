//! A geometric error-state EKF for the whole team on R³ × (S²)ⁿ × SO(3)^{n_Q}.
//!
//! - Mean: the nonlinear model (RKMK4, tension-chain dynamics) under the commanded inputs.
//! - Covariance: in the reduced tangent coordinates z of [`crate::linearize::reduce`]
//!   (n_z = 6 + 4n + 6n_Q), so it stays well posed on the constraint manifold; propagated with
//!   Φ = exp(A_r Δ) of the variation linearisation about the current estimate (re-linearised
//!   at every update), plus white acceleration noise on δv_0, ϖ_i and δΩ_j.
//! - Update: a batch of measurements with one time stamp; corrections applied through the
//!   exponential maps (q ← exp(ξ^×) q, R ← R exp(η^×)); Joseph-form covariance.
//! - Messy telemetry ([`super::buffer`]): late and out-of-order measurements roll back to a
//!   checkpoint and re-propagate; gross errors are gated; divergence (mean NIS per degree of
//!   freedom far above 1) resets the filter to the quasi-static estimate.
#![allow(non_snake_case)]

use nalgebra::{DMatrix, DVector, Vector3};

use super::disturbance::{self, DisturbanceModel};
use super::measurement::{Measurement, Rejection, SensorNoise};
use crate::flatness::FlatSample;
use crate::linearize::{ZLayout, linearize, operating_point_with, reduce, reference_axis, retract_from};
use crate::model::{ChainDynamics, Inputs, Solve, State, SystemParams};
use crate::sim::Rkmk4;

/// Process noise: white accelerations driving the velocity-like coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProcessNoise {
    /// On v_0 \[m/s² /√Hz\].
    pub base: f64,
    /// On each link rate ω_i (tangent components) \[rad/s² /√Hz\].
    pub link: f64,
    /// On body rates Ω_j \[rad/s² /√Hz\].
    pub body: f64,
}

impl Default for ProcessNoise {
    fn default() -> Self {
        Self { base: 0.1, link: 0.2, body: 0.2 }
    }
}

/// Filter settings.
#[derive(Debug, Clone, PartialEq)]
pub struct EkfConfig {
    /// Measurement noise.
    pub noise: SensorNoise,
    /// Process noise.
    pub process: ProcessNoise,
    /// Mean-propagation step \[s\].
    pub step: f64,
    /// Per-measurement innovation gate on NIS (χ²₃ at 99.99% ≈ 21.1).
    pub gate: f64,
    /// How long late measurements are still accepted \[s\].
    pub window: f64,
    /// A vehicle silent for this long is flagged \[s\].
    pub silent_after: f64,
    /// Divergence: mean NIS per degree of freedom over `divergence_count` updates above this.
    pub divergence_nis: f64,
    /// Updates averaged for the divergence test.
    pub divergence_count: usize,
    /// After a start or reset, for this long the filter is converging: no divergence test,
    /// and the gate is widened by `grace_gate_factor` \[s\].
    pub grace: f64,
    /// Gate multiplier during the grace period.
    pub grace_gate_factor: f64,
    /// During the grace period the measurement noise is at least this: a filter told its
    /// sensors are far better than the linearisation error of a large initial error collapses
    /// its covariance on the first wrong linearisation and never recovers (measured: with
    /// a tenth of the default noise it ends 40° off).
    pub grace_noise_floor: SensorNoise,
    /// Measurements whose stamps lie within this of the first of them are fused as one
    /// instant (at the latest stamp) \[s\]: the same sample reaches the filter as
    /// ATTITUDE_QUATERNION's milliseconds and HIGHRES_IMU's microseconds, which convert to
    /// times a rounding apart (separately they cost an update each: 700 updates for 500
    /// sampling instants in 10 s of setpoint-3quad, p99 tick 1.4 ms instead of 0.6).
    pub coalesce: f64,
    /// The vehicles' onboard attitude loop, when the inputs given are attitude setpoints
    /// rather than moments (the service's case); None: the moments given are applied.
    pub servo: Option<super::servo::AttitudeServo>,
    /// Vehicle j's own loop where listed (identified), else `servo`.
    pub vehicle_servos: Vec<super::servo::AttitudeServo>,
    /// Initial standard deviations in z: (positions \[m\], link angles \[rad\], base velocity
    /// \[m/s\], link rates \[rad/s\], attitudes \[rad\], body rates \[rad/s\]).
    pub initial_sigma: [f64; 6],
    /// Horizontal disturbance forces on the quadrotors as filter states
    /// ([`super::disturbance`]); None: the paper's model only.
    pub disturbance: Option<DisturbanceModel>,
    /// 0: the covariance at every update (the dense EKF). k ≥ 1: the two-rate filter
    /// ([`super::two_rate`]): the mean at every batch with its period's P Hᵀ and S, the
    /// covariance's Riccati chain by a job of k periods, taken by
    /// [`super::HoseFilter::take_covariance_job`] to run beside the loop.
    pub lane_window: usize,
    /// The two-rate chain's step in sample intervals (0 and 1: every interval of the fastest
    /// kind). At k, each step propagates k intervals at once, and only the samples in its
    /// last interval update the estimate (the mean lane skips the others): a k-th of the
    /// chain's products per second for a k-th of the data, with the same alignment of
    /// samples to steps as at 1. For hoses where the job outruns its window.
    pub lane_stride: usize,
    /// After a start or a reset, the two-rate filter updates densely this long \[s\] before
    /// its chain starts ([`super::two_rate`]: a job's linearisation is frozen over its
    /// periods, which holds once the corrections are small, not while they are the start's
    /// large ones).
    pub lane_dense_start: f64,
}

/// The two-rate filter's dense start ([`EkfConfig::lane_dense_start`]) \[s\]. On the 10 m
/// hose's take-off (the vehicles holding on their own, the estimate started from the hanging
/// shape while the hose still swings), a chain started at the first update diverged at once:
/// its accelerometer residuals grew from 0.1 to 2 m/s² in 0.1 s, about half of all
/// measurements were gated from then on, and the estimate never settled. Started after 0.1 s
/// of dense updates (6 batches) it gated none in 30 s; after 0.03 s (3 batches) it diverged.
pub const LANE_DENSE_START: f64 = 0.2;

impl Default for EkfConfig {
    fn default() -> Self {
        Self {
            noise: SensorNoise::default(),
            process: ProcessNoise::default(),
            step: 1e-3,
            gate: 21.1,
            window: 0.5,
            silent_after: 0.5,
            divergence_nis: 25.0,
            divergence_count: 10,
            grace: 1.0,
            grace_gate_factor: 10.0,
            grace_noise_floor: SensorNoise::default(),
            coalesce: 1e-6,
            servo: None,
            vehicle_servos: Vec::new(),
            initial_sigma: [0.05, 0.3, 0.2, 0.3, 0.05, 0.2],
            disturbance: None,
            lane_window: 0,
            lane_stride: 1,
            lane_dense_start: LANE_DENSE_START,
        }
    }
}

/// The filter's state at one time (mean, covariance in z, bases' reference axes).
#[derive(Debug, Clone)]
pub struct Belief {
    /// Time \[s\].
    pub t: f64,
    /// Mean.
    pub x: State,
    /// Covariance in reduced coordinates.
    pub P: DMatrix<f64>,
    /// Reference axis of each link's tangent basis.
    pub axes: Vec<Vector3<f64>>,
    /// The reduced A of the last update's linearisation (about the estimate just before that
    /// update), reused by the next propagation instead of linearising again (augmented with
    /// the disturbance states when the filter has them).
    pub A_r: Option<DMatrix<f64>>,
    /// Horizontal disturbance force on each quadrotor (world frame, z = 0) \[N\]: empty
    /// without [`EkfConfig::disturbance`].
    pub d: Vec<Vector3<f64>>,
}

impl Belief {
    /// The belief at `x`, time `t`, with the configured initial covariance (and zero
    /// disturbances, if the filter has them).
    pub fn new(p: &SystemParams, cfg: &EkfConfig, t: f64, x: State) -> Self {
        let base = initial_covariance(p, &cfg.initial_sigma);
        let (P, d) = match &cfg.disturbance {
            None => (base, Vec::new()),
            Some(m) => {
                let (nz, nd) = (base.nrows(), disturbance::count(p, m));
                let mut P = DMatrix::zeros(nz + nd, nz + nd);
                P.view_mut((0, 0), (nz, nz)).copy_from(&base);
                for k in nz..nz + nd {
                    P[(k, k)] = m.initial * m.initial;
                }
                (P, vec![Vector3::zeros(); p.n_q()])
            }
        };
        Self { t, axes: x.q.iter().map(reference_axis).collect(), x, P, A_r: None, d }
    }

    /// While `frozen`, the disturbances are known, not estimated: their rows and columns of
    /// P are zero (a fixed 1 N of uncertainty that no measurement may reduce would inflate
    /// every state's covariance through the dynamics). Once thawed, a zero block starts again
    /// at `initial` \[N\].
    /// `per_quad`: components of each vehicle's disturbance.
    pub fn hold_disturbances(&mut self, frozen: bool, initial: f64, per_quad: usize) {
        let nd = per_quad * self.d.len();
        let n = self.P.nrows();
        if nd == 0 || n < nd {
            return;
        }
        let at = n - nd;
        if frozen {
            self.P.rows_mut(at, nd).fill(0.0);
            self.P.columns_mut(at, nd).fill(0.0);
        } else if (at..n).all(|k| self.P[(k, k)] == 0.0) {
            for k in at..n {
                self.P[(k, k)] = initial * initial;
            }
        }
    }

    /// Re-opens quadrotor `j`'s disturbance estimate: its variance to at least `initial²`,
    /// its correlations dropped. For when its accelerometer was refused in the rotor plane:
    /// the force changed more than the filter believed it could (a wind, a gust), and is to
    /// be learnt again rather than refused until the refusals look like a lost filter.
    pub fn reopen_disturbance(&mut self, j: usize, m: &disturbance::DisturbanceModel) {
        let (per_quad, n) = (m.per_quad(), self.P.nrows());
        let Some(first) = n.checked_sub(per_quad * self.d.len()) else { return };
        if j >= self.d.len() {
            return;
        }
        for k in first + per_quad * j..first + per_quad * (j + 1) {
            let v = self.P[(k, k)].max(m.initial * m.initial);
            self.P.row_mut(k).fill(0.0);
            self.P.column_mut(k).fill(0.0);
            self.P[(k, k)] = v;
        }
    }

    /// The external forces on the points that the disturbance estimates are (empty without).
    pub fn external(&self, p: &SystemParams) -> Vec<Vector3<f64>> {
        if self.d.is_empty() { Vec::new() } else { disturbance::point_forces(p, &self.d) }
    }
}

/// The operating point, linearisation and reduction about `x` under `inputs` with the
/// belief's disturbances, and the reduced A (augmented when the filter has disturbances);
/// the disturbance response too.
pub(super) fn linear_model(
    p: &SystemParams,
    cfg: &EkfConfig,
    b: &Belief,
    t: f64,
    x: &State,
    inputs: &Inputs,
) -> Option<LinearModel> {
    let external = b.external(p);
    let op = operating_point_with(p, t, x, inputs, &external)?;
    let lin = linearize(p, &op);
    let mut red = reduce(&lin, &op, Some(&b.axes));
    let response = match &cfg.disturbance {
        None => None,
        Some(m) => {
            let mut u = vec![Vector3::zeros(); p.n() + 1];
            crate::model::point_forces(p, x, inputs, &external, &mut u);
            let r = disturbance::response(p, m, x, inputs, &u)?;
            red.A = disturbance::augment(&red.A, &red.T_pinv, &r, m);
            Some(r)
        }
    };
    Some((op, lin, red, response))
}

/// The operating point, the linearisation, its reduction (A augmented with the disturbance
/// states when the filter has them) and the disturbance response.
pub(super) type LinearModel =
    (FlatSample, crate::linearize::Linearization, crate::linearize::Reduced, Option<disturbance::Response>);

/// The initial covariance from per-block standard deviations.
pub fn initial_covariance(p: &SystemParams, sigma: &[f64; 6]) -> DMatrix<f64> {
    let z = ZLayout::of(&crate::linearize::Layout::of(p));
    let mut d = DVector::zeros(z.nz());
    let mut set = |at: usize, len: usize, s: f64| d.rows_mut(at, len).fill(s * s);
    if z.has_base() {
        set(z.dx0(), 3, sigma[0]);
        set(z.dv0(), 3, sigma[2]);
    }
    for i in 1..=p.n() {
        set(z.zeta(i), 2, sigma[1]);
        set(z.varpi(i), 2, sigma[3]);
    }
    for j in 0..p.n_q() {
        set(z.eta(j), 3, sigma[4]);
        set(z.dOmega(j), 3, sigma[5]);
    }
    DMatrix::from_diagonal(&d)
}

pub use crate::math::expm::expm;

/// Propagates `b` to time `t` with inputs `inputs_at(t, x)` (held over each mean step; the
/// state argument lets a vehicle's attitude loop close on the mean). Returns `false` if the
/// model became singular.
pub fn propagate(
    p: &SystemParams,
    cfg: &EkfConfig,
    b: &mut Belief,
    t: f64,
    inputs_at: &dyn Fn(f64, &State) -> Inputs,
    integrator: &mut Rkmk4<ChainDynamics>,
) -> bool {
    let dt_total = t - b.t;
    if dt_total <= 0.0 {
        return true;
    }
    // Covariance: the linearisation of the last update, or about the estimate now.
    let A_r = match b.A_r.take() {
        Some(a) => a,
        None => {
            let u0 = inputs_at(b.t, &b.x);
            let Some((_, _, red, _)) = linear_model(p, cfg, b, b.t, &b.x, &u0) else { return false };
            red.A
        }
    };
    let Phi = expm(&(&A_r * dt_total));
    let mut P = &Phi * &b.P * Phi.transpose();
    add_process_noise(p, cfg, &mut P, dt_total);
    if !is_finite(&P) {
        return false;
    }
    b.P = P;
    propagate_mean(p, cfg, b, t, inputs_at, integrator)
}

/// Propagates `b`'s mean (not its covariance) to time `t`: the nonlinear model, the
/// disturbances held over the interval, then decayed. Returns `false` if the model became
/// singular.
pub fn propagate_mean(
    p: &SystemParams,
    cfg: &EkfConfig,
    b: &mut Belief,
    t: f64,
    inputs_at: &dyn Fn(f64, &State) -> Inputs,
    integrator: &mut Rkmk4<ChainDynamics>,
) -> bool {
    let dt_total = t - b.t;
    if dt_total <= 0.0 {
        return true;
    }
    let external = b.external(p);
    let steps = (dt_total / cfg.step).ceil().max(1.0) as usize;
    let h = dt_total / steps as f64;
    for k in 0..steps {
        let u = inputs_at(b.t + k as f64 * h, &b.x);
        if integrator.step(p, &mut b.x, &u, &external, h) == Solve::Singular || !b.x.is_finite() {
            return false;
        }
    }
    if let Some(m) = &cfg.disturbance {
        let decay = (-dt_total / m.tau).exp();
        b.d.iter_mut().for_each(|d| *d *= decay);
    }
    b.t = t;
    true
}

pub use crate::math::is_finite;

/// Adds one period's process noise q² dt on the diagonal of `P` (base velocity, link rates,
/// body rates and, unless frozen, the disturbance random walks).
pub(crate) fn add_process_noise(p: &SystemParams, cfg: &EkfConfig, P: &mut DMatrix<f64>, dt: f64) {
    let z = ZLayout::of(&crate::linearize::Layout::of(p));
    let mut add = |at: usize, len: usize, q: f64| {
        for k in at..at + len {
            P[(k, k)] += q * q * dt;
        }
    };
    if z.has_base() {
        add(z.dv0(), 3, cfg.process.base);
    }
    for i in 1..=p.n() {
        add(z.varpi(i), 2, cfg.process.link);
    }
    for j in 0..p.n_q() {
        add(z.dOmega(j), 3, cfg.process.body);
    }
    if let Some(m) = cfg.disturbance.filter(|m| !m.frozen) {
        let per_quad = m.per_quad();
        for k in 0..disturbance::count(p, &m) {
            add(z.nz() + k, 1, if k % per_quad == 2 { m.vertical_rate } else { m.rate });
        }
    }
}

/// Outcome of a batch update.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct UpdateReport {
    /// Measurements used.
    pub accepted: usize,
    /// Measurements refused by the gate.
    pub gated: Vec<Rejection>,
    /// NIS of the accepted batch.
    pub nis: f64,
    /// Its degrees of freedom.
    pub dof: usize,
    /// Per accelerometer measurement in the batch, gated or not: (quadrotor, the body-z
    /// specific force measured − predicted \[m/s²\]): what a thrust-effectiveness estimate
    /// learns from (the axis the thrust acts along).
    pub thrust_residuals: Vec<(usize, f64)>,
    /// The quadrotors whose accelerometer the gate refused on its rotor-plane rows (what
    /// the horizontal disturbances answer for).
    pub gated_force: Vec<usize>,
}

/// Stacked residual, Jacobian in full coordinates δx (disturbance columns after them), and noise variances of
/// `batch` at state `x`, the reduction T at `x` and the (augmented) reduced A.
type Stacked = (DVector<f64>, DMatrix<f64>, DVector<f64>, DMatrix<f64>, DMatrix<f64>);

fn stack(
    p: &SystemParams,
    cfg: &EkfConfig,
    b: &Belief,
    x: &State,
    batch: &[&Measurement],
    inputs: &Inputs,
) -> Option<Stacked> {
    let model = linear_model(p, cfg, b, b.t, x, inputs)?;
    let (r, H, Rn) = stack_at(p, cfg, &model, batch);
    let (_, _, red, _) = model;
    Some((r, H, Rn, red.T, red.A))
}

/// The stacked residual, Jacobian in full coordinates δx (disturbance columns after them) and
/// noise variances of `batch` about a linear model.
pub(super) fn stack_at(
    p: &SystemParams,
    cfg: &EkfConfig,
    model: &LinearModel,
    batch: &[&Measurement],
) -> (DVector<f64>, DMatrix<f64>, DVector<f64>) {
    let (op, lin, red, response) = model;
    let dof: usize = batch.iter().map(|m| m.dim()).sum();
    let nd = response.as_ref().map_or(0, |r| r.rates.ncols());
    let nx = red.T.nrows();
    let (mut r, mut H, mut Rn) = (DVector::zeros(dof), DMatrix::zeros(dof, nx + nd), DVector::zeros(dof));
    let mut at = 0;
    for m in batch {
        let (ri, Hi) = m.model(p, op, &lin.A);
        let d = ri.len();
        r.rows_mut(at, d).copy_from(&ri);
        H.view_mut((at, 0), (d, nx)).copy_from(&Hi);
        // The accelerometer feels the disturbances: ∂(R_jᵀ a_j)/∂d_c = R_jᵀ ∂a_j/∂d_c, in
        // the rotor plane only: along the thrust axis the residual is the thrust
        // effectiveness κ_j's to learn, and two estimates of one residual would fight.
        // With a vertical component (no κ_j beside it), the whole residual.
        let thrust_axis_too = cfg.disturbance.is_some_and(|d| d.vertical);
        if let (Some(resp), super::measurement::Observation::SpecificForce(_)) = (&response, &m.observation) {
            let Rt = op.quads[m.quad].R.transpose();
            for c in 0..nd {
                let mut col = Rt * resp.accel[c][m.quad];
                if !thrust_axis_too {
                    col.z = 0.0;
                }
                H.view_mut((at, nx + c), (3, 1)).copy_from(&col);
            }
        }
        Rn.rows_mut(at, d).fill(m.sigma(&cfg.noise).powi(2));
        at += d;
    }
    (r, H, Rn)
}

/// The gate on one measurement `m` with residual `r` and its block `S` of the innovation
/// covariance: refused (its rejection returned) when its NIS passes `gate` · d / 3 (d its
/// dimension); a refused accelerometer whose rotor-plane NIS passes `gate` · 2 / 3 is noted
/// in `gated_force` (what the horizontal disturbances answer for).
pub(super) fn gate_one(
    m: &Measurement,
    S: &DMatrix<f64>,
    r: &DVector<f64>,
    gate: f64,
    gated_force: &mut Vec<usize>,
) -> Option<Rejection> {
    let d = m.dim();
    let nis = S.clone().cholesky().map(|c| (r.transpose() * c.solve(r))[(0, 0)]).unwrap_or(f64::INFINITY);
    if nis <= gate * d as f64 / 3.0 {
        return None;
    }
    if matches!(m.observation, super::measurement::Observation::SpecificForce(_)) && plane_nis(S, r) > gate * 2.0 / 3.0
    {
        gated_force.push(m.quad);
    }
    Some(Rejection::Gated { quad: m.quad, t: m.t, nis })
}

/// Updates `b` with measurements all taken at `b.t` (the caller propagated to it), with the
/// inputs `inputs` in force. Each measurement is first gated on its own NIS (χ² threshold
/// `gate` per 3 degrees of freedom); the accepted ones
/// form one batch. When the batch is far from its prediction (NIS per degree of freedom above
/// [`ITERATE_ABOVE`]) the update is iterated Gauss–Newton style (IEKF), re-linearising the
/// measurement models at the corrected state, which keeps large initial errors from making
/// the filter overconfident.
pub fn update(
    p: &SystemParams,
    cfg: &EkfConfig,
    b: &mut Belief,
    batch: &[Measurement],
    inputs: &Inputs,
    gate: f64,
) -> Option<UpdateReport> {
    let (r_all, H_full, R_all, T, A_r) = stack(p, cfg, b, &b.x, &batch.iter().collect::<Vec<_>>(), inputs)?;
    b.A_r = Some(A_r);
    let H_all = to_z(&H_full, &T);
    // One product for every innovation covariance: S = H P Hᵀ + R (its diagonal blocks gate
    // the measurements one by one, its accepted rows and columns make the batch's).
    let PHt_all = &b.P * H_all.transpose();
    let mut S_all = &H_all * &PHt_all;
    for (k, v) in R_all.iter().enumerate() {
        S_all[(k, k)] += v;
    }
    let mut gated = Vec::new();
    let mut accepted: Vec<&Measurement> = Vec::with_capacity(batch.len());
    let mut rows: Vec<usize> = Vec::with_capacity(r_all.len());
    let mut thrust_residuals = Vec::new();
    let mut gated_force = Vec::new();
    let mut at = 0;
    for m in batch {
        let d = m.dim();
        if matches!(m.observation, super::measurement::Observation::SpecificForce(_)) {
            thrust_residuals.push((m.quad, r_all[at + 2]));
        }
        let S = S_all.view((at, at), (d, d)).into_owned();
        let r = r_all.rows(at, d).into_owned();
        if let Some(rejection) = gate_one(m, &S, &r, gate, &mut gated_force) {
            gated.push(rejection);
        } else {
            accepted.push(m);
            rows.extend(at..at + d);
        }
        at += d;
    }
    let dof = rows.len();
    if dof == 0 {
        return Some(UpdateReport { accepted: 0, gated, nis: 0.0, dof: 0, thrust_residuals, gated_force });
    }
    let nz = b.P.nrows();
    let prior = b.x.clone();
    // The accepted rows of the first stack; Jacobians stay in the prior's tangent
    // coordinates z (δx = T z about the prior).
    let mut r = r_all.select_rows(&rows);
    let mut H = H_all.select_rows(&rows);
    let Rn = R_all.select_rows(&rows);
    let Rm = DMatrix::from_diagonal(&Rn);
    let mut PHt = PHt_all.select_columns(&rows);
    let mut S = S_all.select_rows(&rows).select_columns(&rows);
    let mut z = DVector::zeros(nz);
    let mut nis = f64::NAN;
    let mut K = DMatrix::zeros(nz, dof);
    for iteration in 0..=MAX_ITERATIONS {
        // K = P Hᵀ S⁻¹ through S⁻¹ from its Cholesky factor: products instead of triangular
        // solves with many right-hand sides.
        let S_inv = S.clone().cholesky()?.inverse();
        K = &PHt * &S_inv;
        if cfg.disturbance.is_some_and(|m| m.frozen) {
            // Frozen disturbances: their rows of the gain are zero (the Joseph form below
            // keeps P right for any gain).
            let nz0 = T.ncols();
            K.rows_mut(nz0, nz - nz0).fill(0.0);
        }
        // Gauss–Newton: z ← K (r(x_i) + H_i z_i); the first pass is the plain EKF.
        let innovation = &r + &H * &z;
        if iteration == 0 {
            nis = (r.transpose() * &S_inv * &r)[(0, 0)];
        }
        z = &K * innovation;
        if iteration == MAX_ITERATIONS || nis / (dof as f64) < ITERATE_ABOVE {
            break;
        }
        let xi = retract_from(p, &prior, &(&T * z.rows(0, T.ncols())));
        let Some((ri, Hi, _, _, _)) = stack(p, cfg, b, &xi, &accepted, inputs) else { break };
        (r, H) = (ri, to_z(&Hi, &T));
        PHt = &b.P * H.transpose();
        S = &H * &PHt + &Rm;
    }
    let (x, d) = corrected(p, cfg, &prior, &b.d, &T, &z);
    // The Joseph form (I − KH) P (I − KH)ᵀ + K R Kᵀ (right for any gain K), expanded with
    // P Hᵀ: P − K (PHᵀ)ᵀ − PHᵀ Kᵀ + K (H PHᵀ + R) Kᵀ, in O(n_z² m) instead of O(n_z³).
    let K_PHt = &K * PHt.transpose();
    let K_S = &K * (&H * &PHt + &Rm);
    let mut P = &b.P - &K_PHt - K_PHt.transpose() + K_S * K.transpose();
    let Pt = P.transpose();
    P = (P + Pt) * 0.5;
    // A non-finite correction (an ill-conditioned innovation covariance passes nalgebra's
    // Cholesky with NaNs in it) must never reach the belief: the caller resets instead.
    if !x.is_finite() || !is_finite(&P) || d.iter().any(|v| !v.iter().all(|c| c.is_finite())) {
        return None;
    }
    b.x = x;
    b.P = P;
    b.d = d;
    refresh_axes(p, b);
    Some(UpdateReport { accepted: accepted.len(), gated, nis, dof, thrust_residuals, gated_force })
}

/// The state and disturbances after a correction z in reduced coordinates about `prior`
/// (δx = T z, retracted; the disturbances after z's first T.ncols() entries, each bounded by
/// the model's `max`).
pub(super) fn corrected(
    p: &SystemParams,
    cfg: &EkfConfig,
    prior: &State,
    d: &[Vector3<f64>],
    T: &DMatrix<f64>,
    z: &DVector<f64>,
) -> (State, Vec<Vector3<f64>>) {
    let mut x = retract_from(p, prior, &(T * z.rows(0, T.ncols())));
    x.project_omega();
    let mut d = d.to_vec();
    if let Some(m) = &cfg.disturbance {
        let (nz, per_quad) = (T.ncols(), m.per_quad());
        for (j, dj) in d.iter_mut().enumerate() {
            for c in 0..per_quad {
                dj[c] += z[nz + per_quad * j + c];
            }
            if dj.norm() > m.max {
                *dj *= m.max / dj.norm();
            }
        }
    }
    (x, d)
}

/// The NIS of an accelerometer residual's rotor-plane rows (body x, y) alone.
pub(super) fn plane_nis(S: &DMatrix<f64>, r: &DVector<f64>) -> f64 {
    let (S2, r2) = (S.view((0, 0), (2, 2)).into_owned(), r.rows(0, 2).into_owned());
    S2.cholesky().map_or(f64::INFINITY, |c| (r2.transpose() * c.solve(&r2))[(0, 0)])
}

/// [H_x T, H_d]: a Jacobian in full coordinates (and disturbance columns after them) in the
/// reduced coordinates of the prior's T.
pub(super) fn to_z(H: &DMatrix<f64>, T: &DMatrix<f64>) -> DMatrix<f64> {
    let (nx, nz) = (T.nrows(), T.ncols());
    let nd = H.ncols() - nx;
    let mut out = DMatrix::zeros(H.nrows(), nz + nd);
    out.view_mut((0, 0), (H.nrows(), nz)).copy_from(&(H.columns(0, nx) * T));
    if nd > 0 {
        out.view_mut((0, nz), (H.nrows(), nd)).copy_from(&H.columns(nx, nd));
    }
    out
}

/// Batch NIS per degree of freedom above which the update is iterated.
pub const ITERATE_ABOVE: f64 = 2.0;
/// Extra Gauss–Newton iterations at most.
const MAX_ITERATIONS: usize = 3;

/// Re-picks a link's basis reference axis when the estimate's q_i comes too close to it, and
/// rotates that link's covariance blocks into the new basis.
pub(super) fn refresh_axes(p: &SystemParams, b: &mut Belief) {
    const MIN_SINE: f64 = 0.3;
    let z = ZLayout::of(&crate::linearize::Layout::of(p));
    for i in 1..=p.n() {
        let q = b.x.q[i - 1];
        if b.axes[i - 1].cross(&q).norm() >= MIN_SINE {
            continue;
        }
        let basis = |e: &Vector3<f64>| {
            let b1 = e.cross(&q).normalize();
            nalgebra::Matrix3x2::from_columns(&[b1, q.cross(&b1)])
        };
        let new_axis = reference_axis(&q);
        let rot = basis(&new_axis).transpose() * basis(&b.axes[i - 1]);
        let mut J = DMatrix::<f64>::identity(b.P.nrows(), b.P.nrows());
        for at in [z.zeta(i), z.varpi(i)] {
            J.fixed_view_mut::<2, 2>(at, at).copy_from(&rot);
        }
        b.P = &J * &b.P * J.transpose();
        b.axes[i - 1] = new_axis;
        b.A_r = None; // it was in the old basis
    }
}
