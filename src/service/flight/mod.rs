//! The team's flight manager: the one owner of the fleet's state on the ground. It runs the
//! team's mode (idle, taking off, flying on the LQR, holding or landing on the autopilots'
//! own modes, emergency-stopped), the missions, and the safety responses, and says what to
//! send each vehicle. Pure: time is an argument, messages go in and out; `serve` carries
//! them over UDP and the API's commands in.
//!
//! Safety responses (issue 7): a vehicle's link lost → every vehicle asked to hold on its
//! own (AUTO.LOITER; the silent one's offboard-loss failsafe holds it too), then all land if
//! the link is not back within `land_after_link_loss`; the estimate out of the geofence,
//! tilted past the limit, vehicles too close, or the thrust saturated → team hold; the
//! estimator diverging → the filter restarts from the quasi-static estimate and the team
//! holds its formation on the LQR (the mission paused), and after three divergences within
//! 10 s every vehicle holds on its own; commands not finite for
//! [`NONFINITE_HOLD`] ticks → team hold; emergency stop → every vehicle force-disarmed.

mod identify;
mod missions;
mod monitor;
mod state;
mod vehicle;

use mavlink::dialects::common::{COMMAND_LONG_DATA, MavCmd, MavMessage};
use serde::Serialize;

pub use missions::{CommandError, MissionRecord, MissionState, TeamCommand};
pub use monitor::{Breach, LOOP_STALL};
use state::{Flight, TeamState};
pub use vehicle::Vehicle;

use super::core::{ControlCore, CoreError};
use super::session::Session;
use crate::flatness::{Equilibrium, FlatTrajectory, Signal, VectorSignal};
use crate::link::codec::Telemetry;
use crate::link::health::HealthReport;
use crate::link::profile::Profile;
use crate::safety::Limits;

/// Consecutive ticks with non-finite commands before the team is put on hold.
pub const NONFINITE_HOLD: usize = 10;
/// A take-off has reached its height when every vehicle is within this of it \[m\].
pub const TAKEOFF_REACHED: f64 = 0.15;
/// After reaching the height, the hose is left this long to hang still before the LQR
/// takes the team \[s\].
pub const TAKEOFF_SETTLE: f64 = 5.0;
/// A take-off whose estimate has not settled this long after reaching its height ends in a
/// team hold \[s\].
pub const TAKEOFF_TIMEOUT: f64 = 30.0;
/// A take-off's estimate converges this long on the dense filter \[s\]; after it, a long
/// hose's goes on with the two-rate one until the team flies
/// ([`ControlCore::estimate_with`]). The two-rate filter holds a converged estimate but does
/// not converge one from the hanging shape: its jobs' linearisations are frozen over their
/// periods, right once corrections are small. Started after 1 s of dense updates the 30 m
/// hose's estimate reset 23 times in 30 s; after 3 s, none (`skyhose rehearse`, seed 1).
pub const TAKEOFF_CONVERGE: f64 = 3.0;
/// Telemetry kept for the estimate while it is not advanced \[s\].
pub const TELEMETRY_KEPT: f64 = 1.0;
/// Between repeated arm, take-off, hold, land or disarm requests not yet shown by the
/// vehicle's heartbeat \[s\].
pub const REQUEST_RETRY: f64 = 1.0;

/// Something the flight manager did or saw (the journal and the status carry it).
#[derive(Debug, Clone, PartialEq)]
pub struct FlightEvent {
    /// Ground time \[s\].
    pub t: f64,
    /// The vehicle concerned, if one.
    pub vehicle: Option<usize>,
    /// What: `team_mode`, `mission`, `safety`, `takeoff`, `rebooted`, ...
    pub event: &'static str,
    /// Details for a person.
    pub detail: String,
}

/// The team's mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum TeamMode {
    /// Not commanding: the vehicles on the ground, or on their own.
    Idle,
    /// Arming and climbing vertically under the vehicles' own position hold.
    TakingOff,
    /// On the LQR (OFFBOARD): the mission's trajectory or a held formation.
    Flying,
    /// Every vehicle holding on its own (AUTO.LOITER).
    Holding,
    /// Every vehicle landing on its own (AUTO.LAND).
    Landing,
    /// Every vehicle force-disarmed.
    Estopped,
}

