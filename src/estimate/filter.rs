//! The hose-state estimator as the service uses it: a buffer in front of the EKF that takes
//! measurements as they arrive (late, out of order, from vehicles at different rates), the
//! commanded inputs, and answers with the estimate at any time.
//!
//! Late measurements within [`EkfConfig::window`] roll the filter back to the last checkpoint
//! before them and replay everything after, in time order. Silent vehicles are flagged;
//! divergence resets the filter (re-anchored on the measured formation, or the quasi-static
//! estimate when the shape no longer fits it), a defined and counted outcome.
#![allow(non_snake_case)]

use std::collections::VecDeque;

use nalgebra::{DMatrix, Matrix3};

use super::ekf::{Belief, EkfConfig, UpdateReport, propagate, propagate_mean, update};
use super::measurement::{Measurement, Observation, Rejection};
use super::quasi_static::quasi_static;
use super::servo::AttitudeServo;
use super::two_rate::{About, CovarianceJob, Lane, LaneGain, Reference};
use crate::model::{ChainDynamics, Inputs, State, SystemParams};
use crate::sim::Rkmk4;

/// Divergence when more than 1 in this many recent measurements fail the gate (a healthy
/// filter gates about 1 in 10⁴ at the default χ² threshold).
const GATED_FRACTION_DENOMINATOR: usize = 10;

/// A reset keeps the estimated shape, translated, if the measured quadrotors are then all
/// within this of it \[m\].
const REANCHOR_TOLERANCE: f64 = 0.05;

/// The most measurements waiting for [`HoseFilter::estimate`] (a minute of a three-vehicle
/// team's telemetry); beyond, the oldest go.
pub const MAX_PENDING: usize = 20_000;

/// Residuals kept for [`HoseFilter::take_thrust_residuals`] between takes (older ones are
/// dropped when nobody takes them).
const MAX_THRUST_RESIDUALS: usize = 1024;

/// From a time on: the inputs, and per vehicle the attitude setpoint its onboard loop
/// tracks (None: the input's moment applies).
type Command = (f64, Inputs, Vec<Option<Matrix3<f64>>>);

/// Health of the estimate.
#[derive(Debug, Clone, PartialEq)]
pub struct Health {
    /// Per quadrotor: no measurement for longer than `silent_after`.
    pub silent: Vec<bool>,
    /// Resets so far (divergence or a singular model).
    pub resets: usize,
    /// Measurements refused so far (not finite, invalid, too old, gated).
    pub rejected: usize,
    /// Mean NIS per degree of freedom over the recent updates.
    pub mean_nis: f64,
    /// Whether the last update window looked divergent (before a reset).
    pub diverging: bool,
}

/// The buffered estimator.
pub struct HoseFilter {
    p: SystemParams,
    cfg: EkfConfig,
    committed: Belief,
    checkpoints: VecDeque<Belief>,
    log: VecDeque<Measurement>,
    pending: Vec<Measurement>,
    /// From each time on: the inputs, and per vehicle the attitude setpoint its onboard loop
    /// tracks (when given, its moment comes from [`EkfConfig::servo`], not from the inputs).
    inputs: VecDeque<Command>,
    last_heard: Vec<f64>,
    nis: VecDeque<f64>,
    /// Per recent update: (measurements gated, measurements offered).
    gating: VecDeque<(usize, usize)>,
    last_update: Option<(f64, f64, usize)>,
    resets: usize,
    /// Time of the start or of the last reset.
    since: f64,
    rejected: usize,
    integrator: Rkmk4<ChainDynamics>,
    now: Belief,
    /// The starting state: the last resort of a reset.
    origin: State,
    /// Accelerometer body-z residuals not yet taken (see [`Self::take_thrust_residuals`]).
    thrust_residuals: Vec<(usize, f64)>,
    /// The two-rate filter's chain (unused when [`EkfConfig::lane_window`] is 0).
    lane: Lane,
    /// Times the chain ran out and the two-rate filter fell back on a dense update.
    lane_restarts: usize,
    /// The chain has its first period only, and no job has been taken for it.
    chain_fresh: bool,
    /// Where the two-rate filter's chain is linearised at a time (the desired trajectory);
    /// None: about the mean.
    reference: Option<Reference>,
}

