//! One vehicle's link session, as a ground station runs it: a GCS HEARTBEAT at 1 Hz; the
//! offboard handshake through tracked commands (stream setpoints; after the pre-roll ask for
//! the setpoint-taking mode, again until the vehicle's heartbeat shows it; then arm if the
//! vehicle is disarmed), each with ACK tracking, timeouts and retries; and the vehicle's mode
//! and armed state as its heartbeats report them. Pure: time is an argument.

use mavlink::dialects::common::{COMMAND_LONG_DATA, MavCmd, MavMessage};

use crate::link::codec::Telemetry;
use crate::link::commands::{CommandOutcome, CommandTracker};
use crate::link::gcs::gcs_heartbeat;
use crate::link::params::ParamReader;
use crate::link::profile::Profile;
use crate::safety::vehicle_params::{UnsafeSetting, check, required};

/// Setpoints streamed before asking for the mode (PX4 wants ~1 s of steady stream) \[s\].
pub const PREROLL: f64 = 1.2;
/// Between repeated mode or arm requests while the heartbeat does not show them \[s\].
pub const MODE_RETRY: f64 = 0.5;
/// GCS heartbeat period \[s\].
pub const HEARTBEAT_PERIOD: f64 = 1.0;

/// One vehicle's session.
#[derive(Debug, Clone)]
pub struct Session {
    profile: Profile,
    sysid: u8,
    arm: bool,
    tracker: CommandTracker,
    last_heartbeat_sent: Option<f64>,
    /// (custom_mode, armed) from its last heartbeat.
    reported: Option<(u32, bool)>,
    streaming_since: Option<f64>,
    last_mode_request: Option<f64>,
    last_arm_request: Option<f64>,
    offboard_at: Option<f64>,
    outcomes: Vec<(f64, MavCmd, CommandOutcome)>,
    /// Since when the vehicle has been asked to hold (the session is ending).
    holding_since: Option<f64>,
    /// The settings its safe flight depends on, read once it is heard.
    params: ParamReader,
    /// Its hover thrust, read beside them (not needed to fly: no answer is no refusal).
    hover: ParamReader,
}

/// What the ground knows of a vehicle's safety settings.
#[derive(Debug, Clone, PartialEq, serde::Serialize, utoipa::ToSchema)]
#[serde(tag = "state", rename_all = "snake_case")]
pub enum Settings {
    /// Still being read.
    Reading,
    /// Read, and safe to fly.
    Safe,
    /// Read, and one would fly the team unsafely: the vehicle is not armed or commanded.
    Unsafe(UnsafeSetting),
    /// Not answered within the read timeout: the vehicle is not armed or commanded.
    Unanswered {
        /// The parameter.
        param: String,
    },
}

impl Session {
    /// The vehicle's autopilot family.
    pub fn profile(&self) -> Profile {
        self.profile
    }

    /// A session with vehicle `sysid` of autopilot `profile`; `arm`: whether the handshake
    /// arms a disarmed vehicle once it is in the setpoint-taking mode.
    pub fn new(profile: Profile, sysid: u8, arm: bool) -> Self {
        Self {
            profile,
            sysid,
            arm,
            tracker: CommandTracker::default(),
            last_heartbeat_sent: None,
            reported: None,
            streaming_since: None,
            last_mode_request: None,
            last_arm_request: None,
            offboard_at: None,
            outcomes: Vec::new(),
            holding_since: None,
            params: ParamReader::new(profile, sysid, required(profile)),
            hover: ParamReader::new(profile, sysid, vec![profile.hover_thrust_param()]),
        }
    }

    /// Its safety settings as read so far, at `t`.
    pub fn settings(&self, t: f64) -> Settings {
        if self.params.complete() {
            return match check(self.profile, self.params.values()) {
                Ok(()) => Settings::Safe,
                Err(e) => Settings::Unsafe(e),
            };
        }
        match self.params.missing(t) {
            Some(p) => Settings::Unanswered { param: p.into() },
            None => Settings::Reading,
        }
    }

    /// Its hover thrust as read from it (PX4 MPC_THR_HOVER, ArduPilot MOT_THST_HOVER), once
    /// answered.
    pub fn hover_thrust(&self) -> Option<f64> {
        self.hover.values().get(self.profile.hover_thrust_param()).copied()
    }

    /// The parameter values read from it.
    pub fn parameters(&self) -> &std::collections::BTreeMap<String, f64> {
        self.params.values()
    }

