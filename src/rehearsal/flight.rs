//! One rehearsal flight: the service's flight manager (the same estimator, cascade and safety
//! responses as `serve`) flies the mission against the emulated fleet in virtual time,
//! under the conditions drawn for its seed, and the flight is summed up in one record.

use std::ops::ControlFlow;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::RehearsalError;
use super::conditions::{Conditions, Drawn};
use crate::config::Scenario;
use crate::config::service::{FleetStart, ServiceConfig};
use crate::emulator::vehicle_spec::plant_with;
use crate::emulator::{Faults, Fleet, Gust};
use crate::link::profile::Profile;
use crate::mission::Mission;
use crate::model::SystemParams;
use crate::safety::Limits;
use crate::service::ControlCore;
use crate::service::flight::{FlightManager, MissionState, TeamCommand, TeamMode};
use crate::service::virtual_mission::fly_manager_until;

/// An air start gives the estimate this long to settle before the mission starts \[s\].
pub const AIR_SETTLE: f64 = 6.0;
/// A refused start is tried again this often, until [`START_TIMEOUT`] \[s\].
pub const START_RETRY: f64 = 0.5;
/// A mission not started by then is refused \[s\].
pub const START_TIMEOUT: f64 = 20.0;
/// Simulated seconds a flight is given beyond its own for a design run beside the loop
/// (virtual time runs tens of times faster than the thread that designs).
pub const BACKGROUND_DESIGN_ALLOWANCE: f64 = 120.0;
/// The first second of the flown mission (the hand-over's transient) is not judged \[s\].
pub const JUDGED_FROM: f64 = 1.0;
/// The error envelope's step in mission time \[s\].
pub const ENVELOPE_STEP: f64 = 0.5;
/// Plant step of a rehearsal \[s\] (the scenario's own when finer).
const MAX_DT: f64 = 1e-3;

/// How a flight ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Every step flown (and landed, if the mission lands).
    Completed,
    /// Stopped by a safety response.
    Aborted,
    /// Refused at start (validation, the vehicles' settings).
    Refused,
    /// Still under way when the flight's time ran out.
    Timeout,
}

/// One flight, as `--out` writes it (one JSON line).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlightRecord {
    /// The seed (rerun alone with `--seed`).
    pub seed: u64,
    /// The conditions drawn.
    pub conditions: Drawn,
    /// How it ended.
    pub outcome: Outcome,
    /// Why, for a person (the mission's reason, or the refusal).
    pub reason: Option<String>,
    /// The safety responses that fired, in order (`link_lost`, `geofence`, `divergence`, ...).
    pub failsafes: Vec<String>,
    /// Filter resets while the mission's clock ran (a reset is a defined response, but a
    /// flight that needed none is the one the estimate carried).
    #[serde(default)]
    pub filter_resets: usize,
    /// Times the take-off's dense estimate was lent to a job beside the loop (a long hose's;
    /// [`crate::service::lendable_filter`]).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub estimates_lent: usize,
    /// The two-rate filter's covariance jobs joined (a long hose's, once its estimate has
    /// converged; as many as the lane's record keeps, at least
    /// [`crate::service::core::LANE_RECORD`]).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub covariance_jobs: usize,
    /// Worst true ‖x₀ − x₀d‖ while the mission flew \[m\] (None: it never flew).
    pub worst_x0_error: Option<f64>,
    /// Worst true ‖x₀ − x₀d‖ once the mission's first step is flown \[m\] (None: it never
    /// got that far).
    #[serde(default)]
    pub worst_x0_after_first_step: Option<f64>,
    /// Worst distance of any hose point from its desired place \[m\].
    pub worst_point_error: Option<f64>,
    /// The lowest true hose point above the ground while the mission flew \[m\].
    pub lowest_point: Option<f64>,
    /// The lowest point less the configured ground clearance \[m\] (negative: broken).
    pub clearance_margin: Option<f64>,
    /// Largest commanded thrust over the maximum.
    pub peak_thrust: Option<f64>,
    /// Mission time flown \[s\].
    pub flown: f64,
    /// Plant time the flight lasted, start-up, take-off and landing included \[s\].
    pub simulated: f64,
    /// True ‖x₀ − x₀d‖ every [`ENVELOPE_STEP`] of mission time (None where not flying).
    pub x0_error: Vec<Option<f64>>,
    /// Wall-clock time the flight took \[s\] (the only figure that differs between runs).
    pub wall_seconds: f64,
    /// The longest run of judged ticks in which some vehicle's moments were saturated for
    /// more than half the tick \[s\] (sustained saturation: an oscillating loop).
    #[serde(default)]
    pub longest_saturation: f64,
    /// The most saturated vehicle's share of the judged time.
    #[serde(default)]
    pub saturated_share: f64,
    /// Each vehicle's identified attitude loop (empty: identification off).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub identified: Vec<Option<crate::estimate::identify::VehicleFit>>,
    /// The margins of the cascade designed on them, per channel: (coarse gain, fine gain).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub margins: Option<(Vec<crate::control::margins::ChannelMargin>, Vec<crate::control::margins::ChannelMargin>)>,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// A hose snapshot: the true and the desired point positions at a mission time.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Snapshot {
    /// Mission time \[s\].
    pub tau: f64,
    /// True points (model frame) \[m\].
    pub truth: Vec<[f64; 3]>,
    /// Desired points \[m\].
    pub desired: Vec<[f64; 3]>,
}