impl HoseFilter {
    /// A filter starting from `x0` at time `t0` with the configured initial covariance.
    pub fn new(p: &SystemParams, cfg: EkfConfig, t0: f64, x0: State) -> Self {
        let b = Belief::new(p, &cfg, t0, x0);
        Self {
            p: p.clone(),
            integrator: Rkmk4::new(p, ChainDynamics::new()),
            committed: b.clone(),
            checkpoints: VecDeque::from([b.clone()]),
            log: VecDeque::new(),
            pending: Vec::new(),
            inputs: VecDeque::from([(t0, Inputs::zeros(p.n_q()), vec![None; p.n_q()])]),
            last_heard: vec![t0; p.n_q()],
            nis: VecDeque::new(),
            gating: VecDeque::new(),
            last_update: None,
            resets: 0,
            since: t0,
            rejected: 0,
            origin: b.x.clone(),
            thrust_residuals: Vec::new(),
            lane: Lane::with_stride(cfg.lane_stride),
            lane_restarts: 0,
            chain_fresh: false,
            reference: None,
            now: b,
            cfg,
        }
    }

    /// A copy of this filter without its history, to answer for it while it works elsewhere
    /// (and to go on in its place should it not come back): the same belief, health,
    /// inputs and measurements waiting, the committed belief its one checkpoint, no log (a
    /// measurement from before it is refused as too old) and no thrust residuals (they
    /// stay with this filter). Costs two copies of the covariance.
    pub fn stand_in(&self) -> Self {
        Self {
            p: self.p.clone(),
            cfg: self.cfg.clone(),
            committed: self.committed.clone(),
            checkpoints: VecDeque::from([self.committed.clone()]),
            log: VecDeque::new(),
            pending: self.pending.clone(),
            inputs: self.inputs.clone(),
            last_heard: self.last_heard.clone(),
            nis: self.nis.clone(),
            gating: self.gating.clone(),
            last_update: self.last_update,
            resets: self.resets,
            since: self.since,
            rejected: self.rejected,
            integrator: Rkmk4::new(&self.p, ChainDynamics::new()),
            now: self.snapshot(),
            origin: self.origin.clone(),
            thrust_residuals: Vec::new(),
            lane: self.lane.clone(),
            lane_restarts: self.lane_restarts,
            chain_fresh: self.chain_fresh,
            reference: self.reference.clone(),
        }
    }

    /// The committed belief (at the last processed measurement).
    pub fn belief(&self) -> &Belief {
        &self.committed
    }

    /// Records the inputs in force from time `t` on (commanded, or reported by the vehicles
    /// with their telemetry's latency: an input older than what the filter has processed
    /// rolls it back, like a late measurement; one older than the buffer is dropped).
    /// Non-finite inputs are ignored (the previous ones stay in force).
    pub fn set_inputs(&mut self, t: f64, inputs: &Inputs) {
        self.set_commands(t, inputs, &vec![None; self.p.n_q()]);
    }

    /// Records thrusts `inputs.f` and, per vehicle, the attitude setpoint its onboard loop
    /// tracks from time `t` on (`None`: the moment `inputs.M` applies). Late ones roll the
    /// filter back as [`Self::set_inputs`] does; non-finite ones are ignored.
    pub fn set_commands(&mut self, t: f64, inputs: &Inputs, attitude: &[Option<Matrix3<f64>>]) {
        let finite_setpoints = attitude.iter().flatten().all(|R| R.iter().all(|v| v.is_finite()));
        if !inputs.is_finite() || !t.is_finite() || !finite_setpoints || attitude.len() != self.p.n_q() {
            return;
        }
        let oldest = self.checkpoints.front().map_or(self.committed.t, |c| c.t);
        if t < oldest {
            return;
        }
        if t < self.committed.t {
            self.rollback(t);
        }
        let at = self.inputs.partition_point(|(s, ..)| *s <= t);
        self.inputs.insert(at, (t, inputs.clone(), attitude.to_vec()));
    }

