//! The emulated fleet as MAVLink endpoints on UDP, PX4 SITL style: vehicle j has its own
//! socket (its own sequence numbers), sends its telemetry to a ground-station port
//! (default 127.0.0.1:14540 + j) and answers whoever talks to it. The plant runs in real
//! time at a fixed step; this task only moves bytes and time.

use std::net::SocketAddr;
use std::time::Duration;

use mavlink::dialects::common::MavMessage;
use mavlink::{MavHeader, MavlinkReader, MavlinkVersion};
use tokio::net::UdpSocket;

use super::Fleet;
use crate::link::codec::to_frame;
use crate::link::signing::{Refused, Signer};

/// PX4 SITL's first offboard-API port.
pub const DEFAULT_GCS_PORT_BASE: u16 = 14540;
/// Largest datagram read.
const MAX_DATAGRAM: usize = 2048;
/// How often the loop wakes to catch the plant up with the wall clock.
const TICK: Duration = Duration::from_millis(2);

/// Emulator settings.
#[derive(Debug, Clone)]
pub struct UdpConfig {
    /// Where each vehicle sends its telemetry.
    pub gcs: Vec<SocketAddr>,
    /// Plant step \[s\].
    pub dt: f64,
    /// Stop after this much simulated time (None: until shutdown).
    pub duration: Option<f64>,
    /// Fault: vehicle j's radio dies at simulated time t (it sends and hears nothing after;
    /// its own offboard-loss failsafe then holds and lands it).
    pub cut: Option<(usize, f64)>,
    /// MAVLink 2 signing key: every vehicle signs what it sends and refuses (drops, counts)
    /// unsigned or badly signed frames, as PX4 does with a key set.
    pub signing: Option<[u8; 32]>,
}

/// Counters of what the endpoints saw.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct UdpStats {
    /// Frames sent.
    pub sent: usize,
    /// Frames received and handled.
    pub received: usize,
    /// Datagrams that were not valid MAVLink 2 frames.
    pub rejected: usize,
    /// Frames refused for want of a signature (signing on).
    pub unsigned: usize,
    /// Frames refused for a signature that did not hold (another key, a replay).
    pub bad_signature: usize,
    /// When the configured link cut happened.
    pub cut_at: Option<std::time::Instant>,
}

struct Endpoint {
    socket: UdpSocket,
    gcs: SocketAddr,
    sequence: u8,
    signer: Option<Signer>,
}

impl Endpoint {
    async fn send(&mut self, sysid: u8, msg: &MavMessage, to: SocketAddr, stats: &mut UdpStats) {
        let header = MavHeader { system_id: u32::from(sysid), component_id: 1, sequence: self.sequence };
        self.sequence = self.sequence.wrapping_add(1);
        let frame = match &self.signer {
            Some(s) => s.frame(header, msg),
            None => to_frame(header, msg),
        };
        if self.socket.send_to(&frame, to).await.is_ok() {
            stats.sent += 1;
        }
    }

    /// COMMAND_ACK UNSUPPORTED, command id echoed, for each command in the datagram whose id
    /// the dialect does not know (as PX4 answers them), addressed to `sysid` or broadcast;
    /// with signing on, only to commands whose signature holds. Returns how many it answered.
    async fn answer_unknown(&mut self, sysid: u8, datagram: &[u8], to: SocketAddr, stats: &mut UdpStats) -> usize {
        let mut answered = 0;
        for c in crate::link::raw_command::unknown_commands(datagram) {
            if c.target_system != 0 && c.target_system != sysid {
                continue;
            }
            if let Some(s) = &self.signer {
                if !c.signed {
                    stats.unsigned += 1;
                    continue;
                }
                if !s.signature_holds(&datagram[c.span.0..c.span.1]) {
                    stats.bad_signature += 1;
                    continue;
                }
            }
            let header = MavHeader { system_id: u32::from(sysid), component_id: 1, sequence: self.sequence };
            self.sequence = self.sequence.wrapping_add(1);
            let result = mavlink::dialects::common::MavResult::MAV_RESULT_UNSUPPORTED;
            let frame = match &self.signer {
                Some(s) => crate::link::raw_command::ack_frame(
                    header,
                    c.command,
                    result,
                    c.from,
                    |h, m| s.frame(h, m),
                    |f| s.reseal(f),
                ),
                None => crate::link::raw_command::ack_frame(header, c.command, result, c.from, to_frame, |_| {}),
            };
            if self.socket.send_to(&frame, to).await.is_ok() {
                stats.sent += 1;
            }
            stats.received += 1;
            answered += 1;
        }
        answered
    }

