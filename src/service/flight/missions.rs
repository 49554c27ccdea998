//! Missions and commands on the flight manager: the mission store (validate, create, start,
//! pause, resume, abort, list, get) and the team commands (arm, take-off, land, hold,
//! emergency stop). Every refusal says why.

use mavlink::dialects::common::{COMMAND_LONG_DATA, MavCmd};
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

use super::state::{Active, Takeoff, TeamState};
use super::{FlightManager, TeamMode};
use crate::mission::{Assessment, Mission, MissionError, Plan, PlanRequest, Planned, Step, formation_x0};

/// A mission's state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum MissionState {
    /// Validated and stored, not started.
    Validated,
    /// Being flown (take-off included).
    Running,
    /// Paused: the team holds its formation on the LQR.
    Paused,
    /// Every step flown.
    Completed,
    /// Stopped before its end (by a user, or a safety response).
    Aborted,
    /// Could not start (its validation failed at start).
    Failed,
}

/// A stored mission.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct MissionRecord {
    /// Its id.
    pub id: u32,
    /// What was asked.
    pub mission: Mission,
    /// Its state.
    pub state: MissionState,
    /// Why it is in that state (aborted, failed, paused), for a person.
    pub reason: Option<String>,
    /// Validation's findings when it was created (or started).
    pub assessment: Assessment,
    /// Ground times \[s\].
    pub created: f64,
    /// When started.
    pub started: Option<f64>,
    /// When it ended.
    pub ended: Option<f64>,
    /// The step flown now.
    pub step: Option<usize>,
    /// Mission time flown (τ) \[s\].
    pub progress: f64,
    /// Mission time of its flown steps \[s\].
    pub duration: f64,
}

/// A command to the team (from the API).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(tag = "command", rename_all = "snake_case")]
pub enum TeamCommand {
    /// Arm every vehicle (on the ground).
    Arm,
    /// Take off to a hanging formation at `height` and hold it on the LQR.
    Takeoff {
        /// Vehicles' height above the ground \[m\].
        height: f64,
    },
    /// Land every vehicle (the autopilots' land mode).
    Land,
    /// Hold: on the LQR where the team is when flying (a mission is paused), else every
    /// vehicle on its own.
    Hold,
    /// Emergency stop: every vehicle force-disarmed (it falls).
    Estop,
    /// Validate a mission without storing it.
    Validate(Mission),
    /// Validate and store a mission.
    Create(Mission),
    /// Start a stored mission.
    Start(u32),
    /// Pause the running mission.
    Pause(u32),
    /// Resume a paused mission.
    Resume(u32),
    /// Abort a mission.
    Abort(u32),
    /// Every stored mission.
    List,
    /// One stored mission.
    Get(u32),
}

/// Why a command was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CommandError {
    /// The mission cannot be flown.
    #[error("{0}")]
    Invalid(MissionError),
    /// No such mission.
    #[error("no mission {0}")]
    NotFound(u32),
    /// Not possible in the team's current state.
    #[error("{0}")]
    Conflict(String),
    /// A parameter is out of range.
    #[error("{field} = {value}: {reason}")]
    Parameter {
        /// Which.
        field: &'static str,
        /// Its value.
        value: String,
        /// Why.
        reason: &'static str,
    },
}

impl FlightManager {
    /// Runs a command at ground time `t`; the answer is a JSON document.
    pub fn command(&mut self, t: f64, c: TeamCommand) -> Result<Value, CommandError> {
        let planned = self.planning(&c, t).map(|r| r.plan());
        self.command_planned(t, c, planned)
    }

    /// What planning the command needs (validate, create and start plan a mission), taken
    /// from the team now: [`PlanRequest::plan`] may then run elsewhere, its result handed to
    /// [`FlightManager::command_planned`].
    pub fn planning(&self, c: &TeamCommand, t: f64) -> Option<PlanRequest> {
        match c {
            TeamCommand::Validate(m) | TeamCommand::Create(m) => Some(self.plan_request(m, t)),
            TeamCommand::Start(id) => {
                let r = self
                    .record(*id)
                    .filter(|r| r.state == MissionState::Validated && self.state.mission().is_none())?;
                Some(self.plan_request(&r.mission, t))
            }
            _ => None,
        }
    }

