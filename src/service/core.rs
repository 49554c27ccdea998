//! One control tick of the service, free of sockets and clocks: telemetry in (model frame),
//! the hose filter's estimate, the cascaded thrust-vector LQR, one SET_ATTITUDE_TARGET per
//! vehicle out. `skyhose bench latency` times it; `serve` drives it over UDP.

#![allow(non_snake_case)]

use mavlink::dialects::common::MavMessage;
use nalgebra::{Matrix3, Vector3};

pub use super::lane_record::{LANE_RECORD, LaneRecord};
use super::lendable_filter::LendableFilter;
use crate::config::Scenario;
use crate::control::DEFAULT_THRUST_FACTOR;
use crate::control::RiccatiStatus;
use crate::control::cascade::{ThrustCommand, ThrustVectorLqr};
use crate::control::excitation::Doublets;
use crate::control::margins::ChannelMargin;
use crate::estimate::{EkfConfig, HoseFilter};
use crate::link::codec::{AttitudeSetpoint, Telemetry, attitude_target, measurements};
use crate::link::timesync::ClockSync;
use crate::model::Inputs;

/// Why the core could not be built or could not command.
#[derive(Debug, thiserror::Error)]
pub enum CoreError {
    /// The scenario has no trajectory to hold.
    #[error("scenario {0:?} has no [trajectory] or formation to hold")]
    NoTrajectory(String),
    /// The desired trajectory cannot be sampled.
    #[error("no desired state at t = {0} s (trajectory singular or ended)")]
    Desired(f64),
    /// The estimate or the commands are not finite: nothing is sent, so the vehicles'
    /// offboard-loss failsafe (hold, then land) takes over if it persists.
    #[error("non-finite command at t = {0} s (estimate diverged); no setpoint sent")]
    NonFinite(f64),
    /// The cascaded LQR could not be designed.
    #[error("cascade design failed: {0:?}")]
    Design(RiccatiStatus),
}

/// The longest delay the commands are predicted over \[s\].
pub const MAX_LEAD: f64 = 0.1;

/// White angular acceleration the service's filter assumes on every quadrotor
/// \[rad/s² /√Hz\]: the onboard attitude loop's moments are unknown on the ground (the
/// model takes M = 0), so the body rates follow their measurements. Measured in virtual
/// time on setpoint-2quad with the default sensors: at 0.2 (the in-process default, where
/// M is known) the filter resets every second and the team diverges; 1: resets every 2 s;
/// 2 and 5: one reset during the first second, NIS ≈ 1 after.
pub const BODY_PROCESS_NOISE: f64 = 2.0;

/// Weight on the first six error coordinates, δx_0 and ξ_1, in the service's cascade (the
/// paper's weights put 0.5 there, 0.75 elsewhere; the error state is ordered [δx_0, ξ, δv_0,
/// δω]). The paper's 0.5 (with R = 5) leaves a position loop with a ~2.5 s time constant:
/// from the 1.5 m the vehicles' own hold drifts before OFFBOARD, 0.24 m remained at 10 s; 25
/// brings it to 8 mm. (Weighting δx_0 and δv_0 instead, or δx_0 alone, measured no better:
/// 1 and 2 of 16 seeded flights outside 2 cm.)
pub const POSITION_WEIGHT: f64 = 25.0;

/// The cascade's weight on each thrust-vector component (as tested in tests/cascade.rs).
pub const CASCADE_R: f64 = 5.0;

/// The mean-propagation step of the service's filter: h ω_max = [`MEAN_STEP_H_OMEGA`] at the
/// formation (RK4's local error ~ (h ω)⁵/120 ≈ 3e-6), within 1–5 ms. The in-process default
/// of 1 ms cost a third of each update tick (`skyhose bench latency`, p99 1.38 → 1.17 ms at
/// 4 ms on setpoint-3quad, ω_max = 21 rad/s).
pub const MEAN_STEP_H_OMEGA: f64 = 0.2;

/// σ_ḋ of the service filter's vertical disturbances \[N/s /√Hz\]: slow, since what they
/// carry (a hose's weight as it fills, a weak vehicle's missing thrust) changes slowly. At
/// 0.5, as horizontally, the field-day conditions completed 25/32 flights (p95 9.0 cm); at
/// 0.1, 27/32 (p95 3.3 cm); without the vertical component 28/32 (p95 6.3 cm) but a hose
/// 30 % heavier flew to 4.6 cm instead of 1.3 (`skyhose rehearse`, 32 seeds).
pub const VERTICAL_DISTURBANCE_RATE: f64 = 0.1;

/// Hoses of at least this many links are estimated with the two-rate filter
/// ([`crate::estimate::two_rate`]: its covariance beside the control loop, periods ahead)
/// once the estimate has converged ([`ControlCore::estimate_with`]: the take-off's first
/// [`crate::service::flight::TAKEOFF_CONVERGE`] seconds on the dense filter, then to the
/// end of the flight; `skyhose bench scale` from its first tick). The dense EKF's cycle at
/// 20 links under 4 vehicles is 4 ms, at 60 under 6 it is 34 ms.
pub const TWO_RATE_FROM_LINKS: usize = 20;

/// The least time between two messages of one kind from one vehicle that the dense filter
/// takes on a hose of [`THIN_FROM_LINKS`] links or more (while a take-off's estimate
/// converges, the vehicles holding on their own) \[s\], every vehicle's moved to one
/// instant (one propagation of the dense covariance per interval). Every message at 60
/// links under 6 vehicles made ticks of 0.17–0.86 s on the control thread, and the
/// link-loss failsafe held the team. At 0.2 s with each vehicle at its own phase the 30 m
/// hose flew live, but the 50 m hose's eight propagations per interval (about 60 ms each,
/// n_z = 454) stalled the loop. At one instant per 0.2 s the 50 m hose's estimate was not
/// converged enough for the two-rate filter to take it over (seed 1: nine resets, the
/// take-off timed out); at 0.1 s and 0.05 s it completed, and at 0.1 s it flew live.
pub const DENSE_TELEMETRY_INTERVAL: f64 = 0.1;

