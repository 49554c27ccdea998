//! The two-rate hose filter (issue 20): the mean at every update, the covariance ahead of it.
//!
//! The dense EKF's cycle is O(n_z³) in its covariance (re-linearisation, Φ = exp(A_r Δ),
//! Φ P Φᵀ), which at n = 60 under 6 vehicles is 34 ms: more than a 50 Hz tick. Here the
//! filter runs in two lanes:
//! - **the covariance lane** ([`CovarianceJob::run`], O(n_z³) per period, meant to run
//!   beside the control loop): the Riccati recursion of the EKF on the nominal schedule (every
//!   measurement kind at its own measured rate), a few periods ahead of the mean, each job
//!   linearised once about the latest mean. Each period leaves its prior P⁻ seen through
//!   every kind's H: P⁻Hᵀ and S = H P⁻ Hᵀ + R.
//! - **the mean lane** ([`Lane::update`], every batch, O(n) in the hose plus O(n_z m²)): the
//!   nonlinear mean propagation, each measurement's residual from the O(n) chain dynamics,
//!   the gate on S, and the correction z = (P Hᵀ)[:, rows] S[rows, rows]⁻¹ r on the rows the
//!   batch has, from the period it falls in. Batches within one period (vehicles whose
//!   clocks differ) downdate that period's prior between them: P = P⁻ − U Uᵀ.
//!
//! What it gives up against the dense EKF, measured in docs/performance.md: the covariance
//! follows the schedule, not the measurements that arrived (a gated or missing one is still
//! counted) and on a grid (vehicles sampling between its periods are counted at their
//! ends), each job's linearisation is frozen over its periods (about the reference, see
//! [`REFERENCE_SHAPE_TOLERANCE`]), the update is not iterated (no IEKF), and a kind not yet
//! in the chain waits for the next job.
#![allow(non_snake_case)]

use std::collections::VecDeque;
use std::sync::Arc;

use nalgebra::{DMatrix, DVector};

use super::ekf::{
    Belief, EkfConfig, UpdateReport, add_process_noise, corrected, expm, gate_one, is_finite, linear_model,
    refresh_axes, stack_at, to_z,
};
use super::measurement::{Measurement, Observation};
use crate::linearize::{Layout, operating_point_with, tangent};
use crate::model::{Inputs, SystemParams};

/// Which measurement a block of the gain's rows answers: (vehicle, kind, link).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Slot {
    quad: usize,
    kind: u8,
    link: usize,
}

impl Slot {
    /// The slot of `m` (markers and load cells by their link).
    pub fn of(m: &Measurement) -> Self {
        let (kind, link) = match &m.observation {
            Observation::Position(_) => (0, 0),
            Observation::Velocity(_) => (1, 0),
            Observation::Attitude(_) => (2, 0),
            Observation::BodyRates(_) => (3, 0),
            Observation::SpecificForce(_) => (4, 0),
            Observation::Marker { link, .. } => (5, *link),
            Observation::LoadCell { link, .. } => (6, *link),
        };
        Self { quad: m.quad, kind, link }
    }
}

/// What one job's periods share: the measurement kinds (with their first row), their H in
/// z at the job's linearisation, and the reference axes z is in.
#[derive(Debug)]
struct Shared {
    slots: Vec<(Slot, usize)>,
    H: DMatrix<f64>,
    axes: Vec<nalgebra::Vector3<f64>>,
}

/// One period of the chain.
#[derive(Debug, Clone)]
struct Period {
    /// Its nominal time \[s\].
    t: f64,
    /// P⁻ (for [`Lane::covariance`]).
    prior: DMatrix<f64>,
    /// P⁻ Hᵀ for every kind (rows of frozen disturbances zero).
    PHt: DMatrix<f64>,
    /// H P⁻ Hᵀ + R for every kind.
    S: DMatrix<f64>,
    shared: Arc<Shared>,
}

/// A job's result: its periods and the chain's end (the posterior after the last).
#[derive(Debug, Clone)]
pub struct LaneGain {
    periods: Vec<Period>,
    /// The chain's end \[s\].
    pub t: f64,
    /// The posterior covariance there.
    pub P: DMatrix<f64>,
    /// Its reference axes.
    pub axes: Vec<nalgebra::Vector3<f64>>,
}