/// What every flight of a rehearsal shares: the service's configuration, its scenario, the
/// mission and the conditions.
#[derive(Debug, Clone)]
pub struct Rehearsal {
    scenario: Scenario,
    profile: Profile,
    params: std::collections::BTreeMap<String, f64>,
    /// The emulated vehicles' loops (`[fleet] loops`).
    loops: crate::emulator::onboard::Loops,
    /// The configuration's own vehicles (`[[fleet.vehicle]]`), flown where the conditions
    /// draw none.
    vehicles: Vec<crate::emulator::vehicle_spec::VehicleSpec>,
    limits: Limits,
    start: FleetStart,
    engage: bool,
    /// An engaged start settles on the vehicles' own hold first (`[control] settle_first`).
    settle_first: bool,
    /// Identify the attitude loops before the mission (`[control] identify`).
    identify: bool,
    /// What the identified vehicles must keep (`[control.identify_bounds]`).
    identify_bounds: crate::safety::loop_bounds::LoopBounds,
    /// Fit and design on a thread beside the loop, as `serve` does (virtual time does not
    /// wait for it: the flights are then not reproducible to the tick).
    background_design: bool,
    tick_every: usize,
    dt: f64,
    first_sysid: u8,
    mission: Mission,
    /// Mission time of the flown steps \[s\].
    duration: f64,
    takeoff: bool,
    land: bool,
    conditions: Conditions,
}

impl Rehearsal {
    /// The rehearsal of `mission` by the service `config` flies (its scenario `scenario`,
    /// already loaded) under `conditions`. The mission is compiled here, so a mission that
    /// cannot be flown at all is refused before any flight.
    pub fn new(
        config: &ServiceConfig,
        scenario: Scenario,
        mission: Mission,
        conditions: Conditions,
    ) -> Result<Self, RehearsalError> {
        let Some(shape) = scenario.equilibrium.clone() else {
            return Err(RehearsalError::Setup("the scenario has no hanging formation to fly missions from".into()));
        };
        let dt = scenario.run.dt.min(MAX_DT);
        let tick_every = (1.0 / (config.rate * dt)).round().max(1.0) as usize;
        let start = scenario.initial.x0;
        let plan = crate::mission::compile(&scenario.system, &shape, start, &mission)
            .map_err(|e| RehearsalError::Mission(e.to_string()))?;
        Ok(Self {
            profile: config.profile,
            params: config.emulated_params.clone(),
            loops: config.emulated_loops,
            vehicles: config.emulated_vehicles.clone(),
            limits: config.limits.clone(),
            start: config.start,
            engage: config.engage,
            settle_first: config.settle_first,
            identify: config.identify,
            identify_bounds: config.identify_bounds,
            background_design: false,
            tick_every,
            dt,
            first_sysid: config.sysid_base,
            duration: plan.duration,
            takeoff: plan.takeoff.is_some(),
            land: plan.land,
            mission,
            conditions,
            scenario,
        })
    }