/// From this many links the take-off's dense filter is thinned
/// ([`DENSE_TELEMETRY_INTERVAL`]). Below, it keeps up at 50 Hz (the 10 m hose's 20 links
/// flew live without it), and thinned it settles worse: the 10 m hose on a field day with
/// offset-free completed 19 of 32 flights against 31.
pub const THIN_FROM_LINKS: usize = 50;

/// Periods per covariance job of the service's two-rate filter: a job has about this many
/// periods and more to run before the mean needs it.
pub const LANE_WINDOW: usize = 5;

/// From this many links the two-rate chain steps two sample intervals at a time, and a job
/// has [`LANE_WINDOW_STRIDED`] periods ([`crate::estimate::EkfConfig::lane_stride`]: the
/// filter on half the data). `skyhose bench scale --n 100 --vehicles 8`: at stride 1 a job
/// took 140 ms per 100 ms of chain (linearisation 29, exponential 23, Φ P Φᵀ 48, the
/// measurement products 38), so the chain fell behind and ticks waited up to 220 ms; at
/// stride 2 with 10 periods a job, 208 ms per 400 ms.
pub const LANE_STRIDE_FROM_LINKS: usize = 80;

/// Periods per covariance job at a stride of 2 (400 ms of chain at 50 Hz: the job's fixed
/// cost, its linearisation and exponential, over more periods).
pub const LANE_WINDOW_STRIDED: usize = 10;

/// The two-rate chain's step in sample intervals for a hose of `n` links.
pub fn lane_stride(n: usize) -> usize {
    if n >= LANE_STRIDE_FROM_LINKS { 2 } else { 1 }
}

/// Periods per covariance job for a hose of `n` links.
pub fn lane_window(n: usize) -> usize {
    if lane_stride(n) > 1 { LANE_WINDOW_STRIDED } else { LANE_WINDOW }
}

/// The filter the service runs for system `p` about its formation (see
/// [`BODY_PROCESS_NOISE`] and [`MEAN_STEP_H_OMEGA`]).
pub fn service_filter(p: &crate::model::SystemParams, formation: &crate::flatness::FlatSample) -> EkfConfig {
    let mut c = EkfConfig::default();
    c.process.body = BODY_PROCESS_NOISE;
    c.servo = Some(crate::estimate::AttitudeServo::default());
    let w = crate::sim::stability::highest_frequency(p, &formation.state(), &formation.inputs());
    c.step = if w.is_finite() && w > 0.0 { (MEAN_STEP_H_OMEGA / w).clamp(1e-3, 5e-3) } else { 1e-3 };
    c
}

/// The cascade's state weights (see [`POSITION_WEIGHT`]); links as the paper's LQR.
pub fn service_weights(p: &crate::model::SystemParams) -> nalgebra::DVector<f64> {
    let mut w = ThrustVectorLqr::paper_weights(p);
    w.rows_mut(0, 6).fill(POSITION_WEIGHT);
    w
}

/// The weights of a fine gain of the cascade (dual mode): [`service_weights`] with
/// `weight` on δx_0.
pub fn fine_weights(p: &crate::model::SystemParams, weight: f64) -> nalgebra::DVector<f64> {
    let mut w = service_weights(p);
    w.rows_mut(0, 3).fill(weight);
    w
}

/// One fine gain of the cascade, flown while the round trip to every vehicle is short
/// enough for it.
#[derive(Debug, Clone)]
pub struct FineDesign {
    /// Its weight on δx_0.
    pub weight: f64,
    /// The longest round trip it is flown at \[s\].
    pub max_rtt: f64,
    /// The gain.
    pub K: nalgebra::DMatrix<f64>,
    /// Its engage radius: its answer there takes [`FINE_THRUST_SHARE`] of the thrust room,
    /// or the highest gain's radius if that is less \[m\].
    pub radius: f64,
}

/// The hose's internal damping the margins assume \[1/s\]: the emulated hose's
/// (`sim::DEFAULT_HOSE_DAMPING`), not identified on a real one.
pub const MARGIN_HOSE_DAMPING: f64 = crate::sim::DEFAULT_HOSE_DAMPING;

/// What an identification ends in: the fits, the cascade designed on their lags
/// ([`VehicleFit::lag`](crate::estimate::identify::VehicleFit::lag)) and its margins (coarse
/// gain, highest fine gain).
#[derive(Debug, Clone)]
pub struct Redesign {
    /// Per vehicle (None: too little telemetry).
    pub fits: Vec<Option<crate::estimate::identify::VehicleFit>>,
    /// The cascade and its fine gains, or why the design failed.
    pub cascade: Result<(ThrustVectorLqr, Vec<FineDesign>), String>,
    /// Its margins.
    pub margins: Option<(Vec<ChannelMargin>, Vec<ChannelMargin>)>,
    /// Wall time the job took, where it ran beside the loop \[s\].
    pub took: Option<f64>,
}

/// The margins of cascade `ctrl` (and its highest fine gain) about `trajectory`'s start, the
/// vehicles responding as `vehicles` says (module `control::margins`), on the hose with
/// internal damping [`MARGIN_HOSE_DAMPING`] (on the paper's undamped model the hose modes
/// ring for ever and set margins no real hose shows; tests/margins.rs).
fn cascade_margins(
    p: &crate::model::SystemParams,
    trajectory: &crate::flatness::FlatTrajectory,
    ctrl: &ThrustVectorLqr,
    fine: &[FineDesign],
    vehicles: &[crate::control::margins::VehicleResponse],
) -> Option<(Vec<ChannelMargin>, Vec<ChannelMargin>)> {
    use crate::control::margins::{margins, sweep};
    let d = trajectory.sample(p, 0.0).ok()?;
    let (A_T, B_F) = crate::control::cascade::thrust_vector_system(p, &d);
    let nt = A_T.nrows();
    let A_T = A_T + crate::linearize::damped::damping_jacobian(p, &d, MARGIN_HOSE_DAMPING)?.view((0, 0), (nt, nt));
    let lags = ctrl.lags();
    let w = sweep();
    let coarse = margins(&A_T, &B_F, ctrl.gain(), lags, vehicles, &w);
    let fine = fine.first().map_or_else(Vec::new, |f| margins(&A_T, &B_F, &f.K, lags, vehicles, &w));
    Some((coarse, fine))
}

