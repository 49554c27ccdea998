//! The ground station's end of one vehicle link on UDP: listens on a port (PX4 SITL style:
//! the vehicle sends to it), learns the vehicle's address from what it hears, sends as
//! sysid 255 / component 190, decodes telemetry and keeps link health. Its own task receives
//! the datagrams as they arrive, stamps them and queues them ([`DATAGRAM_CAPACITY`]) for the
//! control task, so arrival times do not wait for the control tick. Thin: decoding is
//! `codec`, health is `health`.

use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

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
/// Datagrams that may wait for the control task, per link (~5 s of a vehicle's telemetry).
pub const DATAGRAM_CAPACITY: usize = 1024;

/// A datagram as it arrived.
struct Datagram {
    at: Instant,
    unix_us: u64,
    from: SocketAddr,
    bytes: Vec<u8>,
}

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

impl Datagram {
    /// `bytes` from `from`, received now; also put on the observers' forwarder, if one is set
    /// (full: the observers lose it, counted there; the vehicle link does not wait).
    fn arrived(
        bytes: &[u8],
        from: SocketAddr,
        forward: &std::sync::OnceLock<tokio::sync::mpsc::Sender<Arc<[u8]>>>,
    ) -> Self {
        if let Some(f) = forward.get() {
            let _ = f.try_send(bytes.into());
        }
        Self { at: Instant::now(), unix_us: super::tlog::unix_us(), from, bytes: bytes.to_vec() }
    }
}

/// One vehicle link.
pub struct GcsLink {
    socket: Arc<UdpSocket>,
    /// The same socket, read by [`GcsLink::poll`] itself with a system call of its own
    /// (tokio's reads answer from the readiness its reactor last saw, which a loop that has
    /// not yielded has not updated); non-blocking, as tokio left it.
    direct: Option<std::net::UdpSocket>,
    inbound: tokio::sync::mpsc::Receiver<Datagram>,
    receiver: tokio::task::JoinHandle<()>,
    /// Datagrams the receiving task dropped (the queue was full).
    overflow: Arc<AtomicU64>,
    vehicle: Option<SocketAddr>,
    expected_sysid: u8,
    sequence: u8,
    /// Health of the link.
    pub health: LinkHealth,
    /// Raw frames in both directions, with their Unix time \[µs\], when tapped (for a tlog).
    tap: Option<Vec<(u64, Vec<u8>)>>,
    /// MAVLink 2 signing: outgoing frames signed, unsigned or badly signed ones refused.
    signer: Option<super::signing::Signer>,
    /// Where the receiving task also puts every datagram, unchanged, for observers.
    forward: Arc<std::sync::OnceLock<tokio::sync::mpsc::Sender<Arc<[u8]>>>>,
}

impl GcsLink {
    /// Listens on `addr` for the vehicle with system id `expected_sysid`.
    pub async fn bind(addr: SocketAddr, expected_sysid: u8) -> std::io::Result<Self> {
        let socket = Arc::new(UdpSocket::bind(addr).await?);
        let (tx, inbound) = tokio::sync::mpsc::channel(DATAGRAM_CAPACITY);
        let overflow = Arc::new(AtomicU64::new(0));
        let forward: Arc<std::sync::OnceLock<tokio::sync::mpsc::Sender<Arc<[u8]>>>> = Arc::default();
        let receiver = tokio::spawn({
            let (socket, overflow, forward) = (socket.clone(), overflow.clone(), forward.clone());
            async move {
                let mut buf = [0u8; MAX_DATAGRAM];
                // Ends with the link: dropped, it aborts this task.
                while let Ok((len, from)) = socket.recv_from(&mut buf).await {
                    let d = Datagram::arrived(&buf[..len], from, &forward);
                    if let Err(tokio::sync::mpsc::error::TrySendError::Full(_)) = tx.try_send(d) {
                        overflow.fetch_add(1, Ordering::Relaxed);
                    }
                }
            }
        });
        #[cfg(unix)]
        let direct = {
            use std::os::fd::AsFd;
            socket.as_fd().try_clone_to_owned().ok().map(std::net::UdpSocket::from)
        };
        #[cfg(not(unix))]
        let direct = None;
        Ok(Self {
            socket,
            direct,
            inbound,
            receiver,
            overflow,
            vehicle: None,
            expected_sysid,
            sequence: 0,
            health: LinkHealth::default(),
            tap: None,
            signer: None,
            forward,
        })
    }