    /// Why it may not be flown at `t`, if it may not: its settings unread, unanswered or
    /// unsafe, named.
    pub fn refusal(&self, t: f64) -> Option<String> {
        match self.settings(t) {
            Settings::Safe => None,
            Settings::Reading => Some("its safety parameters are still being read; retry".into()),
            Settings::Unsafe(e) => Some(e.to_string()),
            Settings::Unanswered { param } => Some(format!("{param}: not answered (PARAM_REQUEST_READ)")),
        }
    }

    /// A message from the vehicle (and its decoding) heard at `t`.
    pub fn heard(&mut self, t: f64, msg: &MavMessage, telemetry: &Telemetry) {
        self.params.heard(msg);
        self.hover.heard(msg);
        if let Telemetry::Heartbeat { custom_mode, armed } = telemetry {
            self.reported = Some((*custom_mode, *armed));
            if self.profile.is_offboard(*custom_mode) {
                self.offboard_at.get_or_insert(t);
            } else {
                // It left the mode (its failsafe, or a pilot): ask again while streaming.
                self.offboard_at = None;
            }
        }
        if let MavMessage::COMMAND_ACK(ack) = msg {
            if let Some((command, outcome)) = self.tracker.on_ack(t, self.sysid, ack) {
                self.outcomes.push((t, command, outcome));
            }
        }
    }

    /// Setpoints are streamed from `t` on (the first call starts the pre-roll).
    pub fn streaming(&mut self, t: f64) {
        self.streaming_since.get_or_insert(t);
    }

    /// No setpoints are streamed any more (the pre-roll starts over).
    pub fn stopped_streaming(&mut self) {
        self.streaming_since = None;
    }

    /// What to send the vehicle at `t`: the GCS heartbeat when due, retransmissions of
    /// unacknowledged commands, and the handshake's next request.
    pub fn outgoing(&mut self, t: f64) -> Vec<MavMessage> {
        let mut out = Vec::new();
        if self.last_heartbeat_sent.is_none_or(|s| t - s >= HEARTBEAT_PERIOD) {
            self.last_heartbeat_sent = Some(t);
            out.push(gcs_heartbeat());
        }
        let (resend, failed) = self.tracker.poll(t);
        out.extend(resend);
        for (_, command, outcome) in failed {
            tracing::warn!(sysid = self.sysid, ?command, "no COMMAND_ACK after retries");
            self.outcomes.push((t, command, outcome));
        }
        if self.reported.is_some() && !self.params.complete() {
            out.extend(self.params.outgoing(t));
        }
        if self.reported.is_some() && !self.hover.complete() && self.hover.missing(t).is_none() {
            out.extend(self.hover.outgoing(t));
        }
        // Nothing is asked of a vehicle whose settings are not known to be safe.
        if self.settings(t) != Settings::Safe {
            return out;
        }
        let Some(since) = self.streaming_since.filter(|_| self.holding_since.is_none()) else { return out };
        if t - since < PREROLL {
            return out;
        }
        // A new request only once the last one ended (its retransmissions are the tracker's).
        let idle = |command| !self.tracker.pending(self.sysid, command);
        let due = |last: Option<f64>| last.is_none_or(|l| t - l >= MODE_RETRY);
        if self.offboard_at.is_none() {
            if due(self.last_mode_request) && idle(MavCmd::MAV_CMD_DO_SET_MODE) {
                self.last_mode_request = Some(t);
                out.push(self.tracker.send(t, self.profile.offboard_request(self.sysid)));
            }
        } else if self.arm
            && self.reported.is_some_and(|(_, armed)| !armed)
            && due(self.last_arm_request)
            && idle(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM)
        {
            self.last_arm_request = Some(t);
            let arm = COMMAND_LONG_DATA {
                command: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                param1: 1.0,
                target_system: self.sysid,
                target_component: 1,
                ..Default::default()
            };
            out.push(self.tracker.send(t, arm));
        }
        out
    }

    /// Asks the vehicle to hold on its own (the handshake stops: no more mode or arm
    /// requests); returns the request to send. Its outcome lands in [`Self::outcomes`].
    pub fn request_hold(&mut self, t: f64) -> MavMessage {
        self.streaming_since = None;
        self.holding_since = Some(t);
        self.tracker.send(t, self.profile.hold_request(self.sysid))
    }

