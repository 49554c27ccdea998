//! Commands outside the dialect. The `mavlink` crate decodes COMMAND_LONG and COMMAND_INT
//! only when their command id is one of its `MavCmd` variants, and drops the others, but a
//! vehicle must answer every command: PX4 acknowledges an unknown one with
//! MAV_RESULT_UNSUPPORTED, and without an answer MAVProxy and MAVSDK keep retrying. This
//! module reads those frames from the bytes and writes their COMMAND_ACK, with the command id
//! echoed, as raw MAVLink 2 frames.
//!
//! Wire layout, the same for both messages (fields sorted by size, MAVLink 2 trailing zeros
//! truncated): `command` u16 at payload offset 28, `target_system` at 30,
//! `target_component` at 31. COMMAND_ACK: `command` u16 at 0, `result` at 2.

use mavlink::dialects::common::{MavCmd, MavMessage, MavResult};
use mavlink::{MavHeader, MavlinkReader, MavlinkVersion};

/// COMMAND_INT's message id.
pub const COMMAND_INT_ID: u32 = 75;
/// COMMAND_LONG's message id.
pub const COMMAND_LONG_ID: u32 = 76;
/// COMMAND_ACK's message id.
pub const COMMAND_ACK_ID: u32 = 77;
const CRC_EXTRA_COMMAND_INT: u8 = 158;
const CRC_EXTRA_COMMAND_LONG: u8 = 152;
const CRC_EXTRA_COMMAND_ACK: u8 = 143;
/// Start marker, length, incompatibility and compatibility flags, sequence, sysid, compid,
/// three bytes of message id.
const HEADER: usize = 10;
const SIGNATURE: usize = 13;

/// A COMMAND_LONG or COMMAND_INT whose command id the dialect does not know.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownCommand {
    /// Who sent it: (sysid, compid).
    pub from: (u8, u8),
    /// The command id.
    pub command: u16,
    /// Its target system (0: broadcast).
    pub target_system: u8,
    /// Its target component.
    pub target_component: u8,
    /// Whether it came as COMMAND_INT.
    pub int: bool,
    /// Whether the frame carried a signature (not checked here).
    pub signed: bool,
    /// Where its frame is in the datagram: start and end.
    pub span: (usize, usize),
}

/// The whole frames of a datagram, as (start, end) (MAVLink 2 only; anything else skipped).
fn frames_of(datagram: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i + HEADER + 2 <= datagram.len() {
        if datagram[i] != 0xfd {
            i += 1;
            continue;
        }
        let len = usize::from(datagram[i + 1]);
        let signed = datagram[i + 2] & 1 == 1;
        let total = HEADER + len + 2 + if signed { SIGNATURE } else { 0 };
        if i + total > datagram.len() {
            break;
        }
        out.push((i, i + total));
        i += total;
    }
    out
}

/// How many bytes from the start of a stream are whole MAVLink 2 frames (or garbage before
/// the next start marker): what a stream reader may hand to a frame parser now.
pub fn whole_frames(stream: &[u8]) -> usize {
    match frames_of(stream).last() {
        Some(&(_, end)) => end,
        None => stream.iter().position(|b| *b == 0xfd).unwrap_or(stream.len()),
    }
}

fn message_id(frame: &[u8]) -> u32 {
    u32::from_le_bytes([frame[7], frame[8], frame[9], 0])
}

fn crc_ok(frame: &[u8], extra: u8) -> bool {
    let len = usize::from(frame[1]);
    let crc = u16::from_le_bytes([frame[HEADER + len], frame[HEADER + len + 1]]);
    mavlink::calculate_crc(&frame[1..HEADER + len], extra) == crc
}

/// The commands in `datagram` that the dialect cannot decode (their CRC checked).
pub fn unknown_commands(datagram: &[u8]) -> Vec<UnknownCommand> {
    frames_of(datagram)
        .into_iter()
        .filter_map(|(a, b)| {
            let f = &datagram[a..b];
            let id = message_id(f);
            let extra = match id {
                COMMAND_LONG_ID => CRC_EXTRA_COMMAND_LONG,
                COMMAND_INT_ID => CRC_EXTRA_COMMAND_INT,
                _ => return None,
            };
            if !crc_ok(f, extra) || decodes(f, extra) {
                return None;
            }
            let len = usize::from(f[1]);
            let mut payload = [0u8; 64];
            payload[..len].copy_from_slice(&f[HEADER..HEADER + len]);
            Some(UnknownCommand {
                from: (f[5], f[6]),
                command: u16::from_le_bytes([payload[28], payload[29]]),
                target_system: payload[30],
                target_component: payload[31],
                int: id == COMMAND_INT_ID,
                signed: f[2] & 1 == 1,
                span: (a, b),
            })
        })
        .collect()
}

/// Whether the crate decodes the frame (its command id is in the dialect). A signed frame
/// is read as unsigned: its flag cleared (the CRC, which covers the flags, made anew) and its
/// signature cut off.
fn decodes(frame: &[u8], extra: u8) -> bool {
    let mut unsigned = frame.to_vec();
    if unsigned[2] & 1 == 1 {
        unsigned[2] &= !1;
        unsigned.truncate(unsigned.len() - SIGNATURE);
        let len = usize::from(unsigned[1]);
        let crc = mavlink::calculate_crc(&unsigned[1..HEADER + len], extra);
        unsigned[HEADER + len..HEADER + len + 2].copy_from_slice(&crc.to_le_bytes());
    }
    MavlinkReader::new(&unsigned[..]).read_message::<MavMessage>(MavlinkVersion::V2).is_ok()
}

