//! Forwarding for observers (QGroundControl, MAVProxy, a logger) beside the service, as
//! mavlink-router or MAVProxy's `--out` do: every frame each vehicle sends is forwarded
//! unchanged (its own sysid, its signature if it has one), with the service's GCS heartbeat
//! at 1 Hz, to each configured endpoint: `udp:HOST:PORT` (sent to; what QGroundControl
//! listens on, 14550) or `tcpin:HOST:PORT` (listened on; observers connect).
//!
//! What observers send is read and sorted ([`sort`]): parameter reads are passed on to the
//! vehicle (so a ground station can load the parameter list); anything that would change a
//! vehicle (commands, mode changes, setpoints, parameter writes, missions) is refused,
//! counted and logged, and commands get a COMMAND_ACK DENIED from the vehicle they named,
//! unless the endpoint allows commands. Messages passed on are sent by the service's own
//! link, so MAVLink signing stays on the vehicle side.

use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use mavlink::dialects::common::{COMMAND_ACK_DATA, MavMessage, MavResult};
use mavlink::{MavHeader, Message};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::sync::{broadcast, mpsc};

use super::codec::to_frame;
use super::gcs::{GCS_COMPID, GCS_SYSID, gcs_heartbeat};

/// Frames waiting to be forwarded (about a second of a big team's telemetry); beyond, they
/// are dropped and counted rather than delay anything.
pub const FORWARD_CAPACITY: usize = 4096;

/// Where observers are.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum Endpoint {
    /// Frames are sent to this address (and replies read from it).
    Udp(SocketAddr),
    /// Observers connect here.
    TcpListen(SocketAddr),
}

impl std::str::FromStr for Endpoint {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (kind, addr) =
            s.split_once(':').ok_or_else(|| format!("{s:?}: expected udp:HOST:PORT or tcpin:HOST:PORT"))?;
        if !matches!(kind, "udp" | "udpout" | "tcpin") {
            return Err(format!("{s:?}: {kind:?} is not udp or tcpin"));
        }
        let addr: SocketAddr = addr.parse().map_err(|e| format!("{s:?}: {addr:?} is not HOST:PORT ({e})"))?;
        Ok(if kind == "tcpin" { Endpoint::TcpListen(addr) } else { Endpoint::Udp(addr) })
    }
}

impl std::fmt::Display for Endpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Endpoint::Udp(a) => write!(f, "udp:{a}"),
            Endpoint::TcpListen(a) => write!(f, "tcpin:{a}"),
        }
    }
}

/// One forwarding endpoint as configured (`[[forward]]`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ForwardSpec {
    /// Where.
    pub endpoint: Endpoint,
    /// Pass the observers' commands on to the vehicles (default: refuse them).
    pub allow_commands: bool,
}

/// What became of a message from an observer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sorted {
    /// Passed on to vehicle `target` (0: every vehicle).
    Pass(u8),
    /// Refused: it would change vehicle `target`.
    Refuse(u8),
    /// Not for a vehicle (a heartbeat, a message without a target): dropped.
    Ignore,
}

/// Sorts one message from an observer.
pub fn sort(msg: &MavMessage, allow_commands: bool) -> Sorted {
    let Some(target) = msg.target_system_id() else { return Sorted::Ignore };
    match msg {
        MavMessage::HEARTBEAT(_) => Sorted::Ignore,
        MavMessage::PARAM_REQUEST_LIST(_) | MavMessage::PARAM_REQUEST_READ(_) => Sorted::Pass(target),
        _ if allow_commands => Sorted::Pass(target),
        _ => Sorted::Refuse(target),
    }
}

/// Counters of one endpoint.
#[derive(Debug, Default)]
pub struct ForwardCounters {
    /// Frames forwarded to it.
    pub forwarded: AtomicU64,
    /// Frames dropped (the queue was full, or sending failed).
    pub dropped: AtomicU64,
    /// Messages its observers sent.
    pub heard: AtomicU64,
    /// Of those, refused.
    pub refused: AtomicU64,
    /// Of those, passed on to a vehicle.
    pub passed: AtomicU64,
    /// Observers connected now (TCP) or heard from (UDP: 0 or 1).
    pub observers: AtomicU64,
}

/// What the status says of one endpoint.
#[derive(Debug, Clone, PartialEq, serde::Serialize, utoipa::ToSchema)]
pub struct ForwardStatus {
    /// The endpoint (`udp:HOST:PORT` or `tcpin:HOST:PORT`).
    pub endpoint: String,
    /// Whether observers' commands are passed on.
    pub allow_commands: bool,
    /// Frames forwarded.
    pub forwarded: u64,
    /// Frames dropped.
    pub dropped: u64,
    /// Messages heard from observers.
    pub heard: u64,
    /// Refused (they would have changed a vehicle).
    pub refused: u64,
    /// Passed on to a vehicle.
    pub passed: u64,
    /// Observers connected (TCP) or heard from (UDP).
    pub observers: u64,
}

