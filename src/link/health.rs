//! Link health of one vehicle, from the frames heard: last heard, message rate, loss from
//! sequence-number gaps, and silence. Pure: times are arguments.

use std::collections::VecDeque;

/// Window for the message rate \[s\].
pub const RATE_WINDOW: f64 = 1.0;
/// A vehicle unheard for this long is silent (the service must react within 0.5 s) \[s\].
pub const SILENT_AFTER: f64 = 0.3;

/// Health of one link.
#[derive(Debug, Clone, Default)]
pub struct LinkHealth {
    arrivals: VecDeque<f64>,
    last_sequence: Option<u8>,
    received: u64,
    lost: u64,
    last_heard: Option<f64>,
    /// Frames that failed to parse (bad CRC, truncated, unknown).
    pub rejected: u64,
    /// Frames from an unexpected system id.
    pub foreign: u64,
    /// Frames refused because signing is required and they were not signed.
    pub unsigned: u64,
    /// Frames refused because their signature did not hold (another key, or a replay).
    pub bad_signature: u64,
}

/// A snapshot for status displays.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HealthReport {
    /// Seconds since the last frame (infinite if never heard).
    pub since_heard: f64,
    /// Frames per second over the last [`RATE_WINDOW`].
    pub rate: f64,
    /// Fraction of frames lost (from sequence gaps).
    pub loss: f64,
    /// Whether the vehicle is silent.
    pub silent: bool,
    /// Frames refused so far: from another system id, unsigned, badly signed (with signing
    /// required), unparsable.
    pub refused: RefusedFrames,
}

/// Frames a link refused, by reason.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, utoipa::ToSchema)]
pub struct RefusedFrames {
    /// From an unexpected system id.
    pub foreign: u64,
    /// Not signed, with signing required.
    pub unsigned: u64,
    /// Signed with another key, or replayed.
    pub bad_signature: u64,
    /// Not a valid frame (CRC, truncated, unknown).
    pub invalid: u64,
}

impl LinkHealth {
    /// Records a frame with MAVLink sequence number `sequence` heard at `t`.
    pub fn heard(&mut self, t: f64, sequence: u8) {
        if let Some(prev) = self.last_sequence {
            // Gaps count as lost; a repeat or reorder (gap > 128) counts as none.
            let gap = sequence.wrapping_sub(prev).wrapping_sub(1);
            if gap < 128 {
                self.lost += u64::from(gap);
            }
        }
        self.last_sequence = Some(sequence);
        self.received += 1;
        self.last_heard = Some(t);
        self.arrivals.push_back(t);
        while self.arrivals.front().is_some_and(|a| t - a > RATE_WINDOW) {
            self.arrivals.pop_front();
        }
    }

    /// The report at `t`.
    pub fn report(&self, t: f64) -> HealthReport {
        let since_heard = self.last_heard.map_or(f64::INFINITY, |h| t - h);
        let recent = self.arrivals.iter().filter(|a| t - **a <= RATE_WINDOW).count();
        let total = self.received + self.lost;
        HealthReport {
            since_heard,
            rate: recent as f64 / RATE_WINDOW,
            loss: if total == 0 { 0.0 } else { self.lost as f64 / total as f64 },
            silent: since_heard > SILENT_AFTER,
            refused: RefusedFrames {
                foreign: self.foreign,
                unsigned: self.unsigned,
                bad_signature: self.bad_signature,
                invalid: self.rejected,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_loss_and_silence() {
        let mut h = LinkHealth::default();
        assert!(h.report(0.0).silent, "never heard is silent");
        let mut seq = 250u8;
        for k in 0..200 {
            seq = seq.wrapping_add(1);
            if k % 10 == 3 {
                continue; // every tenth frame lost (sequence still advances)
            }
            h.heard(k as f64 * 0.01, seq);
        }
        let r = h.report(1.995);
        assert!((r.rate - 90.0).abs() <= 2.0, "{r:?}");
        assert!((r.loss - 0.1).abs() < 0.01, "{r:?}");
        assert!(!r.silent);
        assert!(h.report(1.99 + 0.31).silent, "silent 0.31 s after the last frame");
    }
}