    /// The frames of a datagram this vehicle accepts (signatures checked when signing is on).
    fn accept(&self, datagram: &[u8], stats: &mut UdpStats) -> Vec<(MavHeader, MavMessage)> {
        match &self.signer {
            Some(s) => {
                let (good, refused) = s.read(datagram);
                match refused {
                    Some((Refused::Unsigned, k)) => stats.unsigned += k,
                    Some((Refused::BadSignature, k)) => stats.bad_signature += k,
                    None => {}
                }
                good
            }
            None => {
                let mut reader = MavlinkReader::new(datagram);
                std::iter::from_fn(|| reader.read_message::<MavMessage>(MavlinkVersion::V2).ok()).collect()
            }
        }
    }
}

/// Binds one socket per vehicle on 127.0.0.1 (ephemeral ports) and returns their addresses.
pub async fn bind(gcs: &[SocketAddr]) -> std::io::Result<Vec<(UdpSocket, SocketAddr)>> {
    let mut out = Vec::new();
    for g in gcs {
        let s = UdpSocket::bind("127.0.0.1:0").await?;
        out.push((s, *g));
    }
    Ok(out)
}

/// Runs the fleet until `duration` or `shutdown` resolves; returns the counts and the fleet
/// as it ended (its true state, for tests).
pub async fn run(
    mut fleet: Fleet,
    cfg: UdpConfig,
    shutdown: impl std::future::Future<Output = ()>,
) -> std::io::Result<(UdpStats, Fleet)> {
    let mut endpoints: Vec<Endpoint> = bind(&cfg.gcs)
        .await?
        .into_iter()
        .enumerate()
        .map(|(j, (socket, gcs))| Endpoint {
            socket,
            gcs,
            sequence: 0,
            signer: cfg.signing.map(|k| Signer::new(k, j as u8)),
        })
        .collect();
    let mut stats = UdpStats::default();
    let start = tokio::time::Instant::now();
    let mut tick = tokio::time::interval(TICK);
    tokio::pin!(shutdown);
    let mut buf = vec![0u8; MAX_DATAGRAM];
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            _ = tick.tick() => {}
        }
        let dead = |j: usize, t: f64| cfg.cut.is_some_and(|(k, at)| k == j && t >= at);
        if stats.cut_at.is_none() && cfg.cut.is_some_and(|(k, _)| dead(k, fleet.time())) {
            stats.cut_at = Some(std::time::Instant::now());
        }
        // Incoming: every datagram waiting on every vehicle's socket.
        for (j, ep) in endpoints.iter_mut().enumerate() {
            while let Ok((len, from)) = ep.socket.try_recv_from(&mut buf) {
                if dead(j, fleet.time()) {
                    continue;
                }
                let refused_before = stats.unsigned + stats.bad_signature;
                let frames = ep.accept(&buf[..len], &mut stats);
                let refused = stats.unsigned + stats.bad_signature > refused_before;
                let sysid = fleet.autopilots()[j].sysid();
                let mut any = refused || ep.answer_unknown(sysid, &buf[..len], from, &mut stats).await > 0;
                for (h, msg) in frames {
                    any = true;
                    stats.received += 1;
                    let replies = fleet.receive(j, (h.system_id as u8, h.component_id), &msg);
                    for r in replies {
                        ep.send(sysid, &r, from, &mut stats).await;
                    }
                }
                if !any {
                    stats.rejected += 1;
                }
            }
        }
        // The plant catches up with the wall clock; telemetry goes out as it falls due.
        let target = start.elapsed().as_secs_f64();
        while fleet.time() + cfg.dt <= target {
            if !fleet.step(cfg.dt) {
                return Ok((stats, fleet));
            }
            for (j, msg) in fleet.telemetry() {
                if dead(j, fleet.time()) {
                    continue;
                }
                let sysid = fleet.autopilots()[j].sysid();
                let to = endpoints[j].gcs;
                endpoints[j].send(sysid, &msg, to, &mut stats).await;
            }
        }
        if cfg.duration.is_some_and(|d| fleet.time() >= d) {
            break;
        }
    }
    Ok((stats, fleet))
}