/// The flight manager.
pub struct FlightManager {
    core: ControlCore,
    /// The team, one record per vehicle.
    vehicles: Vec<Vehicle>,
    limits: Limits,
    shape: Equilibrium,
    /// The team's state, the mission flown inside it.
    state: TeamState,
    mode_since: f64,
    reason: String,
    missions: Vec<MissionRecord>,
    /// Bumped at every change to `missions` (see `missions_version`).
    missions_version: u64,
    events: Vec<FlightEvent>,
    nonfinite: usize,
    withheld: usize,
    resets_seen: usize,
    breach: Option<Breach>,
    /// The last setpoints sent (for the thrust monitor).
    last_setpoints: Vec<MavMessage>,
    /// Since when a commanded thrust has been near the maximum.
    saturated_since: Option<f64>,
    /// Commands queued by [`Self::command`] for the next tick.
    outbox: Vec<(usize, MavMessage)>,
    /// When the estimate was last started over.
    estimate_since: f64,
    /// When the recent divergences happened.
    divergences: Vec<f64>,
    /// A tick's work past this holds the team \[s\] ([`monitor::LOOP_STALL`]).
    loop_stall: f64,
    /// The identification of the attitude loops before the first mission.
    identify: identify::IdentifyGate,
}

impl FlightManager {
    /// The same manager with a tick's work past `bound` seconds a loop stall
    /// ([`FlightManager::watch_loop`]; a bound that is not positive keeps the default).
    pub fn with_loop_stall(mut self, bound: f64) -> Self {
        if bound > 0.0 {
            self.loop_stall = bound;
        }
        self
    }

    /// The same manager before it has flown, vehicle j speaking `profiles[j]` (a mixed
    /// team; vehicles beyond the list keep theirs).
    pub fn with_profiles(mut self, profiles: &[Profile]) -> Self {
        for (v, &p) in self.vehicles.iter_mut().zip(profiles) {
            if v.session.profile() != p {
                *v = Vehicle::new(v.sysid, p);
            }
        }
        self
    }

    /// A manager for the scenario's team (`core`), vehicles `sysids` of autopilot
    /// `profile`, the formation `shape`, within `limits`. `engage`: take the team on the LQR
    /// at once, holding the scenario's formation (vehicles already flying).
    pub fn new(
        core: ControlCore,
        sysids: Vec<u8>,
        profile: Profile,
        shape: Equilibrium,
        limits: Limits,
        engage: bool,
    ) -> Self {
        Self {
            core,
            vehicles: sysids.iter().map(|&s| Vehicle::new(s, profile)).collect(),
            limits,
            shape,
            state: if engage { TeamState::Flying(Flight::default()) } else { TeamState::Idle },
            mode_since: 0.0,
            reason: if engage { "engaged at start".into() } else { String::new() },
            missions: Vec::new(),
            missions_version: 0,
            events: Vec::new(),
            nonfinite: 0,
            withheld: 0,
            resets_seen: 0,
            breach: None,
            last_setpoints: Vec::new(),
            saturated_since: None,
            outbox: Vec::new(),
            estimate_since: 0.0,
            divergences: Vec::new(),
            loop_stall: monitor::LOOP_STALL,
            identify: Default::default(),
        }
    }

    /// The same manager before it has flown, an engaged start (vehicles already flying)
    /// taken over as a take-off is: the vehicles hold on their own while the estimate
    /// settles ([`TAKEOFF_SETTLE`]), then the LQR takes the team where it is, holding the
    /// formation at the estimated x_0 (not the scenario's setpoint: no transient through the
    /// scenario's perturbation). A manager that does not start engaged is unchanged.
    pub fn settling_first(mut self) -> Self {
        if let TeamState::Flying(Flight { mission: None, .. }) = self.state {
            self.state = TeamState::TakingOff(state::Takeoff::in_air(), None);
            self.reason = "engaged at start: holding on the vehicles' own while the estimate settles".into();
        }
        self
    }