    /// Fits and designs the identified cascade beside the control loop, as `serve` does.
    pub fn with_background_design(mut self) -> Self {
        self.background_design = true;
        self
    }

    /// The conditions file's thresholds.
    pub fn conditions(&self) -> &Conditions {
        &self.conditions
    }

    /// Mission time of the flown steps \[s\].
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// Simulated seconds a flight lasts at most.
    pub fn max_seconds(&self) -> f64 {
        let start = if self.engage { AIR_SETTLE } else { 0.0 } + START_TIMEOUT;
        let takeoff = if self.takeoff { 60.0 } else { 0.0 };
        let land = if self.land { 60.0 } else { 5.0 };
        // Virtual time runs on while the design runs beside it (tens of virtual seconds).
        let design = if self.background_design { BACKGROUND_DESIGN_ALLOWANCE } else { 0.0 };
        start + takeoff + 1.5 * self.duration + land + design
    }

    /// The conditions flight `seed` is flown under.
    pub fn drawn(&self, seed: u64) -> Drawn {
        let base = (self.scenario.telemetry.latency, self.scenario.telemetry.loss);
        self.conditions.draw(seed, self.scenario.system.n_q(), self.duration, base)
    }

    /// Flies seed `seed` (`wall_seconds` left 0 for the caller to fill).
    pub fn fly(&self, seed: u64) -> FlightRecord {
        self.fly_with(seed, None).0
    }

