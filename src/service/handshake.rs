//! The offboard handshake, per vehicle, as PX4 wants it: stream setpoints for a while, then
//! ask for OFFBOARD (DO_SET_MODE) and repeat the request until the vehicle's heartbeat shows
//! the mode. Time is an argument; `serve` and the virtual-time flight share it.

use crate::link::codec::PX4_MAIN_MODE_OFFBOARD;

/// Setpoints streamed before asking for OFFBOARD (PX4 wants ~1 s of steady stream) \[s\].
pub const PREROLL: f64 = 1.2;
/// Between repeated mode requests \[s\].
pub const MODE_RETRY: f64 = 0.5;

/// The handshake's state for a fleet.
#[derive(Debug, Clone)]
pub struct OffboardHandshake {
    streaming_since: Option<f64>,
    last_request: Vec<f64>,
    offboard_at: Vec<Option<f64>>,
}

impl OffboardHandshake {
    /// For `n` vehicles, nothing streamed yet.
    pub fn new(n: usize) -> Self {
        Self { streaming_since: None, last_request: vec![f64::NEG_INFINITY; n], offboard_at: vec![None; n] }
    }

    /// Vehicle `j`'s heartbeat at `t` reported PX4 main mode `main_mode`.
    pub fn heartbeat(&mut self, j: usize, main_mode: u8, t: f64) {
        if let Some(slot) = self.offboard_at.get_mut(j) {
            if main_mode == PX4_MAIN_MODE_OFFBOARD {
                slot.get_or_insert(t);
            } else {
                // The vehicle left OFFBOARD (its failsafe, or a pilot): ask again.
                *slot = None;
            }
        }
    }

    /// Setpoints are being streamed at `t`.
    pub fn streaming(&mut self, t: f64) {
        self.streaming_since.get_or_insert(t);
    }

    /// Whether vehicle `j` should be sent a mode request now (and records that it is).
    pub fn request_due(&mut self, j: usize, t: f64) -> bool {
        let Some(since) = self.streaming_since else { return false };
        let due = self.offboard_at.get(j).is_some_and(Option::is_none)
            && t - since >= PREROLL
            && t - self.last_request[j] >= MODE_RETRY;
        if due {
            self.last_request[j] = t;
        }
        due
    }

    /// Per vehicle: since when its heartbeat has shown OFFBOARD.
    pub fn offboard_at(&self) -> &[Option<f64>] {
        &self.offboard_at
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn requests_after_the_preroll_every_retry_until_the_heartbeat_shows_offboard() {
        let mut h = OffboardHandshake::new(1);
        assert!(!h.request_due(0, 5.0), "nothing streamed");
        h.streaming(1.0);
        assert!(!h.request_due(0, 1.0 + PREROLL - 0.01));
        assert!(h.request_due(0, 1.0 + PREROLL));
        assert!(!h.request_due(0, 1.0 + PREROLL + MODE_RETRY - 0.01));
        assert!(h.request_due(0, 1.0 + PREROLL + MODE_RETRY));
        h.heartbeat(0, PX4_MAIN_MODE_OFFBOARD, 3.0);
        assert!(!h.request_due(0, 10.0));
        assert_eq!(h.offboard_at(), &[Some(3.0)]);
        h.heartbeat(0, 3, 11.0);
        assert!(h.request_due(0, 11.0), "left OFFBOARD: ask again");
    }
}