/// The forwarder the service runs: frames in, observers' accepted messages out.
pub struct Forwarder {
    /// Where the vehicle links put every frame they receive.
    pub frames: mpsc::Sender<Arc<[u8]>>,
    /// Messages from observers to pass on: (target sysid, message).
    pub passed: mpsc::Receiver<(u8, MavMessage)>,
    counters: Vec<(ForwardSpec, Arc<ForwardCounters>)>,
}

impl Forwarder {
    /// Starts the endpoints of `specs` on `runtime` (the service's, not the control thread's).
    pub async fn start(specs: &[ForwardSpec], runtime: &tokio::runtime::Handle) -> std::io::Result<Self> {
        let (frames, mut inbound) = mpsc::channel::<Arc<[u8]>>(FORWARD_CAPACITY);
        let (passed_tx, passed) = mpsc::channel(256);
        let (fan, _) = broadcast::channel::<Arc<[u8]>>(FORWARD_CAPACITY);
        let mut counters = Vec::new();
        for spec in specs {
            let c = Arc::new(ForwardCounters::default());
            counters.push((spec.clone(), c.clone()));
            let (rx, tx, spec) = (fan.subscribe(), passed_tx.clone(), spec.clone());
            match spec.endpoint {
                Endpoint::Udp(to) => {
                    let socket = tokio::net::UdpSocket::bind(if to.is_ipv4() { "0.0.0.0:0" } else { "[::]:0" }).await?;
                    runtime.spawn(udp_endpoint(socket, to, spec.allow_commands, rx, tx, c));
                }
                Endpoint::TcpListen(at) => {
                    let listener = tokio::net::TcpListener::bind(at).await?;
                    runtime.spawn(tcp_endpoint(listener, spec.allow_commands, fan.clone(), tx, c));
                }
            }
        }
        // The hub: frames from the links, and the GCS heartbeat at 1 Hz, to every endpoint.
        let hub = fan.clone();
        runtime.spawn(async move {
            let mut beat = tokio::time::interval(std::time::Duration::from_secs(1));
            let mut sequence = 0u8;
            loop {
                tokio::select! {
                    frame = inbound.recv() => match frame {
                        Some(f) => { let _ = hub.send(f); }
                        None => break,
                    },
                    _ = beat.tick() => {
                        let header = MavHeader { system_id: u32::from(GCS_SYSID), component_id: GCS_COMPID, sequence };
                        sequence = sequence.wrapping_add(1);
                        let _ = hub.send(to_frame(header, &gcs_heartbeat()).into());
                    }
                }
            }
        });
        Ok(Self { frames, passed, counters })
    }

    /// Each endpoint's figures now.
    pub fn status(&self) -> Vec<ForwardStatus> {
        self.counters
            .iter()
            .map(|(spec, c)| ForwardStatus {
                endpoint: spec.endpoint.to_string(),
                allow_commands: spec.allow_commands,
                forwarded: c.forwarded.load(Ordering::Relaxed),
                dropped: c.dropped.load(Ordering::Relaxed),
                heard: c.heard.load(Ordering::Relaxed),
                refused: c.refused.load(Ordering::Relaxed),
                passed: c.passed.load(Ordering::Relaxed),
                observers: c.observers.load(Ordering::Relaxed),
            })
            .collect()
    }
}

/// Reads the frames of `bytes` from an observer: passes, refuses (a DENIED answer for
/// commands, returned to be sent back) or ignores each.
fn from_observer(
    bytes: &[u8],
    allow_commands: bool,
    passed: &mpsc::Sender<(u8, MavMessage)>,
    c: &ForwardCounters,
) -> Vec<Vec<u8>> {
    let mut replies = Vec::new();
    let mut reader = mavlink::MavlinkReader::new(bytes);
    while let Ok((header, msg)) = reader.read_message::<MavMessage>(mavlink::MavlinkVersion::V2) {
        c.heard.fetch_add(1, Ordering::Relaxed);
        match sort(&msg, allow_commands) {
            Sorted::Pass(target) => {
                if passed.try_send((target, msg)).is_ok() {
                    c.passed.fetch_add(1, Ordering::Relaxed);
                } else {
                    c.dropped.fetch_add(1, Ordering::Relaxed);
                }
            }
            Sorted::Refuse(target) => {
                let n = c.refused.fetch_add(1, Ordering::Relaxed);
                if n < 10 || n.is_power_of_two() {
                    tracing::warn!(
                        observer_sysid = header.system_id,
                        target,
                        message = msg.message_name(),
                        "observer's message refused ({} so far): forwarding endpoints do not pass commands unless allow_commands",
                        n + 1
                    );
                }
                let command = match &msg {
                    MavMessage::COMMAND_LONG(m) => Some(m.command),
                    MavMessage::COMMAND_INT(m) => Some(m.command),
                    _ => None,
                };
                if let Some(command) = command {
                    let ack = MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
                        command,
                        result: MavResult::MAV_RESULT_DENIED,
                        target_system: header.system_id as u8,
                        target_component: header.component_id,
                        ..Default::default()
                    });
                    let from = MavHeader { system_id: u32::from(target.max(1)), component_id: 1, sequence: 0 };
                    replies.push(to_frame(from, &ack));
                }
            }
            Sorted::Ignore => {}
        }
    }
    replies
}