    /// Flies seed `seed` and keeps the hose every `snapshot_every` seconds of mission time.
    pub fn fly_with(&self, seed: u64, snapshot_every: Option<f64>) -> (FlightRecord, Vec<Snapshot>) {
        let c = self.drawn(seed);
        let sc = &self.scenario;
        // The conditions' vehicles, else the configuration's own.
        let specs = if c.vehicles.is_empty() { &self.vehicles } else { &c.vehicles };
        let plant = plant_with(&sc.plant.scaled(c.hose_mass_scale, c.link_length_scale), specs);
        let thrust = crate::control::DEFAULT_THRUST_FACTOR;
        let shape = sc.equilibrium.clone().expect("checked in Rehearsal::new");
        let mut fleet = match self.start {
            FleetStart::Ground => {
                Fleet::on_ground(&plant, &shape.state(&plant), self.limits.ground, self.first_sysid, thrust)
            }
            FleetStart::Air => {
                let mut f = Fleet::new(&plant, sc.initial.clone(), self.first_sysid, thrust);
                if self.limits.ground > -1e2 {
                    f.set_ground(crate::sim::ground::Ground::at(self.limits.ground));
                }
                f
            }
        };
        let mut telemetry = sc.telemetry.clone();
        telemetry.noise = scale_noise(&telemetry.noise, c.noise_scale);
        telemetry.latency = c.latency;
        telemetry.loss = c.loss;
        telemetry.seed = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0x7E1E;
        fleet.set_sensors(telemetry);
        fleet.set_loops(self.loops);
        fleet.set_profile(self.profile, &self.params);
        let profiles = fleet.fit_out(&plant, specs, self.profile, &self.params, c.motor_lag);
        fleet.set_motor_tau(c.motor_lag);
        fleet.set_faults(Faults {
            thrust_scale: c.thrust_effectiveness.clone(),
            jitter: c.jitter,
            ..Faults::default()
        });
        let turbulence_seed = seed ^ 0x7B0B_0000_0000_0018;
        fleet.set_environment(c.environment.environment(None, turbulence_seed));
        let n_q = sc.system.n_q();
        let sysids: Vec<u8> = (0..n_q).map(|j| self.first_sysid.wrapping_add(j as u8)).collect();
        let mut record = FlightRecord {
            seed,
            conditions: c.clone(),
            outcome: Outcome::Timeout,
            reason: None,
            failsafes: Vec::new(),
            filter_resets: 0,
            estimates_lent: 0,
            covariance_jobs: 0,
            worst_x0_error: None,
            worst_x0_after_first_step: None,
            worst_point_error: None,
            lowest_point: None,
            clearance_margin: None,
            peak_thrust: None,
            flown: 0.0,
            simulated: 0.0,
            x0_error: Vec::new(),
            wall_seconds: 0.0,
            longest_saturation: 0.0,
            saturated_share: 0.0,
            identified: Vec::new(),
            margins: None,
        };
        let core = match ControlCore::new(sc) {
            Ok(core) => core,
            Err(e) => {
                record.outcome = Outcome::Refused;
                record.reason = Some(format!("control: {e}"));
                return (record, Vec::new());
            }
        };
        let mut fm = FlightManager::new(core, sysids, self.profile, shape, self.limits.clone(), self.engage)
            .with_profiles(&profiles);
        if self.settle_first {
            fm = fm.settling_first();
        }
        if self.identify {
            fm = fm.with_identification(self.identify_bounds);
            if self.background_design {
                fm = fm.with_background_design();
            }
        }
        let mut flight = Progress::default();
        let mut snapshots = Vec::new();
        let seconds = self.max_seconds();
        let (c_gusts, ground, clearance) = (c.gusts.clone(), self.limits.ground, self.limits.ground_clearance);
        let end = fly_manager_until(
            &mut fleet,
            &mut fm,
            self.first_sysid,
            seconds,
            self.dt,
            self.tick_every,
            |t, fm, fleet| {
                let ControlFlow::Continue(()) = flight.start(t, fm, &self.mission, self.engage, &mut record) else {
                    return ControlFlow::Break(());
                };
                let Some(id) = flight.id else { return ControlFlow::Continue(()) };
                if let Some(b) = fm.breach() {
                    if flight.breach_at.is_none_or(|at| at < b.t) {
                        flight.breach_at = Some(b.t);
                        record.failsafes.push(b.kind.to_string());
                    }
                }
                let Some(r) = fm.missions().iter().find(|r| r.id == id) else { return ControlFlow::Break(()) };
                let (state, progress, reason, step) = (r.state, r.progress, r.reason.clone(), r.step);
                record.flown = progress;
                // Gusts in mission time, once the mission's clock runs.
                if flight.origin.is_none() && state == MissionState::Running && progress > 0.0 {
                    flight.origin = Some(t - progress);
                    let gusts = c_gusts
                        .iter()
                        .map(|g| Gust {
                            start: t - progress + g.tau,
                            duration: g.duration,
                            peak: Vector3::from(g.peak),
                        })
                        .collect();
                    flight.resets_at_origin = fm.core().filter().health(t).resets;
                    let faults = Faults { gusts, ..fleet.faults().clone() };
                    fleet.set_faults(faults);
                    if c.environment.filling.is_some() {
                        fleet.set_environment(c.environment.environment(flight.origin, turbulence_seed));
                    }
                }
                if flight.origin.is_some() {
                    record.filter_resets = fm.core().filter().health(t).resets.saturating_sub(flight.resets_at_origin);
                }
                let judged = matches!(state, MissionState::Running | MissionState::Paused)
                    && fm.mode().0 == TeamMode::Flying
                    && flight.origin.is_some_and(|o| t - o >= JUDGED_FROM);
                if judged {
                    let tau = t - flight.origin.unwrap_or(t);
                    let e0 = judge(t, tau, flight.judged, fm, fleet, &plant, ground, clearance, &mut record);
                    if step.is_some_and(|s| s >= 1) {
                        record.worst_x0_after_first_step =
                            Some(record.worst_x0_after_first_step.map_or(e0, |w| w.max(e0)));
                    }
                    flight.watch_saturation(t, fleet, &mut record);
                    flight.judged += 1;
                    if let Some(every) = snapshot_every {
                        if tau >= flight.next_snapshot {
                            flight.next_snapshot = tau + every;
                            if let Some(d) = fm.core().desired(t) {
                                let truth = fleet.state().positions(&plant).iter().map(|v| [v.x, v.y, v.z]).collect();
                                let desired = d.x.iter().map(|v| [v.x, v.y, v.z]).collect();
                                snapshots.push(Snapshot { tau, truth, desired });
                            }
                        }
                    }
                }
                let done = match state {
                    MissionState::Completed => Some(Outcome::Completed),
                    MissionState::Aborted => Some(Outcome::Aborted),
                    MissionState::Failed => Some(Outcome::Refused),
                    _ => None,
                };
                if let Some(o) = done {
                    record.outcome = o;
                    record.reason = reason;
                    return ControlFlow::Break(());
                }
                ControlFlow::Continue(())
            },
        );
        record.simulated = end;
        record.identified = fm.identified().map(<[_]>::to_vec).unwrap_or_default();
        record.margins = fm.margins().cloned();
        record.estimates_lent = fm.core().behind_record().jobs.len();
        record.covariance_jobs = fm.core().lane_record().jobs.len();
        if record.outcome == Outcome::Timeout {
            record.reason = Some(format!("not ended within {seconds:.0} s (team {:?})", fm.mode().0));
        }
        (record, snapshots)
    }
}