/// A measurement kind on the nominal schedule: an exemplar (its value unused) and its
/// measured interval.
#[derive(Debug, Clone)]
pub struct Scheduled {
    /// One measurement of the kind.
    pub exemplar: Measurement,
    /// Its interval \[s\].
    pub interval: f64,
    /// Its last time \[s\].
    pub last: f64,
    /// Whether `interval` is measured yet.
    measured: bool,
}

/// The state and inputs at a time that the chain is to be linearised about (the desired
/// trajectory), if there is one.
pub type Reference = Arc<dyn Fn(f64) -> Option<(crate::model::State, Inputs)> + Send + Sync>;

/// A job's linearisation point: the reference at a time.
#[derive(Clone)]
pub struct About {
    /// The reference.
    pub reference: Reference,
    /// The time to read it at (the job's middle period) \[s\].
    pub t: f64,
}

impl std::fmt::Debug for About {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "About {{ t: {} }}", self.t)
    }
}

/// The reference stands in for the mean as the chain's linearisation point unless the
/// shapes are far apart: a link or an attitude more than this off \[rad\] (a team on its own
/// hold, far off its trajectory, linearises about its estimate). Generous on purpose: while
/// an estimate converges, its shape is the wrong one, not the reference's (at 0.3 rad,
/// setpoint-2quad's 20 seeds fell back to their converging estimates and ended 14.6° off;
/// with no bound 0.91°).
pub const REFERENCE_SHAPE_TOLERANCE: f64 = 1.0;

/// Whether `a` and `b` have the same shape to [`REFERENCE_SHAPE_TOLERANCE`].
fn same_shape(a: &crate::model::State, b: &crate::model::State) -> bool {
    let links = a.q.iter().zip(&b.q).all(|(x, y)| x.dot(y).clamp(-1.0, 1.0).acos() <= REFERENCE_SHAPE_TOLERANCE);
    let quads =
        a.R.iter()
            .zip(&b.R)
            .all(|(x, y)| crate::math::so3::log(&(x.transpose() * y)).norm() <= REFERENCE_SHAPE_TOLERANCE);
    links && quads
}

/// One run of the covariance lane: everything it needs, owned (it may run on another thread).
#[derive(Debug, Clone)]
pub struct CovarianceJob {
    /// The system.
    pub p: SystemParams,
    /// The filter's settings as in force.
    pub cfg: EkfConfig,
    /// The chain's end (time, covariance, axes) with the mean and disturbances to
    /// linearise about.
    pub belief: Belief,
    /// The mean's time \[s\].
    pub t_mean: f64,
    /// The inputs in force then.
    pub inputs: Inputs,
    /// The reference to linearise about instead of the mean (where the shapes agree).
    pub about: Option<About>,
    /// The kinds measured and their rates.
    pub schedule: Vec<Scheduled>,
    /// The chain's period \[s\].
    pub period: f64,
    /// Periods to add.
    pub periods: usize,
    /// Sample intervals per period ([`EkfConfig::lane_stride`]): only the samples in a
    /// period's last interval update the chain.
    pub stride: usize,
}

