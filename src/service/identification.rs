//! Identifying each vehicle's attitude loop before a mission: the doublets flown
//! (`control::excitation`), the telemetry recorded meanwhile on each vehicle's own clock
//! (ATTITUDE_TARGET against ATTITUDE_QUATERNION), the fits (`estimate::identify`), and the
//! judgement of whether the team can fly them. Pure: time is an argument.
#![allow(non_snake_case)]

use mavlink::dialects::common::{COMMAND_LONG_DATA, MavCmd, MavMessage};
use nalgebra::{Matrix3, Vector2};

use crate::control::excitation::Doublets;
use crate::estimate::identify::VehicleRecord;
pub use crate::safety::loop_bounds::LoopBounds;

/// The rate asked for ATTITUDE_QUATERNION and ATTITUDE_TARGET while identifying \[Hz\]
/// (at the default 50 Hz the setpoint's steps are known only to ±10 ms).
pub const IDENTIFY_RATE: f64 = 200.0;
/// The rate they are set back to afterwards (PX4's onboard default) \[Hz\].
pub const NORMAL_RATE: f64 = 50.0;
/// After the doublets, the record runs on for this long (the last response) \[s\].
pub const TAIL: f64 = 0.3;

/// The identification of one team.
#[derive(Debug, Clone)]
pub struct Identification {
    schedule: Doublets,
    /// Ground time the doublets began.
    since: Option<f64>,
    records: Vec<VehicleRecord>,
}

impl Identification {
    /// For `n_q` vehicles, with `schedule`.
    pub fn new(n_q: usize, schedule: Doublets) -> Self {
        Self { schedule, since: None, records: vec![VehicleRecord::default(); n_q] }
    }

    /// Begins the doublets at ground time `t` (records cleared).
    pub fn begin(&mut self, t: f64) {
        self.since = Some(t);
        self.records.iter_mut().for_each(VehicleRecord::clear);
    }

    /// Whether it has begun and not been taken.
    pub fn running(&self) -> bool {
        self.since.is_some()
    }

    /// Whether the record is complete at `t`.
    pub fn complete(&self, t: f64) -> bool {
        self.since.is_some_and(|s| t - s >= self.schedule.duration() + TAIL)
    }

    /// The tilt to add to vehicle `j`'s setpoint commanded for ground time `t`.
    pub fn tilt(&self, j: usize, t: f64) -> Vector2<f64> {
        self.since.map_or_else(Vector2::zeros, |s| self.schedule.tilt(j, t - s))
    }

    /// The setpoint vehicle `j` reported applying at its time `ts`.
    pub fn setpoint(&mut self, j: usize, ts: f64, R: &Matrix3<f64>) {
        if let (true, Some(r)) = (self.running(), self.records.get_mut(j)) {
            r.push_setpoint(ts, R);
        }
    }

    /// The attitude vehicle `j` measured at its time `ts`.
    pub fn attitude(&mut self, j: usize, ts: f64, R: &Matrix3<f64>) {
        if let (true, Some(r)) = (self.running(), self.records.get_mut(j)) {
            r.push_attitude(ts, R);
        }
    }

    /// Ends it and hands over the records, to be fitted elsewhere (off the control loop).
    pub fn take_records(&mut self) -> Vec<VehicleRecord> {
        self.since = None;
        let empty = vec![VehicleRecord::default(); self.records.len()];
        std::mem::replace(&mut self.records, empty)
    }
}

/// SET_MESSAGE_INTERVAL for ATTITUDE_QUATERNION (31) and ATTITUDE_TARGET (83) at `rate` to
/// vehicle `sysid`.
pub fn stream_rate_commands(sysid: u8, rate: f64) -> Vec<MavMessage> {
    [31.0, 83.0]
        .into_iter()
        .map(|id| {
            MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
                command: MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
                param1: id,
                param2: (1e6 / rate) as f32,
                target_system: sysid,
                target_component: 1,
                ..Default::default()
            })
        })
        .collect()
}