/// The start-up and bookkeeping of one flight.
#[derive(Debug, Default)]
struct Progress {
    created: bool,
    id: Option<u32>,
    next_try: f64,
    breach_at: Option<f64>,
    origin: Option<f64>,
    next_snapshot: f64,
    /// Ticks judged so far.
    judged: usize,
    /// The filter's resets when the mission's clock started.
    resets_at_origin: usize,
    /// Saturation bookkeeping: the last judged tick's time and each vehicle's saturated time
    /// then, since when ticks have been saturated, and each vehicle's judged saturated time.
    saturation: Option<(f64, Vec<f64>)>,
    saturated_since: Option<f64>,
    saturated: Vec<f64>,
    judged_time: f64,
}

impl Progress {
    /// Updates the saturation figures of `record` at judged tick `t`.
    fn watch_saturation(&mut self, t: f64, fleet: &Fleet, record: &mut FlightRecord) {
        let now: Vec<f64> = fleet.autopilots().iter().map(|a| a.saturated_time()).collect();
        if let Some((t0, before)) = self.saturation.take().filter(|(t0, _)| t > *t0) {
            let dt = t - t0;
            self.judged_time += dt;
            self.saturated.resize(now.len(), 0.0);
            let mut any = false;
            for (j, (a, b)) in now.iter().zip(&before).enumerate() {
                self.saturated[j] += a - b;
                any |= (a - b) > 0.5 * dt;
            }
            match (any, self.saturated_since) {
                (true, None) => self.saturated_since = Some(t0),
                (false, _) => self.saturated_since = None,
                _ => {}
            }
            if let Some(s) = self.saturated_since {
                record.longest_saturation = record.longest_saturation.max(t - s);
            }
            let worst = self.saturated.iter().copied().fold(0.0, f64::max);
            record.saturated_share = worst / self.judged_time;
        }
        self.saturation = Some((t, now));
    }
}