    /// The inputs in force at `t` for state `x`: each vehicle's moment from its attitude
    /// loop when it tracks a setpoint.
    fn inputs_at(
        p: &SystemParams,
        servos: (Option<AttitudeServo>, &[AttitudeServo]),
        inputs: &VecDeque<Command>,
        t: f64,
        x: &State,
    ) -> Inputs {
        let k = inputs.partition_point(|(s, ..)| *s <= t);
        let (_, u, setpoints) = &inputs[k.saturating_sub(1)];
        let mut u = u.clone();
        let (servo, each) = servos;
        if let Some(servo) = servo {
            for (j, sp) in setpoints.iter().enumerate() {
                if let Some(R_sp) = sp {
                    let s = each.get(j).unwrap_or(&servo);
                    u.M[j] = s.moment(&p.quads()[j].J, &x.R[j], &x.Omega[j], R_sp);
                }
            }
        }
        u
    }

    /// Vehicle j's attitude loop modelled as `servos[j]` from now on (identified; the others
    /// keep the configured one).
    pub fn set_vehicle_servos(&mut self, servos: Vec<AttitudeServo>) {
        self.cfg.vehicle_servos = servos;
    }

    /// How many measurements wait for [`Self::estimate`], and how many inputs are kept.
    pub fn waiting(&self) -> (usize, usize) {
        (self.pending.len(), self.inputs.len())
    }

    /// How many measurements wait for an [`Self::estimate`] to `t`.
    pub fn waiting_until(&self, t: f64) -> usize {
        self.pending.partition_point(|m| m.t <= t)
    }

    /// Keeps the buffers bounded while the estimate is not advanced (the team on the ground,
    /// or holding on its own: nothing calls [`Self::estimate`]): the measurements waiting and
    /// the inputs older than `t` are dropped (the last inputs before `t` stay in force).
    /// Returns how many measurements went.
    pub fn discard_before(&mut self, t: f64) -> usize {
        let before = self.pending.len();
        self.pending.retain(|m| m.t >= t);
        let keep_from = self.inputs.partition_point(|(s, ..)| *s <= t).saturating_sub(1);
        self.inputs.drain(..keep_from);
        before - self.pending.len()
    }

    /// Offers a measurement; it is used at the next [`Self::estimate`] that reaches its time.
    /// At most [`MAX_PENDING`] wait: beyond, the oldest is dropped (counted as rejected).
    pub fn push(&mut self, m: Measurement) -> Result<(), Rejection> {
        if let Err(e) = m.validate(&self.p) {
            self.rejected += 1;
            return Err(e);
        }
        let oldest = self.checkpoints.front().map_or(self.committed.t, |c| c.t);
        if m.t < oldest {
            self.rejected += 1;
            return Err(Rejection::TooOld { quad: m.quad, t: m.t, oldest });
        }
        self.last_heard[m.quad] = self.last_heard[m.quad].max(m.t);
        if m.t < self.committed.t {
            self.rollback(m.t);
        }
        let at = self.pending.partition_point(|x| x.t <= m.t);
        self.pending.insert(at, m);
        if self.pending.len() > MAX_PENDING {
            self.pending.remove(0);
            self.rejected += 1;
        }
        Ok(())
    }

