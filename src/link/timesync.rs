//! Mapping a vehicle's boot clock to the ground clock. MAVLink TIMESYNC: the ground sends
//! (tc1 = 0, ts1 = its time), the vehicle answers (tc1 = its time, ts1 mirrored); with a
//! symmetric link the vehicle stamped tc1 half a round trip after ts1, so
//! ground − vehicle = (ts1 + now) / 2 − tc1. The sample with the shortest round trip is the
//! most trustworthy. Until a vehicle answers, the smallest (arrival − stamp) seen stands in:
//! it is the offset plus the fastest one-way delay, so estimates are that much late.
//! Pure: times are arguments.

use mavlink::dialects::common::{MavMessage, TIMESYNC_DATA};

/// Between TIMESYNC requests \[s\].
pub const TIMESYNC_PERIOD: f64 = 1.0;
/// A new sample replaces the offset if its round trip is within this of the best \[s\].
const RTT_TOLERANCE: f64 = 0.005;
/// A stamp this far behind the latest one means the vehicle rebooted (its boot clock
/// restarted): the mapping starts over \[s\]. Late or reordered datagrams are far closer.
pub const REBOOT_STEP_BACK: f64 = 1.0;

/// One vehicle's clock mapping.
#[derive(Debug, Clone, Default)]
pub struct ClockSync {
    synced: Option<(f64, f64)>,
    fallback: Option<f64>,
    last_request: Option<f64>,
    /// The latest vehicle stamp heard.
    latest: Option<f64>,
    /// Reboots seen (stamps that went back by more than [`REBOOT_STEP_BACK`]).
    reboots: usize,
}

impl ClockSync {
    /// A TIMESYNC request to send at ground time `now`, if one is due.
    pub fn request(&mut self, now: f64, target: u8) -> Option<MavMessage> {
        if self.last_request.is_some_and(|r| now - r < TIMESYNC_PERIOD) {
            return None;
        }
        self.last_request = Some(now);
        Some(MavMessage::TIMESYNC(TIMESYNC_DATA {
            tc1: 0,
            // Never 0, so that it cannot look like a request's tc1 if mirrored wrongly.
            ts1: (now * 1e9) as i64 + 1,
            target_system: target,
            target_component: 1,
        }))
    }

    /// A TIMESYNC answer (vehicle time `tc1`, our `ts1` mirrored, both ns) heard at `now`.
    /// Answers that are not to one of our requests (negative or absurd round trips) are
    /// ignored; returns whether the sample was used.
    pub fn answer(&mut self, now: f64, tc1: i64, ts1: i64) -> bool {
        let sent = (ts1 - 1) as f64 * 1e-9;
        let rtt = now - sent;
        let pending = self.last_request.is_some_and(|r| sent <= r + 1e-6);
        if !pending || !(0.0..=TIMESYNC_PERIOD * 2.0).contains(&rtt) || tc1 <= 0 {
            return false;
        }
        let offset = (sent + now) / 2.0 - tc1 as f64 * 1e-9;
        match self.synced {
            Some((best, _)) if rtt > best + RTT_TOLERANCE => false,
            _ => {
                let best = self.synced.map_or(rtt, |(b, _)| b.min(rtt));
                self.synced = Some((best, offset));
                true
            }
        }
    }

    /// A telemetry stamp `stamp` (vehicle clock) that arrived at ground time `arrival`.
    ///
    /// A stamp more than [`REBOOT_STEP_BACK`] behind the latest is a reboot: the mapping
    /// starts over from this message (returns true).
    pub fn heard(&mut self, stamp: f64, arrival: f64) -> bool {
        let rebooted = self.latest.is_some_and(|l| stamp < l - REBOOT_STEP_BACK);
        if rebooted {
            self.synced = None;
            self.fallback = None;
            self.last_request = None;
            self.latest = None;
            self.reboots += 1;
        }
        self.latest = Some(self.latest.map_or(stamp, |l| l.max(stamp)));
        let o = arrival - stamp;
        self.fallback = Some(self.fallback.map_or(o, |f| f.min(o)));
        rebooted
    }