/// The cascade for `trajectory` ([`service_weights`]) and its fine gains, one per entry of
/// [`FINE_GAINS`], highest first; vehicle j's attitude loop modelled as a lag of `lags[j]`
/// (empty: [`crate::control::cascade::ATTITUDE_LAG`] for all).
pub fn service_cascade(
    p: &crate::model::SystemParams,
    trajectory: &crate::flatness::FlatTrajectory,
    max_thrust: &[f64],
    lags: &[f64],
) -> Result<(ThrustVectorLqr, Vec<FineDesign>), RiccatiStatus> {
    let design = |w: &nalgebra::DVector<f64>| ThrustVectorLqr::with_lags(p, trajectory, w, CASCADE_R, 0.01, 25.0, lags);
    // The four designs are independent: each on its own thread (n = 50 under 4 vehicles on
    // 2 cores: 4.6 s one after another).
    let (coarse, fine_designs) = std::thread::scope(|scope| {
        let fine: Vec<_> =
            FINE_GAINS.iter().map(|&(weight, _)| scope.spawn(move || design(&fine_weights(p, weight)))).collect();
        let coarse = design(&service_weights(p));
        let fine: Vec<_> =
            fine.into_iter().map(|h| h.join().unwrap_or(Err(RiccatiStatus::Singular))).collect::<Vec<_>>();
        (coarse, fine)
    });
    let coarse = coarse?;
    let desired = coarse.desired_thrust().ok_or(RiccatiStatus::Singular)?;
    let mut fine = Vec::new();
    for (&(weight, max_rtt), designed) in FINE_GAINS.iter().zip(fine_designs) {
        let K = designed?.gain().clone();
        let radius = ThrustVectorLqr::engage_radius(&K, &desired, max_thrust, FINE_THRUST_SHARE);
        // No lower gain engages farther out than the highest: at 50 ms each way, weight
        // 400 engaged at its own 0.43 m saturated the thrust during a hand-over (0.11 m).
        let radius = fine.first().map_or(radius, |f: &FineDesign| radius.min(f.radius));
        fine.push(FineDesign { weight, max_rtt, K, radius });
    }
    Ok((coarse, fine))
}

/// The fine gains (weight on δx_0, the longest round trip flown with it \[s\]), highest
/// first: the one flown is the first whose round trip admits the longest measured to any
/// vehicle (none until every vehicle has answered TIMESYNC, nor beyond the last). A high
/// gain has little delay margin. Measured by `skyhose rehearse` (faults mission, latency
/// each way plus 0–10 ms jitter, 8 seeds; the fine gain alone): 6400 completes every flight
/// up to 40 ms each way and none at 60 ms (5 of 16 at 50 ms); 1600 up to 60 ms, none at
/// 80 ms; 400 up to 120 ms. The limits here are those round trips with about 1.3× margin
/// on the loop's whole delay (round trip plus ~30 ms of attitude and motor lag).
///
/// Why dual mode: at the default 20 ms each way (faults mission, 16 seeds, worst true
/// ‖x₀ − x₀d‖) the coarse gain alone gives 4.7 cm (3.8 cm median: the hand-over's and the
/// move's lag); single gains of 400, 1600, 6400 give 2.7, 1.6, 1.2 cm, but at 6400 every
/// flight's hand-over held on thrust saturation, and at 25 600 one of 8 diverged. Dual mode
/// with 3200, 6400, 12 800: 1.02, 0.97, 0.98 cm (median 8 mm): the filter's noise, not the
/// gain, is what is left.
pub const FINE_GAINS: &[(f64, f64)] = &[(6400.0, 0.07), (1600.0, 0.09), (400.0, 0.185)];

/// The share of the thrust room the fine gain's answer to a position error may take at
/// its engage radius.
pub const FINE_THRUST_SHARE: f64 = 0.5;

/// Estimator + cascaded controller for one fleet.
pub struct ControlCore {
    p: crate::model::SystemParams,
    /// The filter's configuration (kept for re-initialisations).
    filter_cfg: EkfConfig,
    /// The reference: the desired trajectory, read at t − `origin` at ground time t.
    trajectory: crate::flatness::FlatTrajectory,
    origin: f64,
    /// The hose filter, lent beside the loop during a long hose's take-off.
    filter: LendableFilter,
    ctrl: ThrustVectorLqr,
    /// The cascade's fine gains, highest first, and the one flown (see [`FINE_GAINS`]).
    fine: Vec<FineDesign>,
    fine_flown: Option<usize>,
    inputs: Inputs,
    max_thrust: Vec<f64>,
    /// Per vehicle: its clock mapped to the ground clock (TIMESYNC, else the fastest delivery).
    clocks: Vec<ClockSync>,
    /// Per vehicle: ground time of its last ATTITUDE_TARGET (the thrust it applies).
    reported: Vec<Option<f64>>,
    /// Per vehicle: the attitude setpoint its onboard loop tracks (reported, else commanded).
    setpoints: Vec<Option<Matrix3<f64>>>,
    /// Per vehicle: its last measured position (model frame) and when (ground time).
    measured: Vec<Option<(f64, Vector3<f64>)>>,
    /// Per vehicle: its last measured attitude.
    attitudes: Vec<Option<Matrix3<f64>>>,
    /// Per vehicle: the thrust it produces per unit the model expects.
    effectiveness: crate::estimate::ThrustEffectiveness,
    /// Per vehicle: the thrust fraction a normalised command gives (fitted at hover).
    thrust_map: crate::estimate::ThrustMap,
    /// The identification of the vehicles' attitude loops (doublets and records).
    identification: super::identification::Identification,
    /// The two-rate filter's covariance job running beside the loop.
    covariance: Option<Lane>,
    /// The covariance lane's record so far.
    lane: LaneRecord,
    /// The last covariance job joined failed (no gain).
    chain_failed: bool,
    /// Which telemetry the filter leaves out ([`DENSE_TELEMETRY_INTERVAL`]).
    thin: Thinning,
}

/// A covariance job on its thread: its gain and its run time.
type CovarianceThread = std::thread::JoinHandle<(Option<crate::estimate::LaneGain>, std::time::Duration)>;