    /// Runs a command at ground time `t` with its planning done (`planned`, from the request
    /// [`FlightManager::planning`] gave; None: planned here if it needs it).
    pub fn command_planned(&mut self, t: f64, c: TeamCommand, planned: Option<Planned>) -> Result<Value, CommandError> {
        let conflict = |m: String| Err(CommandError::Conflict(m));
        let mut planned = planned;
        let mut plan_of = |fm: &Self, m: &Mission| planned.take().unwrap_or_else(|| fm.plan_for(m, t));
        match c {
            TeamCommand::Validate(m) => {
                let (_, a) = plan_of(self, &m).map_err(CommandError::Invalid)?;
                Ok(json!({ "valid": true, "assessment": a }))
            }
            TeamCommand::Create(m) => {
                let (plan, assessment) = plan_of(self, &m).map_err(CommandError::Invalid)?;
                let id = self.missions.last().map_or(1, |r| r.id + 1);
                let r = MissionRecord {
                    id,
                    mission: m,
                    state: MissionState::Validated,
                    reason: None,
                    assessment,
                    created: t,
                    started: None,
                    ended: None,
                    step: None,
                    progress: 0.0,
                    duration: plan.duration,
                };
                self.missions.push(r);
                self.missions_version += 1;
                self.event(t, None, "mission", format!("mission {id} created"));
                Ok(json!(self.record(id)))
            }
            TeamCommand::List => Ok(json!(self.missions)),
            TeamCommand::Get(id) => self.record(id).map(|r| json!(r)).ok_or(CommandError::NotFound(id)),
            TeamCommand::Start(id) => self.start(t, id, planned),
            TeamCommand::Pause(id) => {
                self.running(id)?;
                if !self.pause_active(t, Some("paused by the operator")) {
                    return conflict(format!(
                        "mission {id} cannot pause now (take-off or landing under way, or already paused)"
                    ));
                }
                Ok(json!(self.record(id)))
            }
            TeamCommand::Resume(id) => {
                self.running(id)?;
                let mode = self.state.mode();
                let Some(a) = self.state.mission_mut() else { return Err(CommandError::NotFound(id)) };
                let Some(tau) = a.paused.take() else { return conflict(format!("mission {id} is not paused")) };
                if mode != TeamMode::Flying {
                    a.paused = Some(tau);
                    return conflict(format!("the team is {mode:?}, not flying"));
                }
                a.origin = Some(t - tau);
                let tr = a.plan.trajectory.clone();
                self.core.set_reference(tr, t - tau);
                self.set_record(id, MissionState::Running, None);
                self.event(t, None, "mission", format!("mission {id} resumed at τ = {tau:.2} s"));
                Ok(json!(self.record(id)))
            }
            TeamCommand::Abort(id) => {
                if self.record(id).is_none() {
                    return Err(CommandError::NotFound(id));
                }
                if self.state.mission().is_none_or(|a| a.id != id) {
                    return conflict(format!("mission {id} is not running"));
                }
                match self.state.mode() {
                    TeamMode::Flying => {
                        self.freeze(t);
                        self.finish_mission(t, MissionState::Aborted, "aborted by the operator; holding the formation");
                    }
                    TeamMode::TakingOff => self.team_hold(t, "aborted by the operator during take-off"),
                    _ => self.finish_mission(t, MissionState::Aborted, "aborted by the operator"),
                }
                Ok(json!(self.record(id)))
            }
            TeamCommand::Arm => {
                if self.state.mode() != TeamMode::Idle {
                    return conflict(format!("the team is {:?}: arm only when idle", self.state.mode()));
                }
                self.settings_refusal(t).map_or(Ok(()), Err)?;
                for j in 0..self.vehicles.len() {
                    let arm = COMMAND_LONG_DATA {
                        command: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                        param1: 1.0,
                        ..Default::default()
                    };
                    let m = self.vehicles[j].session.send_command(t, arm);
                    self.outbox.push((j, m));
                }
                Ok(json!({ "accepted": true }))
            }
            TeamCommand::Takeoff { height } => {
                if !(height.is_finite() && height > 0.0 && height <= 100.0) {
                    return Err(CommandError::Parameter {
                        field: "height",
                        value: height.to_string(),
                        reason: "must be within (0, 100] m",
                    });
                }
                let m = Mission { name: Some("take-off".into()), steps: vec![Step::Takeoff { height }] };
                self.plan_for(&m, t).map_err(CommandError::Invalid)?;
                self.begin_takeoff(t, height)?;
                Ok(json!({ "accepted": true }))
            }
            TeamCommand::Land => {
                if self.state.mode() == TeamMode::Idle && self.sessions().all(|s| s.armed() != Some(true)) {
                    return conflict("every vehicle is already disarmed".into());
                }
                self.finish_mission(t, MissionState::Aborted, "land commanded by the operator");
                self.begin_landing(t, "land commanded by the operator");
                Ok(json!({ "accepted": true }))
            }
            TeamCommand::Hold => {
                match self.state.mode() {
                    TeamMode::Flying => {
                        if !self.pause_active(t, Some("hold commanded by the operator")) {
                            self.freeze(t);
                        }
                    }
                    TeamMode::Estopped => return conflict("the team is emergency-stopped".into()),
                    _ => self.team_hold(t, "hold commanded by the operator"),
                }
                Ok(json!({ "accepted": true }))
            }
            TeamCommand::Estop => {
                self.finish_mission(t, MissionState::Aborted, "emergency stop");
                self.vehicles.iter_mut().for_each(|v| v.last_request = None);
                self.set_state(t, TeamState::Estopped, "emergency stop commanded");
                Ok(json!({ "accepted": true }))
            }
        }
    }