    /// Restores the newest checkpoint before `t` and moves the log after it back to pending.
    fn rollback(&mut self, t: f64) {
        while self.checkpoints.len() > 1 && self.checkpoints.back().is_some_and(|c| c.t >= t) {
            self.checkpoints.pop_back();
        }
        let base = self.checkpoints.back().expect("one checkpoint is always kept").clone();
        while self.log.back().is_some_and(|m| m.t > base.t) {
            let m = self.log.pop_back().expect("checked");
            let at = self.pending.partition_point(|x| x.t <= m.t);
            self.pending.insert(at, m);
        }
        if self.two_rate() && base.P.is_empty() {
            // The covariance is the lane's latest, not the checkpoint's (which has none).
            let P = std::mem::replace(&mut self.committed.P, DMatrix::zeros(0, 0));
            self.committed = base;
            self.committed.P = P;
            self.lane.rollback();
        } else {
            // A dense checkpoint (the dense filter's, or the two-rate one's before its chain
            // started): whole, and a chain started after it starts again from the replay.
            if self.two_rate() && self.lane.running() {
                self.lane.reset();
            }
            self.committed = base;
        }
        self.now = self.snapshot();
    }

    /// Whether this is the two-rate filter ([`EkfConfig::lane_window`] > 0).
    pub fn two_rate(&self) -> bool {
        self.cfg.lane_window > 0
    }

    /// The committed belief for a checkpoint or the prediction: whole for the dense filter;
    /// without the covariance for the two-rate one (the lane keeps it; a copy per update would
    /// cost more than the mean's update at n = 100).
    fn snapshot(&self) -> Belief {
        if !self.two_rate() || !self.lane.running() {
            return self.committed.clone();
        }
        let b = &self.committed;
        Belief { t: b.t, x: b.x.clone(), P: DMatrix::zeros(0, 0), axes: b.axes.clone(), A_r: None, d: b.d.clone() }
    }

    /// Processes every pending measurement up to `t` and returns the estimate at `t`.
    pub fn estimate(&mut self, t: f64) -> &State {
        let ready = self.pending.partition_point(|m| m.t <= t);
        let batch: Vec<Measurement> = self.pending.drain(..ready).collect();
        let mut k = 0;
        while k < batch.len() {
            let first = batch[k].t;
            if self.waits_for_chain(first) {
                // Past the chain's end while its next job is out (or not yet taken, the
                // chain just started): the rest waits for it instead of the dense fallback.
                self.pending.splice(0..0, batch[k..].iter().cloned());
                break;
            }
            let end = k + batch[k..].iter().take_while(|m| m.t <= first + self.cfg.coalesce).count();
            if end - k > 1 && batch[end - 1].t > first {
                // Stamps this close are one instant (a millisecond stamp and a microsecond
                // stamp of the same sample differ by a rounding): one update at the latest.
                let stamp = batch[end - 1].t;
                let group: Vec<Measurement> =
                    batch[k..end].iter().map(|m| Measurement { t: stamp, ..m.clone() }).collect();
                self.process_group(&group);
            } else {
                self.process_group(&batch[k..end]);
            }
            k = end;
        }
        self.prune(t);
        if self.now.t > t || self.now.t < self.committed.t {
            self.now = self.snapshot();
        }
        let inputs = &self.inputs;
        let external = self.now.external(&self.p);
        // The prediction to `t` advances only the mean; its covariance is not needed here.
        let steps = ((t - self.now.t) / self.cfg.step).ceil().max(0.0) as usize;
        for s in 0..steps {
            let h = (t - self.now.t) / (steps - s) as f64;
            let u =
                Self::inputs_at(&self.p, (self.cfg.servo, &self.cfg.vehicle_servos), inputs, self.now.t, &self.now.x);
            if self.integrator.step(&self.p, &mut self.now.x, &u, &external, h) != crate::model::Solve::Solved
                || !self.now.x.is_finite()
            {
                self.now = self.snapshot();
                break;
            }
            self.now.t += h;
        }
        &self.now.x
    }

    /// Whether a two-rate filter's measurements at `stamp` wait for its chain's next job:
    /// past the chain's end, with a job out, or the chain just started and no job taken
    /// yet. A chain that ran out with none out (its job failed) falls back on a dense
    /// update instead.
    fn waits_for_chain(&self, stamp: f64) -> bool {
        let running = self.two_rate() && self.lane.running();
        running && (self.lane.outstanding() || self.chain_fresh) && self.lane.stale(stamp)
    }

