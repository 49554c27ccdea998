//! The ground station's end of one vehicle link on UDP: listens on a port (PX4 SITL style:
//! the vehicle sends to it), learns the vehicle's address from what it hears, sends as
//! sysid 255 / component 190, decodes telemetry and keeps link health. Thin: decoding is
//! `codec`, health is `health`.

use std::net::SocketAddr;

use mavlink::dialects::common::MavMessage;
use mavlink::{MavHeader, MavlinkReader, MavlinkVersion};
use tokio::net::UdpSocket;

use super::codec::{Telemetry, decode, to_frame};
use super::health::LinkHealth;

/// The ground station's MAVLink identity.
pub const GCS_SYSID: u8 = 255;
/// MAV_COMP_ID_MISSIONPLANNER, as ground stations use.
pub const GCS_COMPID: u8 = 190;
/// Largest datagram read.
const MAX_DATAGRAM: usize = 2048;

/// The HEARTBEAT a ground station sends (MAV_TYPE_GCS, no autopilot), at 1 Hz.
pub fn gcs_heartbeat() -> MavMessage {
    use mavlink::dialects::common::{HEARTBEAT_DATA, MavAutopilot, MavModeFlag, MavState, MavType};
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_GCS,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

/// One vehicle link.
pub struct GcsLink {
    socket: UdpSocket,
    vehicle: Option<SocketAddr>,
    expected_sysid: u8,
    sequence: u8,
    /// Health of the link.
    pub health: LinkHealth,
    /// Raw frames in both directions, with their Unix time \[µs\], when tapped (for a tlog).
    tap: Option<Vec<(u64, Vec<u8>)>>,
}

impl GcsLink {
    /// Listens on `addr` for the vehicle with system id `expected_sysid`.
    pub async fn bind(addr: SocketAddr, expected_sysid: u8) -> std::io::Result<Self> {
        Ok(Self {
            socket: UdpSocket::bind(addr).await?,
            vehicle: None,
            expected_sysid,
            sequence: 0,
            health: LinkHealth::default(),
            tap: None,
        })
    }

    /// Keeps every raw frame sent and received (drained by [`Self::take_tapped`]).
    pub fn tap(&mut self) {
        self.tap.get_or_insert_with(Vec::new);
    }

    /// The raw frames (datagrams) since the last call, in order, with their Unix time \[µs\].
    pub fn take_tapped(&mut self) -> Vec<(u64, Vec<u8>)> {
        self.tap.as_mut().map(std::mem::take).unwrap_or_default()
    }

    /// The local address.
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    /// Whether the vehicle has been heard (its address is known).
    pub fn connected(&self) -> bool {
        self.vehicle.is_some()
    }

    /// Sends `msg` to the vehicle (nothing before it has been heard). Returns whether sent.
    pub async fn send(&mut self, msg: &MavMessage) -> std::io::Result<bool> {
        let Some(to) = self.vehicle else { return Ok(false) };
        let header = MavHeader { system_id: u32::from(GCS_SYSID), component_id: GCS_COMPID, sequence: self.sequence };
        self.sequence = self.sequence.wrapping_add(1);
        let frame = to_frame(header, msg);
        self.socket.send_to(&frame, to).await?;
        if let Some(tap) = &mut self.tap {
            tap.push((super::tlog::unix_us(), frame));
        }
        Ok(true)
    }

    /// Everything that has arrived, decoded (non-blocking). Frames from other system ids are
    /// counted in `health.foreign` and dropped; undecodable datagrams in `health.rejected`.
    pub fn poll(&mut self, t: f64) -> Vec<(MavMessage, Telemetry)> {
        let mut out = Vec::new();
        let mut buf = [0u8; MAX_DATAGRAM];
        while let Ok((len, from)) = self.socket.try_recv_from(&mut buf) {
            if let Some(tap) = &mut self.tap {
                tap.push((super::tlog::unix_us(), buf[..len].to_vec()));
            }
            let mut reader = MavlinkReader::new(&buf[..len]);
            let mut any = false;
            while let Ok((h, msg)) = reader.read_message::<MavMessage>(MavlinkVersion::V2) {
                any = true;
                if h.system_id != u32::from(self.expected_sysid) {
                    self.health.foreign += 1;
                    continue;
                }
                self.vehicle = Some(from);
                self.health.heard(t, h.sequence);
                match decode(&msg) {
                    Ok(tel) => out.push((msg, tel)),
                    Err(_) => self.health.rejected += 1,
                }
            }
            if !any {
                self.health.rejected += 1;
            }
        }
        out
    }
}