    fn start(&mut self, t: f64, id: u32, planned: Option<Planned>) -> Result<Value, CommandError> {
        let Some(r) = self.record(id) else { return Err(CommandError::NotFound(id)) };
        if r.state != MissionState::Validated {
            return Err(CommandError::Conflict(format!(
                "mission {id} is {:?}: only a validated mission starts",
                r.state
            )));
        }
        if let Some(a) = self.state.mission() {
            return Err(CommandError::Conflict(format!("mission {} is running", a.id)));
        }
        let m = r.mission.clone();
        let (plan, assessment) = match planned.unwrap_or_else(|| self.plan_for(&m, t)) {
            Ok(p) => p,
            Err(e) => {
                self.set_record(id, MissionState::Failed, Some(e.to_string()));
                return Err(CommandError::Invalid(e));
            }
        };
        match (plan.takeoff, self.state.mode()) {
            (Some(h), _) => self.begin_takeoff(t, h)?,
            (None, TeamMode::Flying) => {}
            (None, TeamMode::Holding) if self.sessions().all(|s| s.armed() == Some(true)) => {
                self.core.set_reference(self.hold_trajectory(plan.start), 0.0);
                self.engage(t, "mission start: the LQR takes the holding team");
            }
            (None, mode) => {
                return Err(CommandError::Conflict(format!(
                    "the team is {mode:?}: a mission without take-off starts from flight"
                )));
            }
        }
        // From flight the plan starts where the team is; τ = 0 at the next tick.
        let origin = if plan.takeoff.is_none()
            && self.state.mode() == TeamMode::Flying
            && self.sessions().all(|s| s.offboard_at().is_some())
            && !self.identification_pending()
        {
            self.core.set_reference(plan.trajectory.clone(), t);
            Some(t)
        } else {
            None
        };
        if let Err(mode) = self.state.fly_mission(Active { id, plan, origin, paused: None }) {
            // Not reached: the match above left the team taking off or flying.
            return Err(CommandError::Conflict(format!("the team is {mode:?}: mission {id} cannot be flown")));
        }
        if let Some(r) = self.record_mut(id) {
            r.state = MissionState::Running;
            r.started = Some(t);
            r.assessment = assessment;
        }
        self.event(t, None, "mission", format!("mission {id} started"));
        Ok(json!(self.record(id)))
    }

    fn begin_takeoff(&mut self, t: f64, height: f64) -> Result<(), CommandError> {
        if self.state.mode() != TeamMode::Idle || self.sessions().any(|s| s.armed() == Some(true)) {
            return Err(CommandError::Conflict(format!(
                "the team is {:?}: take-off starts idle, on the ground, disarmed",
                self.state.mode()
            )));
        }
        self.settings_refusal(t).map_or(Ok(()), Err)?;
        if let Some(j) = self.vehicles.iter().position(|v| v.home_amsl.is_none()) {
            return Err(CommandError::Conflict(format!(
                "vehicle {j}: no GLOBAL_POSITION_INT yet, its home altitude is unknown"
            )));
        }
        self.vehicles.iter_mut().for_each(|v| v.last_request = None);
        let takeoff = Takeoff::to(self.limits.ground + height);
        self.set_state(t, TeamState::TakingOff(takeoff, None), &format!("take-off to {height} m"));
        Ok(())
    }