    /// Asks the vehicle to land on its own (the handshake stops); returns the request.
    pub fn request_land(&mut self, t: f64) -> MavMessage {
        self.streaming_since = None;
        self.holding_since = Some(t);
        self.tracker.send(t, self.profile.land_request(self.sysid))
    }

    /// The ground station takes the vehicle again: the handshake (mode, arm) resumes once
    /// setpoints stream.
    pub fn engage(&mut self) {
        self.holding_since = None;
    }

    /// Sends `command` to the vehicle, tracked (ACK, retries); returns the message.
    pub fn send_command(&mut self, t: f64, mut command: COMMAND_LONG_DATA) -> MavMessage {
        command.target_system = self.sysid;
        command.target_component = 1;
        self.tracker.send(t, command)
    }

    /// The outcome of the last `command` that ended at or after `since`.
    pub fn outcome_since(&self, command: MavCmd, since: f64) -> Option<CommandOutcome> {
        self.outcomes.iter().rev().find(|(t, c, _)| *c == command && *t >= since).map(|(_, _, o)| *o)
    }

    /// Whether a `command` to the vehicle awaits its ACK.
    pub fn pending(&self, command: MavCmd) -> bool {
        self.tracker.pending(self.sysid, command)
    }

    /// Whether the vehicle accepted the hold request.
    pub fn hold_accepted(&self) -> bool {
        let Some(since) = self.holding_since else { return false };
        self.outcomes.iter().any(|(t, c, o)| {
            *t >= since
                && *c == MavCmd::MAV_CMD_DO_SET_MODE
                && *o == CommandOutcome::Acked(mavlink::dialects::common::MavResult::MAV_RESULT_ACCEPTED)
        })
    }

    /// Since when its heartbeat has shown the setpoint-taking mode.
    pub fn offboard_at(&self) -> Option<f64> {
        self.offboard_at
    }

    /// Armed, per its last heartbeat (None before one).
    pub fn armed(&self) -> Option<bool> {
        self.reported.map(|(_, a)| a)
    }

    /// Its mode's name, per its last heartbeat.
    pub fn mode_name(&self) -> Option<String> {
        self.reported.map(|(m, _)| self.profile.mode_name(m))
    }