    /// The settings `base` at `stamp` for a filter started (or reset) at `since`, its gate, and whether the disturbances are held:
    /// while converging (the grace period), the noise floor, the wider gate and, where the
    /// model says so, frozen disturbances.
    fn settings_at(base: &EkfConfig, since: f64, stamp: f64) -> (std::borrow::Cow<'_, EkfConfig>, f64, bool) {
        let converging = stamp - since < base.grace;
        let hold_d = converging && base.disturbance.is_some_and(|m| m.hold_while_converging);
        let gate = if converging { base.gate * base.grace_gate_factor } else { base.gate };
        let mut cfg = std::borrow::Cow::Borrowed(base);
        if converging {
            cfg.to_mut().noise = base.noise.at_least(&base.grace_noise_floor);
            // A converging filter's residuals are its own initial errors, not forces: the
            // disturbance estimates (and their uncertainty) wait for the grace period to end,
            // unless the model says the force is there from the start.
            if let Some(m) = cfg.to_mut().disturbance.as_mut() {
                m.frozen = hold_d;
            }
        }
        (cfg, gate, hold_d)
    }

    fn process_group(&mut self, group: &[Measurement]) {
        let stamp = group[0].t;
        if self.two_rate() && self.lane.stale(stamp) {
            // The chain ran out (its job failed, or came late): the mean would go on with
            // the last period's prior, downdated batch after batch until it is nothing (on
            // the 10 m hose's move, a NaN exponential failed every job, the gain shrank to
            // nothing, the estimate lagged the hose by 5 cm and reset). A dense update, and a
            // new chain from it.
            self.leave_lane();
            self.lane_restarts += 1;
        }
        if self.two_rate() && self.lane.running() && !self.lane.counts(stamp) {
            // At a stride, a batch outside its period's last interval is not used (the chain
            // did not count it); the schedule still learns its rates.
            self.lane.observe(group);
            return;
        }
        let inputs = &self.inputs;
        let (cfg, gate, hold_d) = Self::settings_at(&self.cfg, self.since, stamp);
        if let Some(m) = &self.cfg.disturbance {
            self.committed.hold_disturbances(hold_d, m.initial, m.per_quad());
        }
        let inputs_at =
            |t, x: &State| Self::inputs_at(&self.p, (self.cfg.servo, &self.cfg.vehicle_servos), inputs, t, x);
        let report = if self.two_rate() && self.lane.running() {
            let ok = propagate_mean(&self.p, &cfg, &mut self.committed, stamp, &inputs_at, &mut self.integrator);
            let u = inputs_at(stamp, &self.committed.x);
            if ok { self.lane.update(&self.p, &cfg, &mut self.committed, group, &u, gate) } else { None }
        } else {
            let ok = propagate(&self.p, &cfg, &mut self.committed, stamp, &inputs_at, &mut self.integrator);
            let u = inputs_at(stamp, &self.committed.x);
            let report = if ok { update(&self.p, &cfg, &mut self.committed, group, &u, gate) } else { None };
            let started = stamp - self.since >= self.cfg.lane_dense_start;
            if report.is_some() && self.two_rate() && started {
                // The chain's first period (at the start, after a reset) from the dense
                // update's covariance, here and now: the mean lane needs a chain to run. One
                // period only: the schedule knows only this batch's vehicles yet (a first
                // window of 6 periods left setpoint-2quad's second vehicle out of them, and
                // its 20 seeds ended 9.8° off against 0.91°).
                self.lane.observe(group);
                let (p, belief, periods) = (self.p.clone(), self.committed.clone(), 1);
                let cfg = cfg.clone().into_owned();
                let (generation, job) = self.lane.take(|schedule, period, stride| CovarianceJob {
                    p,
                    cfg,
                    belief,
                    t_mean: stamp,
                    inputs: u,
                    about: None,
                    schedule: schedule.to_vec(),
                    period,
                    periods,
                    stride,
                });
                self.install_covariance(generation, job.run());
                self.chain_fresh = true;
            }
            report
        };
        if let Some(m) = self.cfg.disturbance.filter(|_| hold_d) {
            self.committed.hold_disturbances(true, 0.0, m.per_quad());
        }
        match report {
            Some(r) => self.account(r, group),
            None => self.reset(stamp, group),
        }
        self.log.extend(group.iter().cloned());
        self.checkpoints.push_back(self.snapshot());
        self.now = self.snapshot();
    }