    /// A message from vehicle `j` (and its decoding) heard at ground time `t`.
    pub fn heard(&mut self, j: usize, t: f64, msg: &MavMessage, telemetry: &Telemetry) {
        let Some(s) = self.vehicles.get_mut(j).map(|v| &mut v.session) else { return };
        s.heard(t, msg, telemetry);
        match msg {
            MavMessage::GLOBAL_POSITION_INT(g) => {
                self.vehicles[j].home_amsl = Some(f64::from(g.alt) * 1e-3 - f64::from(g.relative_alt) * 1e-3);
            }
            MavMessage::SYS_STATUS(s) if s.battery_remaining >= 0 => {
                self.vehicles[j].battery = Some(f64::from(s.battery_remaining) / 100.0);
            }
            _ => {}
        }
        self.core.ingest(j, telemetry, t);
        self.seed_hover_thrust(t, j);
        let reboots = self.core.clock(j).map_or(0, |c| c.reboots());
        if reboots > self.vehicles[j].reboots {
            self.vehicles[j].reboots = reboots;
            self.event(
                t,
                Some(j),
                "rebooted",
                "its boot clock restarted: clock mapping and measurements start over".into(),
            );
        }
    }

    /// Once vehicle `j`'s hover thrust is read: its thrust map is fitted to it (a thrust
    /// curve the autopilot does not model is then known before the first setpoint's answer
    /// is).
    fn seed_hover_thrust(&mut self, t: f64, j: usize) {
        let v = &mut self.vehicles[j];
        let Some(u) = v.session.hover_thrust().filter(|_| !v.hover_seeded) else { return };
        v.hover_seeded = true;
        let name = v.session.profile().hover_thrust_param();
        let what = match self.core.fit_hover_thrust(j, u) {
            Ok(b) => format!("{name} = {u:.3}: thrust map (1 − b) u + b u² with b = {b:.3}"),
            Err(e) => format!("{name} = {u:.3} not used: {e}"),
        };
        self.event(t, Some(j), "hover_thrust", what);
    }

    /// Everything to send at ground time `t` (vehicle index, message), given each link's
    /// health: setpoints, commands, heartbeats, TIMESYNC.
    pub fn tick(&mut self, t: f64, health: &[HealthReport]) -> Vec<(usize, MavMessage)> {
        let mut out = self.core.timesync_requests(t, &self.sysids());
        out.append(&mut self.outbox);
        self.watch_links(t, health);
        self.watch_disarms(t);
        self.watch_settings(t);
        self.last_setpoints.clear();
        match self.state.mode() {
            TeamMode::TakingOff => self.takeoff_tick(t, &mut out),
            TeamMode::Flying => self.fly_tick(t, &mut out),
            TeamMode::Holding => {
                self.repeat(
                    t,
                    &mut out,
                    |s| s.hold_accepted() || s.mode_name().as_deref() == Some(s.profile().hold_name()),
                    |s, t| s.request_hold(t),
                );
                let lost = self.vehicles.iter().any(|v| v.lost);
                if let TeamState::Holding { lands_at: Some(at) } = self.state
                    && lost
                    && t > at
                {
                    self.begin_landing(t, &format!("link not back within {} s", self.limits.land_after_link_loss));
                }
            }
            TeamMode::Landing => {
                self.repeat(
                    t,
                    &mut out,
                    |s| {
                        s.armed() == Some(false)
                            || s.hold_accepted()
                            || s.mode_name().as_deref() == Some(s.profile().land_name())
                    },
                    |s, t| s.request_land(t),
                );
                if self.sessions().all(|s| s.armed() == Some(false)) {
                    self.finish_mission(t, MissionState::Completed, "landed");
                    self.set_state(t, TeamState::Idle, "landed: every vehicle disarmed");
                }
            }
            TeamMode::Estopped => {
                self.repeat(
                    t,
                    &mut out,
                    |s| s.armed() == Some(false),
                    |s, t| {
                        let kill = COMMAND_LONG_DATA {
                            command: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                            param1: 0.0,
                            param2: 21196.0,
                            ..Default::default()
                        };
                        s.send_command(t, kill)
                    },
                );
            }
            TeamMode::Idle => {}
        }
        if self.state.mode() != TeamMode::Flying {
            for v in &mut self.vehicles {
                v.session.stopped_streaming();
            }
        }
        // Nothing advances the estimate on the ground or with the vehicles on their own: keep
        // its buffers to the last second (they grew without bound: 20 kB/s, found by heaptrack).
        if !self.state.estimating() {
            self.core.discard_telemetry_before(t - TELEMETRY_KEPT);
        }
        for (j, v) in self.vehicles.iter_mut().enumerate() {
            out.extend(v.session.outgoing(t).into_iter().map(|m| (j, m)));
        }
        out
    }