/// The two-rate filter's covariance job out: its generation, its thread, and the ground
/// time from which it is joined ([`LANE_RIPE`]).
struct Lane {
    generation: u64,
    job: CovarianceThread,
    ripe: f64,
}

/// A covariance job is joined no sooner than this fraction of the chain it computes after
/// it was taken (ground time): the 50 m hose's took 212 ms per 400 ms of chain in `skyhose
/// bench scale`, 0.53; the 30 m hose's up to 63 ms per 100 ms, 0.63. In steady state a job
/// is needed a window after it was taken, so this changes nothing there.
pub const LANE_RIPE: f64 = 0.75;

/// A vehicle's reported thrust older than this no longer stands for what it applies; the
/// commanded thrust does \[s\].
pub const REPORT_STALE: f64 = 0.2;

/// The telemetry the filter leaves out: of each kind from each vehicle, all but one message
/// per `every` seconds (0: none left out).
#[derive(Debug, Clone)]
struct Thinning {
    every: f64,
    /// Per vehicle, the grid slot each kind was last taken in.
    taken: Vec<Vec<(std::mem::Discriminant<Telemetry>, i64)>>,
}

impl Thinning {
    /// The stamp vehicle `j`'s `telemetry` at ground time `t` goes into the filter with, or
    /// `None` if it is left out: thinning, one message of each kind per interval, moved to
    /// the interval's start (one instant for every vehicle, so one propagation of the dense
    /// covariance per interval: [`crate::estimate::measurement::aligned_to`]); late ones
    /// are left out too (each would roll the filter back), and so is one more than half an
    /// interval after its instant (a first-order move that long would cost more than it
    /// brings).
    fn stamp(&mut self, j: usize, telemetry: &Telemetry, t: f64) -> Option<f64> {
        let (Some(last), true) = (self.taken.get_mut(j), self.every > 0.0) else { return Some(t) };
        let kind = std::mem::discriminant(telemetry);
        let slot = (t / self.every + 1e-9).floor() as i64;
        let instant = slot as f64 * self.every;
        if t - instant > 0.5 * self.every {
            return None;
        }
        match last.iter_mut().find(|(k, _)| *k == kind) {
            Some((_, taken)) if slot <= *taken => None,
            Some((_, taken)) => {
                *taken = slot;
                Some(instant)
            }
            None => {
                last.push((kind, slot));
                Some(instant)
            }
        }
    }
}

impl ControlCore {
    /// Builds the core for a scenario's formation.
    pub fn new(sc: &Scenario) -> Result<Self, CoreError> {
        let p = &sc.system;
        let traj = sc.trajectory.clone().ok_or_else(|| CoreError::NoTrajectory(sc.name.clone()))?;
        let max_thrust: Vec<f64> = p.quads().iter().map(|q| DEFAULT_THRUST_FACTOR * q.mass * p.g()).collect();
        let (ctrl, fine) = service_cascade(p, &traj, &max_thrust, &[]).map_err(CoreError::Design)?;
        let nominal = traj.sample(p, 0.0).map_err(|_| CoreError::Desired(0.0))?;
        let mut filter_cfg = service_filter(p, &nominal);
        filter_cfg.lane_stride = lane_stride(p.n());
        if sc.control.offset_free {
            // With a vertical component beside κ_j (see [`VERTICAL_DISTURBANCE_RATE`]).
            filter_cfg.disturbance = Some(crate::estimate::DisturbanceModel {
                vertical: true,
                vertical_rate: VERTICAL_DISTURBANCE_RATE,
                ..Default::default()
            });
        }
        let mut core = Self {
            p: p.clone(),
            trajectory: traj.clone(),
            origin: 0.0,
            filter: LendableFilter::new(HoseFilter::new(p, filter_cfg.clone(), 0.0, nominal.state())),
            filter_cfg,
            ctrl,
            fine,
            fine_flown: None,
            inputs: Inputs::zeros(p.n_q()),
            max_thrust,
            clocks: vec![ClockSync::default(); p.n_q()],
            reported: vec![None; p.n_q()],
            setpoints: vec![None; p.n_q()],
            measured: vec![None; p.n_q()],
            attitudes: vec![None; p.n_q()],
            effectiveness: crate::estimate::ThrustEffectiveness::new(p.n_q()),
            thrust_map: crate::estimate::ThrustMap::linear(p.n_q()),
            identification: super::identification::Identification::new(p.n_q(), Default::default()),
            covariance: None,
            lane: LaneRecord::default(),
            chain_failed: false,
            thin: Thinning { every: 0.0, taken: vec![Vec::new(); p.n_q()] },
        };
        core.follow_reference();
        Ok(core)
    }

    /// Estimates with the two-rate filter from now on ([`crate::estimate::two_rate`], a
    /// covariance job per `window` periods, run beside the loop), restarted at the
    /// formation's state at time `t`.
    pub fn use_two_rate(&mut self, t: f64, window: usize) {
        self.filter_cfg.lane_window = window;
        let state = self.desired(t).map_or_else(|| self.filter.get().belief().x.clone(), |s| s.state());
        self.reset_estimate(t, state);
    }

    /// Hands the estimate over, belief and all, to the filter for the hose's size and the
    /// phase (`converged`: the team under the LQR, or a take-off's estimate past its first
    /// [`crate::service::flight::TAKEOFF_CONVERGE`] seconds; else a take-off's estimate
    /// converging). Converged, a hose of [`TWO_RATE_FROM_LINKS`] links or more is estimated
    /// with the two-rate filter, unless the filter estimates disturbances (`[control]
    /// offset_free`: the 30 m hose on a field day completed 4 of 8 flights on the two-rate
    /// filter, 16 of 16 on the dense one). An estimate converges on the dense filter (see
    /// [`TWO_RATE_FROM_LINKS`]), thinned from [`THIN_FROM_LINKS`] links unless it estimates
    /// disturbances (thinned, the 10 m hose's field day with offset-free completed 19 of 32
    /// flights against 31).
    pub fn estimate_with(&mut self, converged: bool) {
        let long = self.p.n() >= TWO_RATE_FROM_LINKS;
        let plain = self.filter_cfg.disturbance.is_none();
        let window = if converged && long && plain { lane_window(self.p.n()) } else { 0 };
        let thin = !converged && plain && self.p.n() >= THIN_FROM_LINKS;
        self.thin.every = if thin { DENSE_TELEMETRY_INTERVAL } else { 0.0 };
        if window != self.filter_cfg.lane_window {
            self.filter_cfg.lane_window = window;
            if window > 0 && self.filter.lent() {
                // Beside the loop, as the take-off's dense estimate was.
                self.filter.hand_over(window);
            } else {
                self.filter.here().set_lane_window(window);
            }
            self.covariance = None;
            self.chain_failed = false;
        }
    }