async fn udp_endpoint(
    socket: tokio::net::UdpSocket,
    to: SocketAddr,
    allow_commands: bool,
    mut frames: broadcast::Receiver<Arc<[u8]>>,
    passed: mpsc::Sender<(u8, MavMessage)>,
    c: Arc<ForwardCounters>,
) {
    let mut buf = vec![0u8; 2048];
    loop {
        tokio::select! {
            f = frames.recv() => match f {
                Ok(f) => match socket.send_to(&f, to).await {
                    Ok(_) => { c.forwarded.fetch_add(1, Ordering::Relaxed); }
                    Err(_) => { c.dropped.fetch_add(1, Ordering::Relaxed); }
                },
                Err(broadcast::error::RecvError::Lagged(k)) => { c.dropped.fetch_add(k, Ordering::Relaxed); }
                Err(broadcast::error::RecvError::Closed) => break,
            },
            r = socket.recv_from(&mut buf) => if let Ok((len, from)) = r {
                c.observers.store(1, Ordering::Relaxed);
                for reply in from_observer(&buf[..len], allow_commands, &passed, &c) {
                    let _ = socket.send_to(&reply, from).await;
                }
            },
        }
    }
}

async fn tcp_endpoint(
    listener: tokio::net::TcpListener,
    allow_commands: bool,
    fan: broadcast::Sender<Arc<[u8]>>,
    passed: mpsc::Sender<(u8, MavMessage)>,
    c: Arc<ForwardCounters>,
) {
    while let Ok((stream, _)) = listener.accept().await {
        let (mut frames, passed, c) = (fan.subscribe(), passed.clone(), c.clone());
        tokio::spawn(async move {
            c.observers.fetch_add(1, Ordering::Relaxed);
            let (mut rd, mut wr) = stream.into_split();
            let mut buf = vec![0u8; 4096];
            let mut pending: Vec<u8> = Vec::new();
            loop {
                tokio::select! {
                    f = frames.recv() => match f {
                        Ok(f) => {
                            if wr.write_all(&f).await.is_err() { break; }
                            c.forwarded.fetch_add(1, Ordering::Relaxed);
                        }
                        Err(broadcast::error::RecvError::Lagged(k)) => { c.dropped.fetch_add(k, Ordering::Relaxed); }
                        Err(broadcast::error::RecvError::Closed) => break,
                    },
                    r = rd.read(&mut buf) => match r {
                        Ok(0) | Err(_) => break,
                        Ok(len) => {
                            pending.extend_from_slice(&buf[..len]);
                            let whole = super::raw_command::whole_frames(&pending);
                            let replies = from_observer(&pending[..whole], allow_commands, &passed, &c);
                            pending.drain(..whole);
                            if pending.len() > 64 * 1024 {
                                pending.clear();
                            }
                            for reply in replies {
                                if wr.write_all(&reply).await.is_err() { break; }
                            }
                        }
                    },
                }
            }
            c.observers.fetch_sub(1, Ordering::Relaxed);
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::{COMMAND_LONG_DATA, PARAM_REQUEST_LIST_DATA, PARAM_SET_DATA};

    #[test]
    fn endpoints_parse_and_observer_messages_are_sorted() {
        assert_eq!("udp:127.0.0.1:14550".parse::<Endpoint>(), Ok(Endpoint::Udp("127.0.0.1:14550".parse().unwrap())));
        assert!(matches!("tcpin:0.0.0.0:5760".parse::<Endpoint>(), Ok(Endpoint::TcpListen(_))));
        assert!("serial:/dev/ttyUSB0".parse::<Endpoint>().unwrap_err().contains("not udp or tcpin"));
        assert!("udp:nowhere".parse::<Endpoint>().unwrap_err().contains("HOST:PORT"));
        let arm = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA { target_system: 2, ..Default::default() });
        let list = MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA { target_system: 1, ..Default::default() });
        let set = MavMessage::PARAM_SET(PARAM_SET_DATA { target_system: 1, ..Default::default() });
        assert_eq!((sort(&arm, false), sort(&arm, true)), (Sorted::Refuse(2), Sorted::Pass(2)));
        assert_eq!(
            (sort(&list, false), sort(&set, false), sort(&set, true)),
            (Sorted::Pass(1), Sorted::Refuse(1), Sorted::Pass(1))
        );
        assert_eq!(sort(&gcs_heartbeat(), true), Sorted::Ignore);
    }
}