impl CovarianceJob {
    /// The next `periods` periods of the chain; None if the model is singular or the
    /// covariance not finite.
    pub fn run(self) -> Option<LaneGain> {
        let CovarianceJob { p, cfg, mut belief, t_mean, inputs, about, schedule, period, periods, stride } = self;
        if schedule.is_empty() || period.is_nan() || period <= 0.0 {
            return None;
        }
        refresh_axes(&p, &mut belief);
        // The chain runs periods ahead of the mean: about a stale estimate, the hose's stiff
        // modes (tens of rad/s) turn its covariance wrong within the job (setpoint-2quad, 20
        // seeds, 5 periods a job: the link angles diverged to 21°; about the reference 0.91°
        // against the dense EKF's 0.77°).
        let sampled = about.and_then(|a| (a.reference)(a.t).map(|(x, u)| (x, u, a.t)));
        let (x, inputs, t_lin) = match sampled {
            Some((x, u, t)) if same_shape(&x, &belief.x) && x.is_finite() => (x, u, t),
            _ => (belief.x.clone(), inputs, t_mean),
        };
        let model = linear_model(&p, &cfg, &belief, t_lin, &x, &inputs)?;
        let (T, A_r) = (&model.2.T, &model.2.A);
        let frozen = cfg.disturbance.is_some_and(|m| m.frozen);
        let nz0 = T.ncols();
        let refs: Vec<&Measurement> = schedule.iter().map(|s| &s.exemplar).collect();
        let (_, H_full, Rn) = stack_at(&p, &cfg, &model, &refs);
        let H = to_z(&H_full, T);
        let mut slots = Vec::with_capacity(schedule.len());
        let mut at = 0;
        for s in &schedule {
            slots.push((Slot::of(&s.exemplar), at));
            at += s.exemplar.dim();
        }
        let shared = Arc::new(Shared { slots, H, axes: belief.axes.clone() });
        let H = &shared.H;
        let Phi = expm(&(A_r * period));
        let (mut P, mut t) = (belief.P, belief.t);
        let mut out = Vec::with_capacity(periods);
        for _ in 0..periods {
            let next = t + period;
            let mut prior = &Phi * &P * Phi.transpose();
            add_process_noise(&p, &cfg, &mut prior, period);
            let mut PHt = &prior * H.transpose();
            if frozen {
                PHt.rows_mut(nz0, PHt.nrows() - nz0).fill(0.0);
            }
            let mut S = H * &PHt;
            for (k, v) in Rn.iter().enumerate() {
                S[(k, k)] += v;
            }
            // The kinds due in (t, next] update the chain; at a stride, in its last interval.
            let from = if stride > 1 { next - period / stride as f64 } else { t };
            let rows: Vec<usize> = schedule
                .iter()
                .zip(&shared.slots)
                .filter(|(s, _)| due(s, from, next))
                .flat_map(|(s, (_, at))| *at..*at + s.exemplar.dim())
                .collect();
            P = if rows.is_empty() {
                prior.clone()
            } else {
                let G = PHt.select_columns(&rows);
                let Si = S.select_rows(&rows).select_columns(&rows);
                let W = G.transpose();
                let KGt = &G * Si.cholesky()?.solve(&W);
                let post = &prior - KGt;
                (&post + post.transpose()) * 0.5
            };
            out.push(Period { t: next, prior, PHt, S, shared: shared.clone() });
            t = next;
        }
        (is_finite(&P) && out.iter().all(|q| is_finite(&q.PHt) && is_finite(&q.S))).then_some(LaneGain {
            periods: out,
            t,
            P,
            axes: belief.axes,
        })
    }
}

/// Whether a sample of `s` (every `interval` from its last time) falls in (a, b].
fn due(s: &Scheduled, a: f64, b: f64) -> bool {
    // A sample exactly on a period's end belongs to it, not to the next, whatever the
    // rounding of the times.
    let k = |t: f64| ((t - s.last) / s.interval + 1e-6).floor();
    k(b) > k(a)
}

/// The period of a kind whose interval is not measured yet \[s\] (a 50 Hz stream).
pub const DEFAULT_PERIOD: f64 = 0.02;

/// The mean lane: the chain's periods ahead, the downdate within the period in use, and
/// the kinds measured with their rates.
#[derive(Debug, Clone, Default)]
pub struct Lane {
    periods: VecDeque<Period>,
    /// The chain's end (time, posterior) for the next job; None before the first.
    end: Option<(f64, Vec<nalgebra::Vector3<f64>>)>,
    /// The downdate of the period in use (its time) since its prior.
    U: Option<(f64, DMatrix<f64>)>,
    schedule: Vec<Scheduled>,
    /// A job was taken and its gain not yet installed.
    outstanding: bool,
    /// Counts resets: a job from before the last one is not installed.
    generation: u64,
    /// Sample intervals per period ([`EkfConfig::lane_stride`]; 0 is 1).
    stride: usize,
}

impl Lane {
    /// Whether the lane has a chain to correct with.
    pub fn running(&self) -> bool {
        !self.periods.is_empty()
    }

    /// The chain's end time, once it runs.
    pub fn horizon(&self) -> Option<f64> {
        self.end.as_ref().map(|e| e.0)
    }

    /// A lane whose periods are `stride` sample intervals ([`EkfConfig::lane_stride`]).
    pub fn with_stride(stride: usize) -> Self {
        Self { stride: stride.max(1), ..Self::default() }
    }

    /// The chain's period: the shortest measured interval of a kind, times the stride.
    pub fn period(&self) -> f64 {
        let interval = self.schedule.iter().map(|s| s.interval).fold(f64::INFINITY, f64::min).clamp(1e-3, 1.0);
        interval * self.stride.max(1) as f64
    }