    /// Every datagram the vehicle sends is also put, unchanged, on `to` (the observers'
    /// forwarder), from its arrival on; set once.
    pub fn forward_to(&self, to: tokio::sync::mpsc::Sender<Arc<[u8]>>) {
        let _ = self.forward.set(to);
    }

    /// Requires MAVLink 2 signing with `key` both ways from now on (this link's id `link_id`).
    pub fn require_signing(&mut self, key: [u8; 32], link_id: u8) {
        self.signer = Some(super::signing::Signer::new(key, link_id));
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
        let frame = match &self.signer {
            Some(s) => s.frame(header, msg),
            None => to_frame(header, msg),
        };
        self.socket.send_to(&frame, to).await?;
        if let Some(tap) = &mut self.tap {
            tap.push((super::tlog::unix_us(), frame));
        }
        Ok(true)
    }

    /// Everything that has arrived, decoded (non-blocking), with its arrival on the ground
    /// clock (`t` being now). Frames from other system ids are counted in `health.foreign`
    /// and dropped; undecodable datagrams in `health.rejected`; with signing required,
    /// unsigned and badly signed frames in `health.unsigned` and `health.bad_signature`.
    ///
    /// The datagrams still in the socket are read here too, after the receiving task's: that
    /// task shares the caller's runtime, and after a long tick it has not run since they
    /// came, so without them a stalled loop would judge its own silence a lost link.
    pub fn poll(&mut self, t: f64) -> Vec<(f64, MavMessage, Telemetry)> {
        let mut out = Vec::new();
        let mut waiting: Vec<Datagram> = std::iter::from_fn(|| self.inbound.try_recv().ok()).collect();
        let mut buf = [0u8; MAX_DATAGRAM];
        while let Some(Ok((len, from))) = self.direct.as_ref().map(|s| s.recv_from(&mut buf)) {
            waiting.push(Datagram::arrived(&buf[..len], from, &self.forward));
        }
        let now = Instant::now();
        for d in waiting {
            let arrival = t - now.saturating_duration_since(d.at).as_secs_f64();
            if let Some(tap) = &mut self.tap {
                tap.push((d.unix_us, d.bytes.clone()));
            }
            let frames: Vec<(MavHeader, MavMessage)> = match &self.signer {
                Some(s) => {
                    let (good, refused) = s.read(&d.bytes);
                    match refused {
                        Some((super::signing::Refused::Unsigned, k)) => self.health.unsigned += k as u64,
                        Some((super::signing::Refused::BadSignature, k)) => self.health.bad_signature += k as u64,
                        None => {}
                    }
                    if refused.is_some() && good.is_empty() {
                        continue;
                    }
                    good
                }
                None => {
                    let mut reader = MavlinkReader::new(&d.bytes[..]);
                    std::iter::from_fn(|| reader.read_message::<MavMessage>(MavlinkVersion::V2).ok()).collect()
                }
            };
            let mut any = false;
            for (h, msg) in frames {
                any = true;
                if h.system_id != u32::from(self.expected_sysid) {
                    self.health.foreign += 1;
                    continue;
                }
                self.vehicle = Some(d.from);
                self.health.heard(arrival, h.sequence);
                match decode(&msg) {
                    Ok(tel) => out.push((arrival, msg, tel)),
                    Err(_) => self.health.rejected += 1,
                }
            }
            if !any {
                self.health.rejected += 1;
            }
        }
        out
    }

    /// Datagrams dropped because the control task fell behind.
    pub fn overflow(&self) -> u64 {
        self.overflow.load(Ordering::Relaxed)
    }
}

impl Drop for GcsLink {
    fn drop(&mut self) {
        self.receiver.abort();
    }
}
