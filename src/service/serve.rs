//! `skyhose serve` (minimal, issue 6): one UDP link per vehicle, the control core at 100 Hz,
//! the offboard handshake (stream setpoints, then DO_SET_MODE OFFBOARD, repeated until the
//! heartbeat says so). Missions, arming, safety and the API are the service issue's.

use std::net::SocketAddr;
use std::time::Duration;

use super::core::{ControlCore, CoreError};
use super::handshake::OffboardHandshake;
use crate::config::Scenario;
use crate::link::codec::{Telemetry, px4_set_mode_offboard};
use crate::link::gcs::GcsLink;

/// The default control rate \[Hz\].
pub const DEFAULT_RATE: f64 = 100.0;

/// Where the vehicles are.
#[derive(Debug, Clone)]
pub struct ServeConfig {
    /// Local listening address per vehicle (the vehicle sends its telemetry there).
    pub listen: Vec<SocketAddr>,
    /// System id of vehicle 0; vehicle j is `first_sysid + j`.
    pub first_sysid: u8,
    /// Stop after this many seconds (none: until shutdown).
    pub duration: Option<f64>,
    /// Control rate \[Hz\] (setpoints sent per second per vehicle).
    pub rate: f64,
}

/// What a serve run did.
#[derive(Debug, Clone, Default)]
pub struct ServeReport {
    /// Control ticks run.
    pub ticks: usize,
    /// Telemetry messages fed to the estimator.
    pub telemetry: usize,
    /// Setpoints sent.
    pub setpoints: usize,
    /// Ticks whose commands were not finite and so were not sent.
    pub withheld: usize,
    /// Per vehicle: the ground time at which its heartbeat first reported OFFBOARD.
    pub offboard_at: Vec<Option<f64>>,
    /// Per vehicle: the ground time at which its link was first found silent (nothing heard
    /// for [`crate::link::health::SILENT_AFTER`]) after it had been heard.
    pub link_lost: Vec<Option<f64>>,
    /// When ground time 0 was.
    pub started: Option<std::time::Instant>,
}

/// Why serve stopped early.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// A socket failed.
    #[error("udp: {0}")]
    Io(#[from] std::io::Error),
    /// The control core failed.
    #[error(transparent)]
    Core(#[from] CoreError),
    /// The control rate is not usable.
    #[error("rate = {0}: must be finite, within 1..=1000 Hz")]
    Rate(f64),
    /// Configuration does not match the scenario.
    #[error("listen: {got} addresses for {want} vehicles")]
    Vehicles {
        /// Addresses given.
        got: usize,
        /// Vehicles in the scenario.
        want: usize,
    },
}

/// Runs the loop until `duration` or `shutdown`.
pub async fn serve(
    sc: &Scenario,
    cfg: ServeConfig,
    shutdown: impl std::future::Future<Output = ()>,
) -> Result<ServeReport, ServeError> {
    let n_q = sc.system.n_q();
    if cfg.listen.len() != n_q {
        return Err(ServeError::Vehicles { got: cfg.listen.len(), want: n_q });
    }
    if !(cfg.rate.is_finite() && (1.0..=1000.0).contains(&cfg.rate)) {
        return Err(ServeError::Rate(cfg.rate));
    }
    let mut core = ControlCore::new(sc)?;
    let mut links = Vec::with_capacity(n_q);
    for (j, addr) in cfg.listen.iter().enumerate() {
        links.push(GcsLink::bind(*addr, cfg.first_sysid.wrapping_add(j as u8)).await?);
    }
    let mut report = ServeReport { offboard_at: vec![None; n_q], link_lost: vec![None; n_q], ..Default::default() };
    let mut handshake = OffboardHandshake::new(n_q);
    let start = tokio::time::Instant::now();
    report.started = Some(start.into_std());
    let mut interval = tokio::time::interval(Duration::from_secs_f64(1.0 / cfg.rate));
    interval.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            _ = interval.tick() => {}
        }
        let t = start.elapsed().as_secs_f64();
        if cfg.duration.is_some_and(|d| t >= d) {
            break;
        }
        for (j, link) in links.iter_mut().enumerate() {
            for (_, tel) in link.poll(t) {
                if let Telemetry::Heartbeat { main_mode, .. } = tel {
                    handshake.heartbeat(j, main_mode, t);
                    if report.offboard_at[j].is_none() {
                        report.offboard_at[j] = handshake.offboard_at()[j];
                    }
                }
                core.ingest(j, &tel, t);
                report.telemetry += 1;
            }
        }
        for (j, link) in links.iter().enumerate() {
            if link.connected() && report.link_lost[j].is_none() && link.health.report(t).silent {
                report.link_lost[j] = Some(t);
                tracing::warn!(vehicle = j, t, "link lost: nothing heard for {} s", crate::link::health::SILENT_AFTER);
            }
        }
        if !links.iter().all(GcsLink::connected) {
            continue;
        }
        for (j, req) in core.timesync_requests(t, cfg.first_sysid) {
            links[j].send(&req).await?;
        }
        handshake.streaming(t);
        report.ticks += 1;
        let setpoints = match core.tick(t, cfg.first_sysid) {
            Ok(s) => s,
            // Withhold the setpoints: the vehicles fall back to their own failsafe.
            Err(CoreError::NonFinite(_)) => {
                report.withheld += 1;
                continue;
            }
            Err(e) => return Err(e.into()),
        };
        for (j, (link, sp)) in links.iter_mut().zip(&setpoints).enumerate() {
            if link.send(sp).await? {
                report.setpoints += 1;
            }
            if handshake.request_due(j, t) {
                link.send(&px4_set_mode_offboard(cfg.first_sysid.wrapping_add(j as u8))).await?;
            }
        }
    }
    Ok(report)
}
