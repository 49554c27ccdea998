//! `skyhose serve`: the minimal service loop over UDP, optionally with the emulated fleet.

use std::net::SocketAddr;
use std::path::Path;

use anyhow::{Context, Result, bail};
use skyhose::config::Scenario;
use skyhose::emulator::{Fleet, udp};
use skyhose::link::profile::Profile;
use skyhose::service::{ServeConfig, serve};

/// Runs `serve` until `duration` or Ctrl-C.
pub fn run(
    path: &Path,
    duration: Option<f64>,
    gcs_port_base: u16,
    sysid_base: u8,
    emulate: bool,
    profile: Profile,
    rate: f64,
) -> Result<()> {
    if emulate && profile != Profile::Px4 {
        bail!("--profile {profile:?} with --emulate: the emulated vehicles are PX4-like");
    }
    let sc = Scenario::load(path)?;
    if let Some(d) = duration {
        if !(d.is_finite() && d > 0.0) {
            bail!("--duration {d}: must be finite and > 0");
        }
    }
    let n_q = sc.system.n_q();
    let listen: Vec<SocketAddr> = (0..n_q)
        .map(|j| {
            let port = gcs_port_base.checked_add(j as u16).context("--gcs-port-base: ports run past 65535")?;
            Ok(SocketAddr::from(([127, 0, 0, 1], port)))
        })
        .collect::<Result<_>>()?;
    for (j, a) in listen.iter().enumerate() {
        println!("vehicle {j}: expecting sysid {} on udp {a}", sysid_base as usize + j);
    }
    let cfg = ServeConfig { listen: listen.clone(), first_sysid: sysid_base, duration, rate, profile };
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
    let report = rt.block_on(async {
        let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
        let emulator = emulate.then(|| {
            let fleet = Fleet::new(&sc.plant, sc.initial.clone(), sysid_base, skyhose::control::DEFAULT_THRUST_FACTOR);
            let emu = udp::UdpConfig { gcs: listen.clone(), dt: sc.run.dt, duration: None, cut: None };
            tokio::spawn(udp::run(fleet, emu, async {
                let _ = stop_rx.await;
            }))
        });
        let ctrl_c = async {
            let _ = tokio::signal::ctrl_c().await;
        };
        let report = serve(&sc, cfg, ctrl_c).await;
        let _ = stop_tx.send(());
        if let Some(handle) = emulator {
            if let Ok(Ok((stats, fleet))) = handle.await {
                let d = sc.trajectory.as_ref().and_then(|t| t.sample(&sc.system, fleet.time()).ok());
                if let Some(d) = d {
                    let err = (fleet.state().x0 - d.x[0]).norm();
                    println!(
                        "emulator: {} frames sent, {} received; true |x0 - x0d| = {err:.3e} m",
                        stats.sent, stats.received
                    );
                }
            }
        }
        report
    })?;
    println!(
        "serve stopped: {} ticks ({} withheld: non-finite), {} telemetry messages, {} setpoints, OFFBOARD at {:?}",
        report.ticks, report.withheld, report.telemetry, report.setpoints, report.offboard_at
    );
    for (j, (mode, armed)) in report.modes.iter().enumerate() {
        let acked = report.commands[j].len();
        println!(
            "vehicle {j}: mode {mode:?}, armed {armed:?}, {acked} commands ended; link lost at {:?}",
            report.link_lost[j]
        );
    }
    Ok(())
}