    /// A team in the air, or taking off, whose vehicle turns out unsafe to fly (its
    /// settings read and refused, or never answered) is put on hold with the reason.
    fn watch_settings(&mut self, t: f64) {
        if !matches!(self.state.mode(), TeamMode::Flying | TeamMode::TakingOff) {
            return;
        }
        let refused = self.vehicles.iter().enumerate().find_map(|(j, v)| match v.session.settings(t) {
            super::session::Settings::Unsafe(e) => Some(format!("vehicle {j} (sysid {}): {e}", v.sysid)),
            super::session::Settings::Unanswered { param } => {
                Some(format!("vehicle {j} (sysid {}): {param} not answered", v.sysid))
            }
            _ => None,
        });
        if let Some(why) = refused {
            self.team_hold(t, &format!("unsafe vehicle settings: {why}"));
        }
    }

    /// Sends `request` to each vehicle not yet `done`, at most every [`REQUEST_RETRY`].
    fn repeat(
        &mut self,
        t: f64,
        out: &mut Vec<(usize, MavMessage)>,
        done: impl Fn(&Session) -> bool,
        request: impl Fn(&mut Session, f64) -> MavMessage,
    ) {
        for (j, v) in self.vehicles.iter_mut().enumerate() {
            if done(&v.session) || v.last_request.is_some_and(|l| t - l < REQUEST_RETRY) {
                continue;
            }
            v.last_request = Some(t);
            out.push((j, request(&mut v.session, t)));
        }
    }

    fn takeoff_tick(&mut self, t: f64, out: &mut Vec<(usize, MavMessage)>) {
        let TeamState::TakingOff(mut to, _) = self.state else { return };
        for (j, v) in self.vehicles.iter_mut().enumerate().filter(|_| !to.in_air) {
            let s = &mut v.session;
            if v.last_request.is_some_and(|l| t - l < REQUEST_RETRY) {
                continue;
            }
            let below = self.core.measured_positions()[j].is_none_or(|(_, x)| x.z < to.z - TAKEOFF_REACHED);
            if s.armed() != Some(true) {
                v.last_request = Some(t);
                let arm = COMMAND_LONG_DATA {
                    command: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                    param1: 1.0,
                    ..Default::default()
                };
                out.push((j, s.send_command(t, arm)));
            } else if below
                && s.mode_name().as_deref() != Some("AUTO.TAKEOFF")
                && !s.pending(MavCmd::MAV_CMD_NAV_TAKEOFF)
            {
                if let Some(home) = v.home_amsl {
                    v.last_request = Some(t);
                    let cmd = COMMAND_LONG_DATA {
                        command: MavCmd::MAV_CMD_NAV_TAKEOFF,
                        param4: f32::NAN,
                        param7: (home + to.z) as f32,
                        ..Default::default()
                    };
                    out.push((j, s.send_command(t, cmd)));
                }
            }
        }
        // Reached: every vehicle within TAKEOFF_REACHED of the height; left: one beyond twice that.
        let off = |k: f64| {
            self.core
                .measured_positions()
                .iter()
                .any(|m| m.is_none_or(|(_, x)| (x.z - to.z).abs() >= k * TAKEOFF_REACHED))
        };
        let heard = self.core.measured_positions().iter().all(Option::is_some);
        let (reached, left) = if to.in_air { (heard, false) } else { (!off(1.0), off(2.0)) };
        if left {
            to.reached_since = None;
        } else if reached && to.reached_since.is_none() {
            to.reached_since = Some(t);
            let what = if to.in_air {
                "every vehicle heard in the air, holding on its own".to_string()
            } else {
                format!("every vehicle within {TAKEOFF_REACHED} m of {:.2} m", to.z)
            };
            self.event(t, None, "takeoff", what);
        }
        if let TeamState::TakingOff(now, _) = &mut self.state {
            *now = to;
        }
        let Some(reached) = to.reached_since else { return };
        if !to.estimating {
            // The hose hangs free: start the estimate over from the hanging shape the
            // vehicles' positions imply, and let it follow the (still swinging) hose while
            // the vehicles hold on their own.
            let Some(x) = self.core.quasi_static_from_measured() else {
                self.team_hold(t, "take-off: no hanging shape fits the vehicles' positions");
                return;
            };
            self.core.estimate_with(false);
            self.core.reset_estimate(t, x);
            self.estimate_since = t;
            self.resets_seen = 0;
            if let TeamState::TakingOff(now, _) = &mut self.state {
                now.estimating = true;
            }
            return;
        }
        // Converged, a long hose's estimate goes on with the two-rate filter (a reset
        // starts it over on the dense one).
        self.core.estimate_with(t - self.estimate_since >= TAKEOFF_CONVERGE);
        self.core.update_estimate(t);
        let resets = self.core.filter().health(t).resets;
        if resets > self.resets_seen {
            // Settling starts over with every filter reset.
            self.resets_seen = resets;
            self.estimate_since = t;
        }
        let settled = t - reached >= TAKEOFF_SETTLE && t - self.estimate_since >= TAKEOFF_SETTLE;
        if settled {
            let x0 = self.core.filter().belief().x.x0;
            let hold = self.state.mission().map_or(x0, |a| a.plan.start);
            self.core.set_reference(self.hold_trajectory(hold), 0.0);
            self.core.estimate_with(true);
            if self.core.filter().two_rate() {
                let lane = "the two-rate filter from now on (its covariance beside the loop)";
                self.event(t, None, "estimate", format!("{} links: {lane}", self.core.system().n()));
            }
            let why = if to.in_air {
                "take-over in the air: the estimate has settled on the vehicles' own hold"
            } else {
                "take-off complete: the hose hangs free and the estimate has settled"
            };
            self.engage(t, why);
        } else if t - reached > TAKEOFF_TIMEOUT {
            self.team_hold(t, &format!("take-off: the hose estimate did not settle within {TAKEOFF_TIMEOUT} s"));
        }
    }