    /// The filter's chain linearised about the reference followed (see
    /// [`HoseFilter::follow_reference`]).
    fn follow_reference(&mut self) {
        let (p, trajectory, origin) = (self.p.clone(), self.trajectory.clone(), self.origin);
        self.filter.here().follow_reference(std::sync::Arc::new(move |t| {
            trajectory.sample(&p, t - origin).ok().map(|s| (s.state(), s.inputs()))
        }));
    }

    /// Before an estimate up to ground time `until`: the two-rate filter's job out is joined
    /// (waiting for it if need be) when its chain reaches less than a window past `until`.
    /// The join depends on the filter's state alone, so a flight in virtual time is the
    /// same flight whatever the machine.
    fn join_covariance(&mut self, until: f64) {
        // Joined while the chain still reaches a window past the estimate: the next job,
        // taken at once, then has a window's time to run (joined only when the chain is
        // about to run out, every job would have a window less a period, and wait).
        let window = (self.filter_cfg.lane_window + 1) as f64 * self.filter.get().lane_period();
        let needed = self.filter.get().lane_horizon().is_some_and(|h| h < until + window);
        // Not before it is ripe: a job taken with the chain short (at its start, or after
        // a reset) is needed at once, and joined then it held the control thread for its
        // whole run (the 50 m hose live: three joins of 220-237 ms, and the loop-stall
        // failsafe). Meanwhile the filter's measurements past the chain wait for it
        // (`HoseFilter::estimate`), the mean predicted on.
        let ripe = self.covariance.as_ref().is_some_and(|c| until >= c.ripe);
        if needed && ripe {
            if let Some(Lane { generation, job, .. }) = self.covariance.take() {
                let began = std::time::Instant::now();
                // A panicked job is a failed one: the chain keeps its periods.
                let (gain, took) = job.join().unwrap_or((None, std::time::Duration::ZERO));
                self.lane.push(took, began.elapsed());
                self.chain_failed = gain.is_none();
                self.filter.here().install_covariance(generation, gain);
            }
        }
    }

    /// Before an estimate up to `until` that would run past the chain's end: its next job
    /// starts now, and the measurements past the chain wait for it (without one out, the
    /// filter would fall back on a dense update: 140-170 ms at 100 links under 8 vehicles,
    /// on the control thread, as the 50 m hose's chain started live).
    fn keep_chain_going(&mut self, until: f64) {
        // Not after a failed job: the chain runs out and a dense update starts a new one
        // (a job failing for good, as a NaN exponential did on the 10 m hose's move, would
        // otherwise hold the measurements back job after job).
        if !self.chain_failed && self.filter.get().lane_horizon().is_some_and(|h| h < until) {
            self.start_covariance(until);
        }
    }

    /// After an estimate: the two-rate filter's next covariance job, if due, starts on its
    /// own thread.
    fn start_covariance(&mut self, until: f64) {
        if self.covariance.is_some() {
            return;
        }
        if let Some((generation, job)) = self.filter.here().take_covariance_job() {
            let ripe = until + LANE_RIPE * job.periods as f64 * job.period;
            let run = move || {
                let began = std::time::Instant::now();
                let gain = job.run();
                (gain, began.elapsed())
            };
            match crate::realtime::spawn_beside_loop("covariance", run) {
                Ok(job) => self.covariance = Some(Lane { generation, job, ripe }),
                // No thread: a failed job (the chain runs out and the filter updates densely).
                Err(e) => {
                    tracing::warn!("covariance job not started: {e}");
                    self.filter.here().install_covariance(generation, None);
                }
            }
        }
    }

    /// Feeds one telemetry message of vehicle `j` that arrived at ground time `arrival`.
    /// Its vehicle stamp is mapped to the ground clock by TIMESYNC (or, until the vehicle
    /// answers, by the smallest arrival − stamp seen).
    pub fn ingest(&mut self, j: usize, telemetry: &Telemetry, arrival: f64) {
        let Some(clock) = self.clocks.get_mut(j) else { return };
        if let Telemetry::TimeSync { tc1, ts1 } = telemetry {
            clock.answer(arrival, *tc1, *ts1);
            return;
        }
        let Some(ts) = telemetry.stamp() else { return };
        if clock.heard(ts, arrival) {
            // A reboot: what was measured of this vehicle belongs to its previous life.
            self.measured[j] = None;
            self.attitudes[j] = None;
            self.reported[j] = None;
            self.setpoints[j] = None;
        }
        let Some(t) = clock.to_ground(ts) else { return };
        if let Telemetry::AttitudeTarget { thrust, R, .. } = telemetry {
            self.identification.setpoint(j, ts, R);
            // What the vehicle applies, whatever its mode (its own hold before OFFBOARD):
            // the thrust, and the attitude its onboard loop tracks (the moments follow).
            self.inputs.f[j] = self.thrust_map.fraction(j, *thrust) * self.max_thrust[j] * self.effectiveness.get(j);
            self.setpoints[j] = Some(*R);
            self.filter.set_commands(t, &self.inputs, &self.setpoints);
            self.reported[j] = Some(self.reported[j].map_or(t, |r: f64| r.max(t)));
            return;
        }
        if let Telemetry::Attitude { R, .. } = telemetry {
            if R.iter().all(|v| v.is_finite()) {
                self.attitudes[j] = Some(*R);
                self.identification.attitude(j, ts, R);
            }
        }
        if let Telemetry::LocalPosition { position, .. } = telemetry {
            if position.iter().all(|v| v.is_finite()) && self.measured[j].is_none_or(|(s, _)| t >= s) {
                self.measured[j] = Some((t, *position));
            }
        }
        let Some(stamp) = self.thin.stamp(j, telemetry, t) else { return };
        let measured = measurements(telemetry, j, t);
        let measured = if stamp == t { measured } else { crate::estimate::measurement::aligned_to(&measured, stamp) };
        for m in measured {
            self.filter.push(m);
        }
    }