    /// Whether a batch at `t` updates the estimate: at a stride, only one in the last
    /// sample interval of its period (as the chain counts them).
    pub fn counts(&self, t: f64) -> bool {
        if self.stride <= 1 {
            return true;
        }
        let period = self.period();
        let interval = period / self.stride as f64;
        self.period_at(t).is_none_or(|k| t > self.periods[k].t - interval + 1e-6 * period)
    }

    /// The period `t` falls in: the first whose nominal time is not before it (as the
    /// chain counts samples in (t_{k−1}, t_k]); the last one past the end.
    fn period_at(&self, t: f64) -> Option<usize> {
        let tolerance = 1e-6 * self.period();
        let k = self.periods.partition_point(|q| q.t < t - tolerance);
        if k < self.periods.len() {
            return Some(k);
        }
        self.periods.len().checked_sub(1)
    }

    /// Notes the kinds of a batch and their intervals.
    pub fn observe(&mut self, batch: &[Measurement]) {
        for m in batch {
            let slot = Slot::of(m);
            match self.schedule.iter_mut().find(|s| Slot::of(&s.exemplar) == slot) {
                Some(s) if m.t > s.last => {
                    let gap = m.t - s.last;
                    // The interval: the first gap, then a running mean of the gaps that are
                    // not missed samples (a gap over 1.5 intervals).
                    if !s.measured {
                        (s.interval, s.measured) = (gap, true);
                    } else if gap < 1.5 * s.interval {
                        s.interval += 0.1 * (gap - s.interval);
                    }
                    s.last = m.t;
                }
                Some(_) => {}
                None => self.schedule.push(Scheduled {
                    exemplar: m.clone(),
                    interval: DEFAULT_PERIOD,
                    last: m.t,
                    measured: false,
                }),
            }
        }
    }

    /// The mean lane's update of `b` (propagated to the batch's time) with `batch` under
    /// `inputs`: each measurement gated on its block of the period's S (downdated by the
    /// batches before it in the period), the accepted ones corrected together with their own
    /// gain. None without a chain, or if the model is singular or the correction not finite
    /// (the caller resets).
    pub fn update(
        &mut self,
        p: &SystemParams,
        cfg: &EkfConfig,
        b: &mut Belief,
        batch: &[Measurement],
        inputs: &Inputs,
        gate: f64,
    ) -> Option<UpdateReport> {
        self.observe(batch);
        let k = self.period_at(b.t)?;
        let period = &self.periods[k];
        let shared = period.shared.clone();
        let U = match self.U.take() {
            Some((t, U)) if t == period.t => U,
            _ => DMatrix::zeros(period.PHt.nrows(), 0),
        };
        let external = b.external(p);
        let op = operating_point_with(p, b.t, &b.x, inputs, &external)?;
        let mut report = UpdateReport::default();
        let rows_of =
            |m: &Measurement| shared.slots.iter().find(|(s, _)| *s == Slot::of(m)).map(|&(_, at)| at..at + m.dim());
        let answered: Vec<(&Measurement, std::ops::Range<usize>, DVector<f64>)> = batch
            .iter()
            .filter_map(|m| {
                let r = m.residual(p, &op);
                if matches!(m.observation, Observation::SpecificForce(_)) {
                    report.thrust_residuals.push((m.quad, r[2]));
                }
                rows_of(m).map(|rows| (m, rows, r))
            })
            .collect();
        let all = downdated(period, &shared.H, &U, answered.iter().flat_map(|a| a.1.clone()).collect());
        let (mut rows, mut residual) = (Vec::new(), Vec::new());
        let mut at = 0;
        for (m, range, r) in &answered {
            let d = range.len();
            let S = all.1.view((at, at), (d, d)).into_owned();
            at += d;
            if let Some(rejection) = gate_one(m, &S, r, gate, &mut report.gated_force) {
                report.gated.push(rejection);
                continue;
            }
            rows.extend(range.clone());
            residual.extend(r.iter());
            report.accepted += 1;
        }
        report.dof = rows.len();
        if rows.is_empty() {
            self.U = Some((period.t, U));
            return Some(report);
        }
        let (G, S) = if report.gated.is_empty() { all } else { downdated(period, &shared.H, &U, rows) };
        let r = DVector::from_vec(residual);
        let chol = S.cholesky()?;
        let S_inv_r = chol.solve(&r);
        report.nis = r.dot(&S_inv_r);
        let z = &G * S_inv_r;
        let T = tangent(&Layout::of(p), &op, &shared.axes);
        let (x, d) = corrected(p, cfg, &b.x, &b.d, &T, &z);
        // The downdate block W = G L⁻ᵀ (S = L Lᵀ): P − G S⁻¹ Gᵀ = P − W Wᵀ.
        let Wt = chol.l().solve_lower_triangular(&G.transpose())?;
        if !x.is_finite() || d.iter().any(|v| !v.iter().all(|c| c.is_finite())) || !is_finite(&Wt) {
            return None;
        }
        let mut grown = DMatrix::zeros(G.nrows(), U.ncols() + Wt.nrows());
        grown.columns_mut(0, U.ncols()).copy_from(&U);
        grown.columns_mut(U.ncols(), Wt.nrows()).copy_from(&Wt.transpose());
        self.U = Some((period.t, grown));
        b.x = x;
        b.d = d;
        Some(report)
    }