    fn fly_tick(&mut self, t: f64, out: &mut Vec<(usize, MavMessage)>) {
        match self.core.tick(t, &self.sysids()) {
            Ok(setpoints) => {
                self.nonfinite = 0;
                for (j, sp) in setpoints.iter().enumerate() {
                    self.vehicles[j].session.streaming(t);
                    out.push((j, sp.clone()));
                }
                self.last_setpoints = setpoints;
            }
            Err(CoreError::NonFinite(_)) => {
                self.withheld += 1;
                self.nonfinite += 1;
                if self.nonfinite >= NONFINITE_HOLD {
                    self.team_hold(t, &format!("commands not finite for {NONFINITE_HOLD} ticks"));
                }
                return;
            }
            Err(e) => {
                self.team_hold(t, &format!("control: {e}"));
                return;
            }
        }
        self.monitor(t);
        let all_offboard = self.sessions().all(|s| s.offboard_at().is_some());
        let TeamState::Flying(flight) = &mut self.state else { return };
        if all_offboard && !flight.all_offboard {
            // The hand-over (own hold → OFFBOARD) jolts the filter: not a divergence.
            self.estimate_since = t;
        }
        flight.all_offboard = all_offboard;
        let Some(a) = &flight.mission else { return };
        if a.origin.is_none() && all_offboard {
            let id = a.id;
            if !self.identification_gate(t, out) {
                return;
            }
            let TeamState::Flying(flight) = &mut self.state else { return };
            let Some(a) = &mut flight.mission else { return };
            a.origin = Some(t);
            self.core.set_reference(a.plan.trajectory.clone(), t);
            self.event(t, None, "mission", format!("mission {id}: every vehicle in OFFBOARD, τ = 0"));
        }
        let Some(a) = self.state.mission() else { return };
        let (Some(origin), None) = (a.origin, a.paused) else { return };
        let tau = t - origin;
        let step = a.plan.segment_at(tau).map(|s| s.step);
        let (id, duration, land) = (a.id, a.plan.duration, a.plan.land);
        if let Some(r) = self.record_mut(id) {
            r.step = step;
            r.progress = tau.min(duration);
        }
        if tau >= duration {
            if land {
                self.begin_landing(t, "mission: last step, land");
            } else {
                self.finish_mission(t, MissionState::Completed, "every step flown; holding the last formation");
            }
        }
    }