    /// The two-rate filter's next covariance job, when its chain reaches less than three
    /// [`EkfConfig::lane_window`]s past the committed time and none is out (at once after
    /// each install, when the caller keeps the chain a window ahead): run it
    /// (beside the loop) and give its result to [`Self::install_covariance`] with the
    /// generation returned here, before the mean passes [`Self::lane_horizon`]. None for the
    /// dense filter.
    pub fn take_covariance_job(&mut self) -> Option<(u64, CovarianceJob)> {
        let horizon = self.lane.horizon()?;
        if !self.two_rate()
            || self.lane.outstanding()
            || horizon - self.committed.t > (3 * self.cfg.lane_window) as f64 * self.lane.period()
        {
            return None;
        }
        let stamp = self.committed.t;
        let cfg = Self::settings_at(&self.cfg, self.since, stamp).0.into_owned();
        let (periods, period) = (self.cfg.lane_window, self.lane.period());
        let about = self.reference.clone().map(|r| (r, horizon + 0.5 * periods as f64 * period));
        let inputs = Self::inputs_at(
            &self.p,
            (self.cfg.servo, &self.cfg.vehicle_servos),
            &self.inputs,
            stamp,
            &self.committed.x,
        );
        let belief = Belief {
            t: horizon,
            x: self.committed.x.clone(),
            P: self.committed.P.clone(),
            axes: self.lane.end_axes()?.to_vec(),
            A_r: None,
            d: self.committed.d.clone(),
        };
        let p = self.p.clone();
        self.chain_fresh = false;
        Some(self.lane.take(|schedule, period, stride| CovarianceJob {
            p,
            cfg,
            belief,
            t_mean: stamp,
            inputs,
            about: about.map(|(reference, t)| About { reference, t }),
            schedule: schedule.to_vec(),
            period,
            periods,
            stride,
        }))
    }

    /// The two-rate filter's chain is linearised about `reference` at each job's middle
    /// period from now on (the desired trajectory: the chain runs periods ahead of the mean,
    /// and the hose's stiff modes make a linearisation about a stale estimate diverge).
    pub fn follow_reference(&mut self, reference: Reference) {
        self.reference = Some(reference);
    }

    /// Estimates with the two-rate filter (`window` periods a job, see
    /// [`EkfConfig::lane_window`]) or the dense EKF (0) from now on, carrying the belief
    /// over: from the dense filter, the next update is dense and starts the chain; to it, the
    /// covariance is the lane's latest. The checkpoints start over from here (the two-rate
    /// ones have no covariance), and a job out is void.
    pub fn set_lane_window(&mut self, window: usize) {
        if window == self.cfg.lane_window {
            return;
        }
        self.leave_lane();
        self.cfg.lane_window = window;
        self.checkpoints.clear();
        self.checkpoints.push_back(self.snapshot());
        self.log.clear();
        self.now = self.snapshot();
    }

    /// The two-rate filter's chain stops; the belief takes its covariance at the committed
    /// time (with its axes), and the next update is dense (for the two-rate filter, it starts
    /// a new chain). A job out is void.
    fn leave_lane(&mut self) {
        if let Some((P, axes)) = self.lane.covariance(self.committed.t).filter(|_| self.two_rate()) {
            let axes = axes.to_vec();
            self.committed.P = P;
            self.committed.axes = axes;
        }
        self.lane.reset();
    }