    /// Whether the mean at `t` has run past the chain's end (its job failed, or came too
    /// late): the last period's prior, downdated batch after batch with no process noise
    /// between them, would collapse.
    pub fn stale(&self, t: f64) -> bool {
        self.horizon().is_some_and(|h| t > h + 1e-6 * self.period())
    }

    /// The lane's covariance at `t` and the reference axes it is in: the prior of its period
    /// less the downdate so far; None without a chain.
    pub fn covariance(&self, t: f64) -> Option<(DMatrix<f64>, &[nalgebra::Vector3<f64>])> {
        let k = self.periods.partition_point(|q| q.t < t);
        let q = self.periods.get(k.saturating_sub(1).min(self.periods.len().checked_sub(1)?))?;
        let mut out = q.prior.clone();
        if let Some((tu, U)) = &self.U {
            if *tu == q.t && U.ncols() > 0 {
                out -= U * U.transpose();
            }
        }
        Some((out, &q.shared.axes))
    }

    /// Whether a job is out.
    pub fn outstanding(&self) -> bool {
        self.outstanding
    }

    /// Hands out the next job (its generation with it); `build` makes it from the chain's
    /// end time, the schedule and the period.
    pub fn take(&mut self, build: impl FnOnce(&[Scheduled], f64, usize) -> CovarianceJob) -> (u64, CovarianceJob) {
        self.outstanding = true;
        (self.generation, build(&self.schedule, self.period(), self.stride.max(1)))
    }

    /// Installs a job's periods (None: it failed; the chain keeps what it has); returns the
    /// chain end's covariance for the belief, or None when the job is from before a reset.
    /// Periods older than `keep_from` go.
    pub fn install(&mut self, generation: u64, gain: Option<LaneGain>, keep_from: f64) -> Option<DMatrix<f64>> {
        if generation != self.generation {
            return None;
        }
        self.outstanding = false;
        let g = gain?;
        self.periods.extend(g.periods);
        while self.periods.len() > 1 && self.periods[1].t <= keep_from {
            self.periods.pop_front();
        }
        self.end = Some((g.t, g.axes));
        Some(g.P)
    }

    /// The reference axes of the chain's end.
    pub fn end_axes(&self) -> Option<&[nalgebra::Vector3<f64>]> {
        self.end.as_ref().map(|e| e.1.as_slice())
    }

    /// After a reset: no chain, any job out is void (the schedule stays: the vehicles still
    /// stream at their rates).
    pub fn reset(&mut self) {
        let schedule = std::mem::take(&mut self.schedule);
        *self = Lane { generation: self.generation + 1, schedule, stride: self.stride, ..Lane::default() };
    }

    /// A rollback: the period's downdate starts over (the replayed batches downdate again).
    pub fn rollback(&mut self) {
        self.U = None;
    }
}

/// (P Hᵀ, S) of the period on `rows`, less the downdate U: P = P⁻ − U Uᵀ.
fn downdated(q: &Period, H: &DMatrix<f64>, U: &DMatrix<f64>, rows: Vec<usize>) -> (DMatrix<f64>, DMatrix<f64>) {
    let mut G = q.PHt.select_columns(&rows);
    let mut S = q.S.select_rows(&rows).select_columns(&rows);
    if U.ncols() > 0 {
        let HU = H.select_rows(&rows) * U;
        S -= &HU * HU.transpose();
        G -= U * HU.transpose();
    }
    (G, S)
}