    /// The scenario's formation shape with x_0 held at `x0`.
    fn hold_trajectory(&self, x0: nalgebra::Vector3<f64>) -> FlatTrajectory {
        let mut tr = FlatTrajectory::hold(self.core.system(), &self.shape);
        tr.x0 = VectorSignal([Signal::Constant(x0.x), Signal::Constant(x0.y), Signal::Constant(x0.z)]);
        tr
    }

    /// The LQR takes the team; a mission under way (its take-off done) goes on in flight.
    fn engage(&mut self, t: f64, why: &str) {
        for v in &mut self.vehicles {
            v.session.engage();
        }
        let mission = self.state.take_mission();
        self.set_state(t, TeamState::Flying(Flight { mission, ..Flight::default() }), why);
    }

    /// Every vehicle holds on its own; a running mission is aborted.
    pub(crate) fn team_hold(&mut self, t: f64, why: &str) {
        if matches!(self.state.mode(), TeamMode::Holding | TeamMode::Landing | TeamMode::Estopped) {
            return;
        }
        self.finish_mission(t, MissionState::Aborted, why);
        self.vehicles.iter_mut().for_each(|v| v.last_request = None);
        self.set_state(t, TeamState::Holding { lands_at: None }, why);
    }

    /// Every vehicle lands on its own; a mission whose last step this is stays with it.
    fn begin_landing(&mut self, t: f64, why: &str) {
        if matches!(self.state.mode(), TeamMode::Landing | TeamMode::Estopped) {
            return;
        }
        self.vehicles.iter_mut().for_each(|v| v.last_request = None);
        let mission = self.state.take_mission();
        self.set_state(t, TeamState::Landing(mission), why);
    }

    fn set_state(&mut self, t: f64, state: TeamState, why: &str) {
        let mode = state.mode();
        if mode != self.state.mode() {
            tracing::info!(t, ?mode, "team: {why}");
            self.event(t, None, "team_mode", format!("{mode:?}: {why}"));
        }
        self.state = state;
        self.mode_since = t;
        self.reason = why.to_string();
    }

    fn event(&mut self, t: f64, vehicle: Option<usize>, event: &'static str, detail: String) {
        self.events.push(FlightEvent { t, vehicle, event, detail });
    }

    /// The events since the last call (for the journal).
    pub fn take_events(&mut self) -> Vec<FlightEvent> {
        std::mem::take(&mut self.events)
    }

    /// The team's mode, since when, and why.
    pub fn mode(&self) -> (TeamMode, f64, &str) {
        (self.state.mode(), self.mode_since, &self.reason)
    }

    /// The control core.
    pub fn core(&self) -> &ControlCore {
        &self.core
    }

    /// The team's vehicles.
    pub fn vehicles(&self) -> &[Vehicle] {
        &self.vehicles
    }

    /// The sessions with the vehicles, in order.
    pub fn sessions(&self) -> impl ExactSizeIterator<Item = &Session> + Clone {
        self.vehicles.iter().map(|v| &v.session)
    }

    /// The team's vehicles, to change (the end-of-run hold).
    pub fn vehicles_mut(&mut self) -> &mut [Vehicle] {
        &mut self.vehicles
    }

    /// The vehicles' system ids, in order.
    pub fn sysids(&self) -> Vec<u8> {
        self.vehicles.iter().map(|v| v.sysid).collect()
    }

    /// Ticks whose commands were withheld (not finite).
    pub fn withheld(&self) -> usize {
        self.withheld
    }

    /// The setpoints sent at the last tick (none unless the team flies on the LQR).
    pub fn last_setpoints(&self) -> &[MavMessage] {
        &self.last_setpoints
    }

    /// The last safety breach, if any.
    pub fn breach(&self) -> Option<&Breach> {
        self.breach.as_ref()
    }

    /// The limits.
    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    /// Why the team may not be armed or flown at `t`: the first vehicle whose safety
    /// settings are unread, unanswered or unsafe, named with the parameter and its value.
    pub fn settings_refusal(&self, t: f64) -> Option<CommandError> {
        self.vehicles.iter().enumerate().find_map(|(j, v)| {
            v.session.refusal(t).map(|why| CommandError::Conflict(format!("vehicle {j} (sysid {}): {why}", v.sysid)))
        })
    }
}