/// A COMMAND_ACK of command id `command` with `result`, addressed to `to`, as the message
/// `encode` makes into a frame: the crate's COMMAND_ACK with a stand-in command, whose id
/// bytes are then replaced (the CRC and any signature made anew by `seal`).
pub fn ack_frame(
    header: MavHeader,
    command: u16,
    result: MavResult,
    to: (u8, u8),
    encode: impl Fn(MavHeader, &MavMessage) -> Vec<u8>,
    seal: impl Fn(&mut [u8]),
) -> Vec<u8> {
    let stand_in = MavMessage::COMMAND_ACK(mavlink::dialects::common::COMMAND_ACK_DATA {
        command: MavCmd::MAV_CMD_NAV_WAYPOINT,
        result,
        target_system: to.0,
        target_component: to.1,
        ..Default::default()
    });
    let mut frame = encode(header, &stand_in);
    frame[HEADER..HEADER + 2].copy_from_slice(&command.to_le_bytes());
    let len = usize::from(frame[1]);
    let crc = mavlink::calculate_crc(&frame[1..HEADER + len], CRC_EXTRA_COMMAND_ACK);
    frame[HEADER + len..HEADER + len + 2].copy_from_slice(&crc.to_le_bytes());
    seal(&mut frame);
    frame
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::codec::to_frame;

    /// A COMMAND_LONG of a known id re-labelled to `id` (CRC made anew).
    fn relabelled(id: u16, int: bool) -> Vec<u8> {
        let h = MavHeader { system_id: 255, component_id: 190, sequence: 7 };
        let msg = if int {
            MavMessage::COMMAND_INT(mavlink::dialects::common::COMMAND_INT_DATA {
                command: MavCmd::MAV_CMD_NAV_LAND,
                target_system: 3,
                target_component: 1,
                ..Default::default()
            })
        } else {
            MavMessage::COMMAND_LONG(mavlink::dialects::common::COMMAND_LONG_DATA {
                command: MavCmd::MAV_CMD_NAV_LAND,
                param1: 1.5,
                target_system: 3,
                target_component: 1,
                ..Default::default()
            })
        };
        let mut f = to_frame(h, &msg);
        let len = usize::from(f[1]);
        f[HEADER + 28..HEADER + 30].copy_from_slice(&id.to_le_bytes());
        let extra = if int { CRC_EXTRA_COMMAND_INT } else { CRC_EXTRA_COMMAND_LONG };
        let crc = mavlink::calculate_crc(&f[1..HEADER + len], extra);
        f[HEADER + len..HEADER + len + 2].copy_from_slice(&crc.to_le_bytes());
        f
    }

    #[test]
    fn out_of_dialect_commands_are_read_and_known_ones_left_to_the_crate() {
        for int in [false, true] {
            let f = relabelled(31999, int);
            let found = unknown_commands(&f);
            assert_eq!(found.len(), 1, "{int}");
            assert_eq!(
                (found[0].from, found[0].command, found[0].target_system, found[0].int),
                ((255, 190), 31999, 3, int)
            );
            // The same frame with its id in the dialect decodes, and is not reported.
            assert!(unknown_commands(&relabelled(21, int)).is_empty());
        }
        // Signed: a known command is the crate's, an unknown one ours.
        let signer = crate::link::signing::Signer::new([3; 32], 0);
        let h = MavHeader { system_id: 255, component_id: 190, sequence: 1 };
        let known = MavMessage::COMMAND_LONG(mavlink::dialects::common::COMMAND_LONG_DATA {
            command: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            target_system: 1,
            ..Default::default()
        });
        assert!(unknown_commands(&signer.frame(h, &known)).is_empty());
        let mut f = signer.frame(h, &known);
        let len = usize::from(f[1]);
        f[HEADER + 28..HEADER + 30].copy_from_slice(&31999u16.to_le_bytes());
        let crc = mavlink::calculate_crc(&f[1..HEADER + len], CRC_EXTRA_COMMAND_LONG);
        f[HEADER + len..HEADER + len + 2].copy_from_slice(&crc.to_le_bytes());
        signer.reseal(&mut f);
        let found = unknown_commands(&f);
        assert!(found.len() == 1 && found[0].signed && signer.signature_holds(&f), "{found:?}");
        // A corrupted CRC is not a command.
        let mut bad = relabelled(31999, false);
        let last = bad.len() - 1;
        bad[last] ^= 0xff;
        assert!(unknown_commands(&bad).is_empty());
    }

    #[test]
    fn the_ack_echoes_any_command_id_and_is_a_valid_frame() {
        let h = MavHeader { system_id: 1, component_id: 1, sequence: 0 };
        let f = ack_frame(h, 31999, MavResult::MAV_RESULT_UNSUPPORTED, (255, 190), to_frame, |_| {});
        let len = usize::from(f[1]);
        assert_eq!(message_id(&f), COMMAND_ACK_ID);
        assert!(crc_ok(&f, CRC_EXTRA_COMMAND_ACK));
        assert_eq!(u16::from_le_bytes([f[HEADER], f[HEADER + 1]]), 31999);
        assert_eq!(f[HEADER + 2], MavResult::MAV_RESULT_UNSUPPORTED as u8);
        assert!(len >= 3);
    }
}
