//! COMMAND_LONG with acknowledgement tracking: timeouts, retries (with the `confirmation`
//! counter MAVLink asks for), and a defined outcome for every command. Pure: time is an
//! argument; the caller transmits what it is handed.

use mavlink::dialects::common::{COMMAND_ACK_DATA, COMMAND_LONG_DATA, MavCmd, MavMessage, MavResult};

/// Time to wait for an ACK before sending again \[s\] (MAVSDK uses 0.5 s).
pub const ACK_TIMEOUT: f64 = 0.5;
/// Attempts before a command counts as failed.
pub const MAX_ATTEMPTS: u8 = 3;

/// How a command ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CommandOutcome {
    /// The vehicle answered.
    Acked(MavResult),
    /// No answer after [`MAX_ATTEMPTS`] attempts.
    TimedOut,
}

#[derive(Debug, Clone)]
struct Pending {
    data: COMMAND_LONG_DATA,
    sent_at: f64,
}

/// Commands in flight, at most one per (target, command) as MAVLink expects.
#[derive(Debug, Clone, Default)]
pub struct CommandTracker {
    pending: Vec<Pending>,
}

impl CommandTracker {
    /// Queues `data` at `t` and returns the message to transmit now. A command already in
    /// flight to the same target is replaced (its outcome is never reported).
    pub fn send(&mut self, t: f64, mut data: COMMAND_LONG_DATA) -> MavMessage {
        self.pending.retain(|p| !(p.data.command == data.command && p.data.target_system == data.target_system));
        data.confirmation = 0;
        self.pending.push(Pending { data: data.clone(), sent_at: t });
        MavMessage::COMMAND_LONG(data)
    }

    /// An ACK from `sysid`; returns the finished command and its outcome, if it was ours.
    /// IN_PROGRESS keeps it pending (and restarts its timer).
    pub fn on_ack(&mut self, t: f64, sysid: u8, ack: &COMMAND_ACK_DATA) -> Option<(MavCmd, CommandOutcome)> {
        let at = self.pending.iter().position(|p| p.data.command == ack.command && p.data.target_system == sysid)?;
        if ack.result == MavResult::MAV_RESULT_IN_PROGRESS {
            self.pending[at].sent_at = t;
            return None;
        }
        let p = self.pending.remove(at);
        Some((p.data.command, CommandOutcome::Acked(ack.result)))
    }

    /// At `t`: the retransmissions due, and the commands that ran out of attempts.
    pub fn poll(&mut self, t: f64) -> (Vec<MavMessage>, Vec<(u8, MavCmd, CommandOutcome)>) {
        let (mut resend, mut failed) = (Vec::new(), Vec::new());
        self.pending.retain_mut(|p| {
            if t - p.sent_at < ACK_TIMEOUT {
                return true;
            }
            if p.data.confirmation + 1 >= MAX_ATTEMPTS {
                failed.push((p.data.target_system, p.data.command, CommandOutcome::TimedOut));
                return false;
            }
            p.data.confirmation += 1;
            p.sent_at = t;
            resend.push(MavMessage::COMMAND_LONG(p.data.clone()));
            true
        });
        (resend, failed)
    }

    /// Whether `command` to `target` awaits its ACK.
    pub fn pending(&self, target: u8, command: MavCmd) -> bool {
        self.pending.iter().any(|p| p.data.target_system == target && p.data.command == command)
    }

    /// Commands in flight.
    pub fn in_flight(&self) -> usize {
        self.pending.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arm(target: u8) -> COMMAND_LONG_DATA {
        COMMAND_LONG_DATA {
            command: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            param1: 1.0,
            target_system: target,
            target_component: 1,
            ..Default::default()
        }
    }

    fn ack(result: MavResult) -> COMMAND_ACK_DATA {
        COMMAND_ACK_DATA { command: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, result, ..Default::default() }
    }

    #[test]
    fn acknowledged_retried_and_timed_out() {
        let mut c = CommandTracker::default();
        c.send(0.0, arm(1));
        assert_eq!(c.on_ack(0.1, 2, &ack(MavResult::MAV_RESULT_ACCEPTED)), None, "another vehicle's ACK");
        assert_eq!(
            c.on_ack(0.1, 1, &ack(MavResult::MAV_RESULT_ACCEPTED)),
            Some((MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, CommandOutcome::Acked(MavResult::MAV_RESULT_ACCEPTED)))
        );
        assert_eq!(c.in_flight(), 0);
        c.send(1.0, arm(2));
        assert!(c.poll(1.4).0.is_empty());
        let (resend, failed) = c.poll(1.5);
        assert!(failed.is_empty());
        let MavMessage::COMMAND_LONG(d) = &resend[0] else { panic!() };
        assert_eq!(d.confirmation, 1, "retransmissions count up");
        assert_eq!(c.poll(2.0).0.len(), 1);
        let (resend, failed) = c.poll(2.5);
        assert!(resend.is_empty());
        assert_eq!(failed, vec![(2, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, CommandOutcome::TimedOut)]);
        // IN_PROGRESS keeps waiting.
        c.send(3.0, arm(1));
        assert_eq!(c.on_ack(3.4, 1, &ack(MavResult::MAV_RESULT_IN_PROGRESS)), None);
        assert!(c.poll(3.8).0.is_empty(), "timer restarted by IN_PROGRESS");
    }
}