    /// The setpoints at ground time `t` (one SET_ATTITUDE_TARGET per vehicle, vehicle j
    /// addressed as `sysids[j]`).
    pub fn tick(&mut self, t: f64, sysids: &[u8]) -> Result<Vec<MavMessage>, CoreError> {
        // Feedback on the estimate from the first tick: no trust gate. (A gate that fed
        // the desired state until the filter was confident made it worse: 3.9 m drift.)
        // The setpoints reach the vehicles half a round trip from now: command for then.
        self.choose_fine_gain();
        let lead = self.uplink_delay();
        self.join_covariance(t + lead);
        self.keep_chain_going(t + lead);
        let x = self.filter.here().estimate(t + lead).clone();
        self.start_covariance(t + lead);
        self.learn_effectiveness();
        let tr = t + lead - self.origin;
        let cmds = self.ctrl.commands_against(tr, &x, &self.filter.get().belief().d).ok_or(CoreError::Desired(tr))?;
        if !cmds.iter().all(ThrustCommand::is_finite) {
            return Err(CoreError::NonFinite(t));
        }
        let mut out = Vec::with_capacity(cmds.len());
        let mut commanded = false;
        for (j, c) in cmds.iter().enumerate() {
            // The vehicle produces κ_j g_j(u) of its full thrust for command u: ask for
            // g_j⁻¹(f / (κ_j f_max)).
            let thrust = self.thrust_map.command(j, c.f / (self.max_thrust[j] * self.effectiveness.get(j)));
            // While identifying, the doublets ride on the attitude (for when it arrives).
            let R = Doublets::apply(&self.identification.tilt(j, t + lead), &c.R);
            let sp = AttitudeSetpoint { R, Omega: None, thrust };
            out.push(attitude_target(&sp, sysids.get(j).copied().unwrap_or(0), (t * 1e3) as u32));
            // The estimator's input model: thrust along the body axis, as the vehicle reports
            // applying it, else as commanded; the moments are tracked onboard and unknown
            // here, taken as zero (the measured attitude and rates carry them).
            if self.reported[j].is_none_or(|r| t - r > REPORT_STALE) {
                self.inputs.f[j] = c.f;
                self.inputs.M[j] = Vector3::zeros();
                self.setpoints[j] = Some(R);
                commanded = true;
            }
        }
        if commanded {
            self.filter.set_commands(t, &self.inputs, &self.setpoints);
        }
        Ok(out)
    }

    /// Begins the doublets that identify the vehicles' attitude loops at ground time `t`.
    pub fn begin_identification(&mut self, t: f64) {
        self.identification.begin(t);
    }

    /// Whether the doublets are flown and their record complete at `t` (false when none
    /// began).
    pub fn identification_complete(&self, t: f64) -> bool {
        self.identification.complete(t)
    }

    /// Whether an identification is under way.
    pub fn identifying(&self) -> bool {
        self.identification.running()
    }