impl Progress {
    /// Creates and starts the mission (an air start after the estimate settles; refused
    /// starts tried again until [`START_TIMEOUT`]); Break when it is refused for good.
    fn start(
        &mut self,
        t: f64,
        fm: &mut FlightManager,
        mission: &Mission,
        engage: bool,
        record: &mut FlightRecord,
    ) -> ControlFlow<()> {
        let from = if engage { AIR_SETTLE } else { 0.0 };
        if self.id.is_some() || t < from.max(self.next_try) {
            return ControlFlow::Continue(());
        }
        self.next_try = t + START_RETRY;
        if fm.core().measured_positions().iter().any(Option::is_none) {
            // Not every vehicle heard yet: the mission cannot be planned from where it is.
            if t - from >= START_TIMEOUT {
                record.outcome = Outcome::Refused;
                record.reason = Some(format!("no position heard from every vehicle within {START_TIMEOUT} s"));
                return ControlFlow::Break(());
            }
            return ControlFlow::Continue(());
        }
        if !self.created {
            if let Err(e) = fm.command(t, TeamCommand::Create(mission.clone())) {
                record.outcome = Outcome::Refused;
                record.reason = Some(e.to_string());
                return ControlFlow::Break(());
            }
            self.created = true;
        }
        let id = fm.missions().last().map_or(1, |r| r.id);
        match fm.command(t, TeamCommand::Start(id)) {
            Ok(_) => self.id = Some(id),
            Err(e) if t - from >= START_TIMEOUT => {
                record.outcome = Outcome::Refused;
                record.reason = Some(e.to_string());
                return ControlFlow::Break(());
            }
            Err(_) => {}
        }
        ControlFlow::Continue(())
    }
}

/// The whole hose is judged every this many judged ticks (its desired shape costs a full
/// flatness sample); x₀ at every tick.
const SHAPE_EVERY: usize = 5;

/// Adds ground time `t` (mission time `tau`) to the record's worst figures; `k` counts the
/// judged ticks. Returns the true ‖x₀ − x₀d‖ now.
fn judge(
    t: f64,
    tau: f64,
    k: usize,
    fm: &FlightManager,
    fleet: &Fleet,
    plant: &SystemParams,
    ground: f64,
    clearance: f64,
    record: &mut FlightRecord,
) -> f64 {
    let (reference, origin) = fm.core().reference();
    let x0d = reference.x0.jet(t - origin, 0).value();
    let truth = fleet.state();
    let e0 = (truth.x0 - x0d).norm();
    let max = |a: Option<f64>, b: f64| Some(a.map_or(b, |a| a.max(b)));
    record.worst_x0_error = max(record.worst_x0_error, e0);
    if k % SHAPE_EVERY == 0 {
        if let Some(d) = fm.core().desired(t) {
            let points = truth.positions(plant);
            let far = points.iter().zip(&d.x).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
            let lowest = points.iter().map(|v| v.z).fold(f64::INFINITY, f64::min) - ground;
            record.worst_point_error = max(record.worst_point_error, far);
            record.lowest_point = Some(record.lowest_point.map_or(lowest, |l| l.min(lowest)));
            record.clearance_margin = record.lowest_point.map(|l| l - clearance);
        }
    }
    for m in fm.last_setpoints() {
        if let mavlink::dialects::common::MavMessage::SET_ATTITUDE_TARGET(s) = m {
            record.peak_thrust = max(record.peak_thrust, f64::from(s.thrust));
        }
    }
    let slot = (tau / ENVELOPE_STEP).floor() as usize;
    if record.x0_error.len() <= slot {
        record.x0_error.resize(slot + 1, None);
    }
    let e = &mut record.x0_error[slot];
    *e = Some(e.map_or(e0, |s| s.max(e0)));
    e0
}

fn scale_noise(n: &crate::estimate::SensorNoise, k: f64) -> crate::estimate::SensorNoise {
    crate::estimate::SensorNoise {
        position: n.position * k,
        velocity: n.velocity * k,
        attitude: n.attitude * k,
        body_rates: n.body_rates * k,
        specific_force: n.specific_force * k,
        marker: n.marker * k,
        load_cell: n.load_cell * k,
    }
}