    /// The two-rate filter's chain end: a job taken must be installed before the estimate
    /// passes it (past it, the filter falls back on a dense update and starts a new chain:
    /// [`Self::lane_restarts`]).
    pub fn lane_horizon(&self) -> Option<f64> {
        self.lane.horizon()
    }

    /// Times the two-rate filter's chain ran out (a job failed or came late) and it fell
    /// back on a dense update to start a new one.
    pub fn lane_restarts(&self) -> usize {
        self.lane_restarts
    }

    /// The two-rate filter's period (its chain's step) \[s\].
    pub fn lane_period(&self) -> f64 {
        self.lane.period()
    }

    /// The covariance of the estimate at the committed time: the belief's for the dense
    /// filter; for the two-rate one its gain's, less what the batches since took in.
    pub fn covariance(&self) -> std::borrow::Cow<'_, DMatrix<f64>> {
        match self.lane.covariance(self.committed.t) {
            Some((P, _)) if self.two_rate() => std::borrow::Cow::Owned(P),
            _ => std::borrow::Cow::Borrowed(&self.committed.P),
        }
    }

    /// Installs a covariance job's periods (None: the job failed; the chain keeps what it
    /// has). A job from before a reset is dropped.
    pub fn install_covariance(&mut self, generation: u64, gain: Option<LaneGain>) {
        if let Some(P) = self.lane.install(generation, gain, self.committed.t - self.cfg.window) {
            self.committed.P = P;
            if let Some(axes) = self.lane.end_axes() {
                self.committed.axes = axes.to_vec();
            }
        }
    }

    fn account(&mut self, r: UpdateReport, group: &[Measurement]) {
        if let Some(m) = self.cfg.disturbance.filter(|_| group[0].t - self.since >= self.cfg.grace) {
            for &j in &r.gated_force {
                self.committed.reopen_disturbance(j, &m);
            }
        }
        if self.thrust_residuals.len() < MAX_THRUST_RESIDUALS {
            self.thrust_residuals.extend(&r.thrust_residuals);
        }
        self.rejected += r.gated.len();
        if r.dof > 0 {
            self.last_update = Some((group[0].t, r.nis, r.dof));
            self.nis.push_back(r.nis / r.dof as f64);
            if self.nis.len() > self.cfg.divergence_count {
                self.nis.pop_front();
            }
        }
        self.gating.push_back((r.gated.len(), r.gated.len() + r.accepted));
        if self.gating.len() > self.cfg.divergence_count {
            self.gating.pop_front();
        }
        if group[0].t - self.since >= self.cfg.grace && self.diverging() {
            self.reset(group[0].t, group);
        }
    }

    /// Divergence: over the recent updates, either the accepted innovations are far larger
    /// than their covariance says, or most measurements fail the gate (the filter no longer
    /// recognises the vehicles it is watching).
    fn diverging(&self) -> bool {
        let n = self.cfg.divergence_count;
        let nis_high = self.nis.len() >= n && self.mean_nis() > self.cfg.divergence_nis;
        let (gated, offered) = self.gating.iter().fold((0, 0), |(g, o), (a, b)| (g + a, o + b));
        let mostly_gated = self.gating.len() >= n && gated * GATED_FRACTION_DENOMINATOR > offered;
        nis_high || mostly_gated
    }

    fn mean_nis(&self) -> f64 {
        if self.nis.is_empty() { 0.0 } else { self.nis.iter().sum::<f64>() / self.nis.len() as f64 }
    }

    /// Resets after divergence: the estimate is re-anchored on the latest measured quadrotor
    /// positions (translated so that they match, shape and rates kept) when that explains
    /// them to [`REANCHOR_TOLERANCE`]; otherwise it becomes the quasi-static estimate of those
    /// positions and attitudes. Either way the covariance returns to its initial value.
    fn reset(&mut self, t: f64, group: &[Measurement]) {
        let points = self.committed.x.positions(&self.p);
        let estimated: Vec<_> = self.p.quads().iter().map(|q| points[q.index]).collect();
        let mut positions = estimated.clone();
        let mut attitudes = self.committed.x.R.clone();
        for m in self.log.iter().chain(group) {
            match &m.observation {
                Observation::Position(x) => positions[m.quad] = *x,
                Observation::Attitude(R) => attitudes[m.quad] = *R,
                _ => {}
            }
        }
        let shift = positions.iter().zip(&estimated).map(|(a, b)| a - b).sum::<nalgebra::Vector3<f64>>()
            / positions.len() as f64;
        let misfit = positions.iter().zip(&estimated).map(|(a, b)| (a - b - shift).norm()).fold(0.0, f64::max);
        let reanchored = (misfit <= REANCHOR_TOLERANCE).then(|| {
            let mut x = self.committed.x.clone();
            x.x0 += shift;
            x
        });
        // A diverged mean may hold NaNs: where the log has no measurement, the starting
        // state's positions and attitudes stand in; the starting state is the last resort.
        let origin_points = self.origin.positions(&self.p);
        for (j, q) in self.p.quads().iter().enumerate() {
            if !positions[j].iter().all(|v| v.is_finite()) {
                positions[j] = origin_points[q.index];
            }
            if !attitudes[j].iter().all(|v| v.is_finite()) {
                attitudes[j] = self.origin.R[j];
            }
        }
        let x = reanchored
            .filter(State::is_finite)
            .or_else(|| quasi_static(&self.p, &positions, &attitudes).ok().filter(State::is_finite))
            .unwrap_or_else(|| self.origin.clone());
        // The disturbances start again from zero with the rest: a diverged filter's force
        // estimate is as suspect as its state. (Carried over, an 8 N estimate outlived seven
        // resets and pushed the team 8 m away; carried over but bounded to 3 N, 12 of 16
        // mixed-conditions flights completed against 15 from zero, and 6 of 16 with a 20 %
        // weaker vehicle against 15, though 13 of 16 in 5 m/s of wind against 9.)
        self.committed = Belief::new(&self.p, &self.cfg, t, x);
        self.lane.reset();
        self.nis.clear();
        self.gating.clear();
        self.resets += 1;
        self.since = t;
    }

    fn prune(&mut self, t: f64) {
        let horizon = t - self.cfg.window;
        while self.checkpoints.len() > 1 && self.checkpoints[1].t <= horizon {
            self.checkpoints.pop_front();
        }
        let oldest = self.checkpoints.front().map_or(t, |c| c.t);
        while self.log.front().is_some_and(|m| m.t <= oldest) {
            self.log.pop_front();
        }
        while self.inputs.len() > 1 && self.inputs[1].0 <= oldest {
            self.inputs.pop_front();
        }
    }

    /// The accelerometer residuals along each quadrotor's thrust axis since the last call:
    /// (quadrotor, measured − predicted body-z specific force \[m/s²\]), from every update,
    /// gated or not (a thrust the model gets wrong is gated first of all).
    pub fn take_thrust_residuals(&mut self) -> Vec<(usize, f64)> {
        std::mem::take(&mut self.thrust_residuals)
    }

    /// Whether the filter is past its grace period (converging since the start or the last
    /// reset) at time `t`.
    pub fn settled(&self, t: f64) -> bool {
        t - self.since >= self.cfg.grace
    }

    /// (time, NIS, degrees of freedom) of the last update that used any measurement.
    pub fn last_update(&self) -> Option<(f64, f64, usize)> {
        self.last_update
    }

    /// Health at time `t`.
    pub fn health(&self, t: f64) -> Health {
        Health {
            silent: self.last_heard.iter().map(|h| t - h > self.cfg.silent_after).collect(),
            resets: self.resets,
            rejected: self.rejected,
            mean_nis: self.mean_nis(),
            diverging: self.diverging(),
        }
    }
}