    /// Compiles and validates `m` from where the team is at `t`.
    pub fn plan_for(&self, m: &Mission, t: f64) -> Result<(Plan, Assessment), MissionError> {
        self.plan_request(m, t).plan()
    }

    /// What planning `m` at ground time `t` needs (see [`FlightManager::planning`]).
    pub fn plan_request(&self, m: &Mission, t: f64) -> PlanRequest {
        let p = self.core.system();
        let start = match m.steps.first() {
            Some(Step::Takeoff { height }) => self.takeoff_start(*height),
            _ if self.state.mode() == TeamMode::Flying => {
                Ok(self.core.desired_x0(t).unwrap_or(self.core.filter().belief().x.x0))
            }
            _ => Ok(self.core.filter().belief().x.x0),
        };
        PlanRequest {
            p: p.clone(),
            shape: self.shape.clone(),
            start,
            mission: m.clone(),
            limits: self.limits.clone(),
            max_thrust: self.core.max_thrust().to_vec(),
            battery: self.vehicles.iter().filter_map(|v| v.battery).reduce(f64::min),
        }
    }

    /// A take-off's start: the formation `height` above the ground, centred under the
    /// vehicles as last heard.
    fn takeoff_start(&self, height: f64) -> Result<nalgebra::Vector3<f64>, MissionError> {
        let p = self.core.system();
        let mut xy = [0.0, 0.0];
        for (j, pos) in self.core.measured_positions().iter().enumerate() {
            let Some((_, x)) = pos else {
                return Err(MissionError::at(0, "takeoff", "vehicles", j, "no position heard from this vehicle yet"));
            };
            xy[0] += x.x / p.n_q() as f64;
            xy[1] += x.y / p.n_q() as f64;
        }
        Ok(formation_x0(p, &self.shape, xy, self.limits.ground + height))
    }

    /// Pauses the running mission (hold on the LQR where its reference is); false when
    /// there is none to pause.
    pub(super) fn pause_active(&mut self, t: f64, why: Option<&str>) -> bool {
        let Some(a) = self.state.mission_mut() else { return false };
        let (Some(origin), None) = (a.origin, a.paused) else { return false };
        a.paused = Some(t - origin);
        let id = a.id;
        self.freeze(t);
        self.set_record(id, MissionState::Paused, why.map(str::to_string));
        self.event(t, None, "mission", format!("mission {id} paused: {}", why.unwrap_or("")));
        true
    }

    /// Holds the formation where the reference is now.
    pub(super) fn freeze(&mut self, t: f64) {
        let x0 = self.core.desired_x0(t).unwrap_or(self.core.filter().belief().x.x0);
        self.core.set_reference(self.hold_trajectory(x0), 0.0);
    }

    /// Ends the running mission in `state`.
    pub(super) fn finish_mission(&mut self, t: f64, state: MissionState, why: &str) {
        let Some(a) = self.state.take_mission() else { return };
        if let Some(r) = self.record_mut(a.id) {
            r.state = state;
            r.reason = Some(why.to_string());
            r.ended = Some(t);
        }
        self.event(t, None, "mission", format!("mission {} {state:?}: {why}", a.id));
    }

    fn running(&self, id: u32) -> Result<(), CommandError> {
        if self.record(id).is_none() {
            return Err(CommandError::NotFound(id));
        }
        match self.state.mission() {
            Some(a) if a.id == id => Ok(()),
            _ => Err(CommandError::Conflict(format!("mission {id} is not running"))),
        }
    }

    fn record(&self, id: u32) -> Option<&MissionRecord> {
        self.missions.iter().find(|r| r.id == id)
    }

    pub(super) fn record_mut(&mut self, id: u32) -> Option<&mut MissionRecord> {
        self.missions_version += 1;
        self.missions.iter_mut().find(|r| r.id == id)
    }

    fn set_record(&mut self, id: u32, state: MissionState, reason: Option<String>) {
        if let Some(r) = self.record_mut(id) {
            r.state = state;
            r.reason = reason;
        }
    }

    /// The running mission's record, if any.
    pub fn active_mission(&self) -> Option<&MissionRecord> {
        self.state.mission().and_then(|a| self.record(a.id))
    }

    /// Every stored mission.
    pub fn missions(&self) -> &[MissionRecord] {
        &self.missions
    }

    /// A count that changes whenever a stored mission may have (created, started, progressed,
    /// ended): the service republishes the store only when it moved.
    pub fn missions_version(&self) -> u64 {
        self.missions_version
    }
}
