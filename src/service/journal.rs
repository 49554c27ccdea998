//! The structured flight log: one JSON object per line — every control tick's estimate,
//! desired state and commands, and the events (a vehicle reaching its setpoint mode, a link
//! lost, a command's outcome, a filter reset). Flushed at least every [`FLUSH_PERIOD`], so a
//! crash loses at most that much.

use std::path::Path;

use mavlink::dialects::common::MavMessage;
use serde::Serialize;

pub use crate::logfile::FLUSH_PERIOD;

/// Status snapshots per second in the journal (what `skyhose replay` serves).
pub const STATUS_RATE: f64 = 20.0;
use crate::logfile::LogFile;

/// One vehicle's command of a tick.
#[derive(Debug, Clone, Serialize)]
pub struct CommandEntry {
    /// Target system id.
    pub sysid: u8,
    /// Normalised thrust.
    pub thrust: f32,
    /// Attitude setpoint quaternion (w, x, y, z), NED/FRD as sent.
    pub q: [f32; 4],
}

impl CommandEntry {
    /// The command carried by a SET_ATTITUDE_TARGET, if `msg` is one.
    pub fn of(msg: &MavMessage) -> Option<Self> {
        match msg {
            MavMessage::SET_ATTITUDE_TARGET(s) => Some(Self { sysid: s.target_system, thrust: s.thrust, q: s.q }),
            _ => None,
        }
    }
}

/// A line of the journal.
#[derive(Debug, Clone, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Entry {
    /// A control tick.
    Tick {
        /// Ground time \[s\].
        t: f64,
        /// Estimated x_0 \[m\] (model frame).
        x0: [f64; 3],
        /// Desired x_0 \[m\].
        x0_desired: Option<[f64; 3]>,
        /// The commands sent (empty when withheld).
        commands: Vec<CommandEntry>,
    },
    /// Something happened.
    Event {
        /// Ground time \[s\].
        t: f64,
        /// The vehicle concerned, if one.
        vehicle: Option<usize>,
        /// What: `offboard`, `left_offboard`, `link_lost`, `command`, `filter_reset`, `withheld`.
        event: &'static str,
        /// Details for a person.
        detail: String,
    },
    /// The status document, as the API served it (every 1/[`STATUS_RATE`] s).
    Status(Box<super::status::Status>),
}

/// An open journal.
pub struct Journal(LogFile);

impl Journal {
    /// Creates (truncates) `path`.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        LogFile::create(path).map(Self)
    }

    /// Appends one entry as a line.
    pub fn write(&mut self, entry: &Entry) -> std::io::Result<()> {
        let line = serde_json::to_vec(entry)?;
        self.0.record(&[&line, b"\n"])
    }

    /// Writes out everything buffered.
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.0.flush()
    }

    /// Lines written so far.
    pub fn lines(&self) -> u64 {
        self.0.records()
    }
}

/// Turns the service's state, tick after tick, into the journal's events (what changed).
#[derive(Debug, Clone, Default)]
pub struct EventTracker {
    offboard: Vec<bool>,
    outcomes: Vec<usize>,
    resets: usize,
}

impl EventTracker {
    /// The events since the last call, at ground time `t`.
    pub fn events<'a>(
        &mut self,
        t: f64,
        sessions: impl ExactSizeIterator<Item = &'a super::session::Session>,
        filter_resets: usize,
    ) -> Vec<Entry> {
        let n = sessions.len();
        self.offboard.resize(n, false);
        self.outcomes.resize(n, 0);
        let mut out = Vec::new();
        let mut event = |vehicle: Option<usize>, event: &'static str, detail: String| {
            out.push(Entry::Event { t, vehicle, event, detail });
        };
        for (j, s) in sessions.enumerate() {
            let offboard = s.offboard_at().is_some();
            if offboard != self.offboard[j] {
                let what = if offboard { "offboard" } else { "left_offboard" };
                event(Some(j), what, s.mode_name().unwrap_or_default());
                self.offboard[j] = offboard;
            }
            for (at, command, outcome) in &s.outcomes()[self.outcomes[j]..] {
                event(Some(j), "command", format!("{command:?} at {at:.3} s: {outcome:?}"));
            }
            self.outcomes[j] = s.outcomes().len();
        }
        if filter_resets > self.resets {
            event(None, "filter_reset", format!("{filter_resets} so far"));
            self.resets = filter_resets;
        }
        out
    }
}

impl From<super::flight::FlightEvent> for Entry {
    fn from(e: super::flight::FlightEvent) -> Self {
        Entry::Event { t: e.t, vehicle: e.vehicle, event: e.event, detail: e.detail }
    }
}