    /// Every command that ended: (time, command, outcome).
    pub fn outcomes(&self) -> &[(f64, MavCmd, CommandOutcome)] {
        &self.outcomes
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::{COMMAND_ACK_DATA, MavResult};

    fn commands(out: &[MavMessage]) -> Vec<(MavCmd, f32, u8)> {
        out.iter()
            .filter_map(|m| match m {
                MavMessage::COMMAND_LONG(c) => Some((c.command, c.param2, c.confirmation)),
                _ => None,
            })
            .collect()
    }

    fn heartbeat(custom_mode: u32, armed: bool) -> (MavMessage, Telemetry) {
        (MavMessage::HEARTBEAT(Default::default()), Telemetry::Heartbeat { custom_mode, armed })
    }

    #[test]
    fn a_vehicle_with_unsafe_or_unanswered_settings_is_asked_nothing() {
        let mut s = Session::new(Profile::ArduPilot, 1, true);
        let (m, t) = heartbeat(0, false);
        s.heard(0.0, &m, &t);
        s.streaming(0.0);
        for (name, value) in [("GUID_OPTIONS", 0.0), ("FS_GCS_ENABLE", 5.0)] {
            let v = mavlink::dialects::common::PARAM_VALUE_DATA {
                param_id: name.into(),
                param_value: value,
                ..Default::default()
            };
            s.heard(0.1, &MavMessage::PARAM_VALUE(v), &Telemetry::Other);
        }
        assert!(matches!(s.settings(0.2), Settings::Unsafe(ref e) if e.param == "GUID_OPTIONS"));
        assert!(commands(&s.outgoing(5.0)).is_empty(), "no mode request, no arm");
        assert!(s.refusal(5.0).unwrap().starts_with("GUID_OPTIONS = 0"));
        let mut silent = Session::new(Profile::Px4, 2, true);
        silent.heard(0.0, &m, &t);
        silent.outgoing(0.0);
        assert_eq!(silent.settings(3.5), Settings::Unanswered { param: "COM_OF_LOSS_T".into() });
    }

    #[test]
    fn heartbeat_preroll_mode_then_arm_with_retries_and_outcomes() {
        let mut s = Session::new(Profile::ArduPilot, 2, true);
        let out = s.outgoing(0.0);
        assert!(
            matches!(out.as_slice(), [MavMessage::HEARTBEAT(h)] if h.mavtype == mavlink::dialects::common::MavType::MAV_TYPE_GCS)
        );
        assert!(s.outgoing(0.5).is_empty(), "heartbeat at 1 Hz, nothing streamed yet");
        let (m, t) = heartbeat(0, false);
        s.heard(0.6, &m, &t);
        // Heard: its safety parameters are read before anything is asked of it.
        let reads = s.outgoing(0.7);
        let asked: Vec<String> = reads
            .iter()
            .filter_map(|m| match m {
                MavMessage::PARAM_REQUEST_READ(r) => Some(crate::link::params::name_of(&r.param_id[..])),
                _ => None,
            })
            .collect();
        assert_eq!(
            asked,
            ["GUID_OPTIONS", "FS_GCS_ENABLE", "MOT_THST_HOVER"],
            "the safety settings and the hover thrust"
        );
        assert_eq!(s.settings(0.7), Settings::Reading);
        for (name, value) in [("GUID_OPTIONS", 8.0), ("FS_GCS_ENABLE", 5.0)] {
            let v = mavlink::dialects::common::PARAM_VALUE_DATA {
                param_id: name.into(),
                param_value: value,
                param_type: mavlink::dialects::common::MavParamType::MAV_PARAM_TYPE_INT32,
                ..Default::default()
            };
            s.heard(0.8, &MavMessage::PARAM_VALUE(v), &Telemetry::Other);
        }
        assert_eq!(s.settings(0.8), Settings::Safe, "the hover thrust is not needed to fly");
        assert_eq!(s.hover_thrust(), None);
        let v = mavlink::dialects::common::PARAM_VALUE_DATA {
            param_id: "MOT_THST_HOVER".into(),
            param_value: 0.31,
            param_type: mavlink::dialects::common::MavParamType::MAV_PARAM_TYPE_REAL32,
            ..Default::default()
        };
        s.heard(0.8, &MavMessage::PARAM_VALUE(v), &Telemetry::Other);
        assert!(s.hover_thrust().is_some_and(|u| (u - 0.31).abs() < 1e-6));
        s.streaming(1.0);
        assert!(commands(&s.outgoing(2.1)).is_empty(), "pre-roll");
        let out = s.outgoing(2.2);
        assert_eq!(commands(&out), vec![(MavCmd::MAV_CMD_DO_SET_MODE, 20.0, 0)], "GUIDED_NOGPS");
        // No ACK: retransmitted with the confirmation counter, and re-asked every retry.
        assert_eq!(commands(&s.outgoing(2.7)), vec![(MavCmd::MAV_CMD_DO_SET_MODE, 20.0, 1)]);
        let ack = MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
            command: MavCmd::MAV_CMD_DO_SET_MODE,
            result: MavResult::MAV_RESULT_ACCEPTED,
            ..Default::default()
        });
        s.heard(2.8, &ack, &Telemetry::Other);
        assert_eq!(s.outcomes().len(), 1);
        let (m, t) = heartbeat(20, false);
        s.heard(3.0, &m, &t);
        assert_eq!((s.offboard_at(), s.mode_name().as_deref()), (Some(3.0), Some("GUIDED_NOGPS")));
        let out = s.outgoing(3.1);
        assert_eq!(commands(&out), vec![(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 0.0, 0)], "then arm");
        let (m, t) = heartbeat(20, true);
        s.heard(3.5, &m, &t);
        assert!(commands(&s.outgoing(3.7)).is_empty() || s.armed() == Some(true));
        // The arm command, never acknowledged, ends timed out after its attempts.
        for k in 0..6 {
            s.outgoing(3.7 + 0.5 * k as f64);
        }
        assert!(
            s.outcomes()
                .iter()
                .any(|(_, c, o)| *c == MavCmd::MAV_CMD_COMPONENT_ARM_DISARM && *o == CommandOutcome::TimedOut)
        );
        // Leaving the mode re-starts the requests.
        let (m, t) = heartbeat(5, true);
        s.heard(7.0, &m, &t);
        assert_eq!(commands(&s.outgoing(7.1)), vec![(MavCmd::MAV_CMD_DO_SET_MODE, 20.0, 0)]);
    }
}