    /// Ends the identification and returns its fit and redesign as a job (the output-error
    /// fits and the Riccati designs take longer than a control tick: run it beside the loop,
    /// then [`Self::install_cascade`] its cascade).
    pub fn redesign_job(&mut self) -> impl FnOnce() -> Redesign + Send + 'static {
        let records = self.identification.take_records();
        let (p, trajectory, max_thrust) = (self.p.clone(), self.trajectory.clone(), self.max_thrust.clone());
        move || {
            let fits: Vec<_> = records.iter().map(crate::estimate::identify::VehicleRecord::fit).collect();
            let lags: Vec<f64> = fits.iter().map(|f| f.map_or(0.0, |f| f.lag())).collect();
            let cascade = service_cascade(&p, &trajectory, &max_thrust, &lags).map_err(|e| format!("{e:?}"));
            let responses: Vec<_> = fits
                .iter()
                .map(|f| {
                    f.map_or(crate::control::margins::VehicleResponse { tau: 0.0, delay: 0.0 }, |f| {
                        crate::control::margins::VehicleResponse {
                            tau: f.x.tau.max(f.y.tau),
                            delay: f.x.delay.max(f.y.delay),
                        }
                    })
                })
                .collect();
            let margins =
                cascade.as_ref().ok().and_then(|(c, fine)| cascade_margins(&p, &trajectory, c, fine, &responses));
            Redesign { fits, cascade, margins, took: None }
        }
    }

    /// Flies `ctrl` and its fine gains from the next tick, following the present reference
    /// and carrying the lag model's state over.
    pub fn install_cascade(&mut self, mut ctrl: ThrustVectorLqr, fine: Vec<FineDesign>) {
        ctrl.set_trajectory(&self.trajectory);
        ctrl.carry_state_from(&self.ctrl);
        self.ctrl = ctrl;
        self.fine = fine;
        self.fine_flown = None;
    }

    /// The cascade's margins per vehicle channel (module `control::margins`) about the
    /// formation, the vehicles responding as `vehicles` says: for the coarse gain, and for
    /// the highest fine gain (flown near the goal when the link is quick).
    pub fn margins(
        &self,
        vehicles: &[crate::control::margins::VehicleResponse],
    ) -> Option<(Vec<ChannelMargin>, Vec<ChannelMargin>)> {
        cascade_margins(&self.p, &self.trajectory, &self.ctrl, &self.fine, vehicles)
    }

    /// Each vehicle's attitude lag in the cascade's model \[s\].
    pub fn modelled_lags(&self) -> &[f64] {
        self.ctrl.lags()
    }

    /// TIMESYNC requests due at ground time `t`: (vehicle, message), vehicle j addressed as
    /// `sysids[j]`.
    pub fn timesync_requests(&mut self, t: f64, sysids: &[u8]) -> Vec<(usize, MavMessage)> {
        let mut out = Vec::new();
        for (j, c) in self.clocks.iter_mut().enumerate() {
            if let Some(m) = c.request(t, sysids.get(j).copied().unwrap_or(0)) {
                out.push((j, m));
            }
        }
        out
    }

    /// The one-way delay to the slowest vehicle (half its shortest TIMESYNC round trip,
    /// at most [`MAX_LEAD`]; 0 before any answer) \[s\].
    pub fn uplink_delay(&self) -> f64 {
        self.clocks.iter().filter_map(ClockSync::rtt).fold(0.0, f64::max).min(2.0 * MAX_LEAD) / 2.0
    }

    /// The longest round trip to any vehicle, once every vehicle has answered TIMESYNC \[s\].
    pub fn round_trip(&self) -> Option<f64> {
        self.clocks.iter().map(ClockSync::rtt).try_fold(0.0, |m: f64, r| r.map(|r| m.max(r)))
    }

    /// The fine gain flown: its weight on δx_0 and its share in the law now (None: the
    /// coarse gain alone).
    pub fn fine_gain(&self) -> Option<(f64, f64)> {
        self.fine_flown.map(|k| (self.fine[k].weight, self.ctrl.fine_share()))
    }

    /// Flies the highest fine gain the measured round trip admits ([`FINE_GAINS`]).
    fn choose_fine_gain(&mut self) {
        let choice = self.round_trip().and_then(|rtt| self.fine.iter().position(|f| rtt <= f.max_rtt));
        if choice != self.fine_flown {
            self.fine_flown = choice;
            self.ctrl.set_fine_gain(choice.map(|k| (self.fine[k].K.clone(), self.fine[k].radius)));
        }
    }

    /// Vehicle `j`'s clock mapping.
    pub fn clock(&self, j: usize) -> Option<&ClockSync> {
        self.clocks.get(j)
    }

    /// The system flown.
    pub fn system(&self) -> &crate::model::SystemParams {
        &self.p
    }

    /// The desired x_0 at ground time `t`.
    pub fn desired_x0(&self, t: f64) -> Option<Vector3<f64>> {
        self.desired(t).map(|d| d.x[0])
    }

    /// The desired state and inputs at ground time `t`.
    pub fn desired(&self, t: f64) -> Option<crate::flatness::FlatSample> {
        self.trajectory.sample(&self.p, t - self.origin).ok()
    }

    /// Follows `trajectory` from now on, read at t − `origin` at ground time t. It must keep
    /// the scenario's formation shape (see [`ThrustVectorLqr::set_trajectory`]).
    pub fn set_reference(&mut self, trajectory: crate::flatness::FlatTrajectory, origin: f64) {
        self.ctrl.set_trajectory(&trajectory);
        self.trajectory = trajectory;
        self.origin = origin;
        self.follow_reference();
    }

    /// The reference followed and its origin.
    pub fn reference(&self) -> (&crate::flatness::FlatTrajectory, f64) {
        (&self.trajectory, self.origin)
    }

    /// Drops the telemetry and inputs waiting for the estimate from before `t` (while the
    /// estimate is not advanced: on the ground, or with the vehicles on their own).
    pub fn discard_telemetry_before(&mut self, t: f64) -> usize {
        self.filter.here().discard_before(t)
    }

    /// Advances the estimate to ground time `t` without commanding (the vehicles fly on
    /// their own).
    pub fn update_estimate(&mut self, t: f64) {
        if self.thin.every > 0.0 || self.filter.handing_over() {
            // Thinned, a long hose's take-off: its dense estimate beside the loop, and its
            // hand-over to the two-rate filter.
            self.filter.estimate_behind(t, DENSE_TELEMETRY_INTERVAL);
        } else {
            self.join_covariance(t);
            self.keep_chain_going(t);
            self.filter.here().estimate(t);
            self.start_covariance(t);
        }
        self.learn_effectiveness();
    }

    /// The estimated disturbance force on vehicle `j` (model frame; zero without
    /// `[control] offset_free`) \[N\].
    pub fn disturbance(&self, j: usize) -> Vector3<f64> {
        self.filter.get().belief().d.get(j).copied().unwrap_or_else(Vector3::zeros)
    }

    /// Whether the filter's disturbance estimate of vehicle `j` is at its bound (the force is
    /// more than the team is sized for, or the filter is failing).
    pub fn disturbance_at_bound(&self, j: usize) -> bool {
        self.filter_cfg.disturbance.is_some_and(|m| self.disturbance(j).norm() >= 0.99 * m.max)
    }

    /// The thrust the safety monitor allows vehicle `j` below its maximum, the margin kept
    /// (`thrust_margin` of it) \[N\].
    pub fn thrust_ceiling(&self, j: usize, thrust_margin: f64) -> f64 {
        (1.0 - thrust_margin) * self.max_thrust[j] * self.effectiveness.get(j)
    }

    /// Feeds the filter's accelerometer residuals to the thrust-effectiveness estimate.
    fn learn_effectiveness(&mut self) {
        for (j, r) in self.filter.take_thrust_residuals() {
            let Some(q) = self.p.quads().get(j) else { continue };
            let nominal = self.inputs.f[j] / self.effectiveness.get(j);
            self.effectiveness.learn(j, r, nominal, q.mass, self.p.g());
        }
    }

    /// Fits vehicle `j`'s thrust map to its own hover thrust `u_hover` (the normalised
    /// command that holds it alone gives m_Q g / f_max); the accelerometer's κ_j refines it.
    /// Returns the curve factor b; refused with the reason (the map left as it was).
    pub fn fit_hover_thrust(&mut self, j: usize, u_hover: f64) -> Result<f64, String> {
        let (Some(q), Some(&max)) = (self.p.quads().get(j), self.max_thrust.get(j)) else {
            return Err(format!("no vehicle {j}"));
        };
        self.thrust_map.fit_hover(j, u_hover, q.mass * self.p.g() / max)
    }

    /// Per vehicle: the thrust it produces per unit the model expects (learnt).
    pub fn thrust_effectiveness(&self, j: usize) -> f64 {
        self.effectiveness.get(j)
    }

    /// Starts the filter over at ground time `t` from `state` (after a take-off: the
    /// quasi-static estimate of the hanging hose).
    pub fn reset_estimate(&mut self, t: f64, state: crate::model::State) {
        let mut filter = HoseFilter::new(&self.p, self.filter_cfg.clone(), t, state);
        filter.set_commands(t, &self.inputs, &self.setpoints);
        self.filter.replace(filter);
        // A job of the old filter's is void (its thread runs out on its own).
        self.covariance = None;
        self.chain_failed = false;
        self.follow_reference();
    }

    /// The quasi-static estimate from the filter's current quadrotor positions and
    /// attitudes (the hanging shape they imply), if one exists.
    pub fn quasi_static(&self) -> Option<crate::model::State> {
        let x = &self.filter.get().belief().x;
        let pos = x.positions(&self.p);
        let quads: Vec<Vector3<f64>> = self.p.quads().iter().map(|q| pos[q.index]).collect();
        crate::estimate::quasi_static::quasi_static(&self.p, &quads, &x.R).ok().filter(|s| s.is_finite())
    }

    /// The quasi-static estimate from the vehicles' last measured positions and attitudes,
    /// if every vehicle has been heard and a hanging shape fits.
    pub fn quasi_static_from_measured(&self) -> Option<crate::model::State> {
        let quads: Option<Vec<Vector3<f64>>> = self.measured.iter().map(|m| m.map(|(_, x)| x)).collect();
        let attitudes: Option<Vec<Matrix3<f64>>> = self.attitudes.iter().copied().collect();
        crate::estimate::quasi_static::quasi_static(&self.p, &quads?, &attitudes?).ok().filter(|s| s.is_finite())
    }

    /// Per vehicle: its last measured position (model frame) and when (ground time).
    pub fn measured_positions(&self) -> &[Option<(f64, Vector3<f64>)>] {
        &self.measured
    }

    /// Per vehicle: its last measured attitude.
    pub fn measured_attitudes(&self) -> &[Option<Matrix3<f64>>] {
        &self.attitudes
    }

    /// The inputs in force: per vehicle the thrust it reports applying (else the commanded
    /// one) and the commanded moments.
    pub fn inputs(&self) -> &Inputs {
        &self.inputs
    }

    /// Per vehicle: thrust at full throttle \[N\].
    pub fn max_thrust(&self) -> &[f64] {
        &self.max_thrust
    }

    /// The two-rate filter's covariance lane so far (empty for the dense filter).
    pub fn lane_record(&self) -> &LaneRecord {
        &self.lane
    }

    /// The dense estimate's jobs beside the loop so far (a long hose's take-off; see
    /// [`LendableFilter::estimate_behind`]).
    pub fn behind_record(&self) -> &LaneRecord {
        self.filter.record()
    }

    /// The current hose-state estimate's filter.
    pub fn filter(&self) -> &HoseFilter {
        self.filter.get()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The 30 m hose's dense filter takes one message of a kind per vehicle per interval,
    /// every vehicle's moved to the interval's start, and no late one; the two-rate filter
    /// and shorter hoses take every message.
    #[test]
    fn a_long_hoses_dense_filter_takes_a_few_messages_a_second_at_one_instant_for_all() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let sc = Scenario::load(&root.join("configs/scenarios/hose-30m-6quad.toml")).unwrap();
        let mut core = ControlCore::new(&sc).unwrap();
        let attitude = |t| Telemetry::Attitude { t, R: Matrix3::identity(), Omega: Vector3::zeros() };
        core.estimate_with(false);
        assert_eq!(core.thin.every, DENSE_TELEMETRY_INTERVAL);
        // 50 Hz for 2 s, vehicle j sampling j × 4 ms after vehicle 0.
        let taken = |core: &mut ControlCore, j: usize| -> Vec<(f64, f64)> {
            (0..100)
                .map(|k| k as f64 * 0.02 + j as f64 * 0.004)
                .filter_map(|t| core.thin.stamp(j, &attitude(t), t).map(|s| (t, s)))
                .collect()
        };
        let (a, b) = (taken(&mut core, 0), taken(&mut core, 3));
        let intervals = (2.0 / DENSE_TELEMETRY_INTERVAL).round() as usize;
        assert_eq!((a.len(), b.len()), (intervals, intervals), "{a:?} {b:?}");
        for (k, ((ta, sa), (tb, sb))) in a.iter().zip(&b).enumerate() {
            // Each interval's first message, both at the interval's start.
            let start = k as f64 * DENSE_TELEMETRY_INTERVAL;
            assert!((ta - start).abs() < 1e-9 && (tb - start - 0.012).abs() < 1e-9, "{a:?} {b:?}");
            assert!((sa - start).abs() < 1e-9 && (sb - start).abs() < 1e-9, "{a:?} {b:?}");
        }
        // A late message is left out, and so is a first one more than half an interval
        // after its instant.
        assert_eq!(core.thin.stamp(0, &attitude(0.5), 0.5), None);
        let (late, next) = (2.0 + 0.6 * DENSE_TELEMETRY_INTERVAL, 2.0 + 1.4 * DENSE_TELEMETRY_INTERVAL);
        assert_eq!(core.thin.stamp(1, &attitude(late), late), None);
        let instant = 2.0 + DENSE_TELEMETRY_INTERVAL;
        assert!(core.thin.stamp(1, &attitude(next), next).is_some_and(|s| (s - instant).abs() < 1e-9));
        core.estimate_with(true);
        assert_eq!(core.thin.every, 0.0);
        assert_eq!(core.thin.stamp(0, &attitude(0.5), 0.5), Some(0.5));
        assert!(core.filter().two_rate());
        // With disturbances estimated (offset-free): dense and every message, throughout.
        core.filter_cfg.disturbance = Some(Default::default());
        for converged in [false, true] {
            core.estimate_with(converged);
            assert_eq!(core.thin.every, 0.0);
            assert!(!core.filter().two_rate());
        }
        // The 10 m hose's (20 links) takes every message.
        let short = Scenario::load(&root.join("configs/scenarios/hose-10m-4quad.toml")).unwrap();
        let mut core = ControlCore::new(&short).unwrap();
        core.estimate_with(false);
        assert_eq!(taken(&mut core, 0).len(), 100);
    }
}