    /// Reboots seen.
    pub fn reboots(&self) -> usize {
        self.reboots
    }

    /// Ground time of vehicle time `stamp` (None before anything was heard).
    pub fn to_ground(&self, stamp: f64) -> Option<f64> {
        self.offset().map(|o| stamp + o)
    }

    /// Ground − vehicle \[s\]: from TIMESYNC when answered, else the fallback.
    pub fn offset(&self) -> Option<f64> {
        self.synced.map(|(_, o)| o).or(self.fallback)
    }

    /// The shortest round trip seen \[s\].
    pub fn rtt(&self) -> Option<f64> {
        self.synced.map(|(r, _)| r)
    }

    /// Whether TIMESYNC has answered.
    pub fn synced(&self) -> bool {
        self.synced.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn answer_to(req: &MavMessage, vehicle_minus_ground: f64, one_way: f64) -> (f64, i64, i64) {
        let MavMessage::TIMESYNC(r) = req else { panic!("not a timesync") };
        let sent = (r.ts1 - 1) as f64 * 1e-9;
        let at_vehicle = sent + one_way;
        ((at_vehicle + one_way), ((at_vehicle + vehicle_minus_ground) * 1e9) as i64, r.ts1)
    }

    #[test]
    fn a_symmetric_round_trip_gives_the_true_offset_and_the_fallback_is_late_by_the_delay() {
        let mut c = ClockSync::default();
        // Vehicle booted 100 s before the ground clock's zero: vehicle = ground + 100.
        c.heard(105.0 + 0.02, 5.02 + 0.02);
        assert!((c.offset().unwrap() - (-100.0 + 0.02)).abs() < 1e-9, "fallback: offset + delay");
        let req = c.request(5.0, 1).unwrap();
        assert!(c.request(5.5, 1).is_none(), "one per period");
        let (now, tc1, ts1) = answer_to(&req, 100.0, 0.02);
        assert!(c.answer(now, tc1, ts1));
        assert!((c.offset().unwrap() + 100.0).abs() < 1e-6, "{:?}", c.offset());
        assert!((c.to_ground(110.0).unwrap() - 10.0).abs() < 1e-6);
    }

    #[test]
    fn a_reboot_starts_the_mapping_over_and_late_datagrams_do_not() {
        let mut c = ClockSync::default();
        let req = c.request(1.0, 1).unwrap();
        let (now, tc1, ts1) = answer_to(&req, 50.0, 0.01);
        assert!(c.answer(now, tc1, ts1));
        assert!(!c.heard(60.0, 10.01));
        assert!(!c.heard(59.5, 10.02), "a late datagram is no reboot");
        assert!((c.to_ground(60.0).unwrap() - 10.0).abs() < 1e-6);
        // Rebooted at ground time 12: its clock restarts at 0.
        assert!(c.heard(0.5, 12.51));
        assert_eq!(c.reboots(), 1);
        assert!(!c.synced(), "TIMESYNC must answer again");
        assert!((c.to_ground(0.5).unwrap() - 12.51).abs() < 1e-9, "the fallback maps the new clock");
        assert!(c.request(12.6, 1).is_some(), "a fresh request at once");
    }

    #[test]
    fn slow_or_unsolicited_answers_do_not_replace_a_good_sample() {
        let mut c = ClockSync::default();
        let req = c.request(1.0, 1).unwrap();
        let (now, tc1, ts1) = answer_to(&req, 50.0, 0.01);
        assert!(c.answer(now, tc1, ts1));
        let good = c.offset().unwrap();
        let req = c.request(2.0, 1).unwrap();
        let (now, tc1, ts1) = answer_to(&req, 50.0, 0.2);
        assert!(!c.answer(now + 0.3, tc1, ts1), "asymmetric, slow: ignored");
        assert!(!c.answer(now, tc1, 123), "not our request");
        assert!(!c.answer(now, 0, ts1), "a request, not an answer");
        assert_eq!(c.offset().unwrap(), good);
    }
}
