//! `skyhose serve`: the minimal service loop over UDP, optionally with the emulated fleet.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use skyhose::config::Scenario;
use skyhose::config::vehicles::{VehicleEndpoint, VehiclesFile};
use skyhose::emulator::{Fleet as EmulatedFleet, udp};
use skyhose::link::profile::Profile;
use skyhose::service::{ServeConfig, serve};

/// Where the vehicles are: PX4 SITL style ports and sysids, or a vehicles file.
pub struct Fleet {
    /// Vehicle j on 127.0.0.1:(this + j).
    pub gcs_port_base: u16,
    /// Vehicle j has sysid (this + j).
    pub sysid_base: u8,
    /// A vehicles file, instead of the two above.
    pub vehicles: Option<PathBuf>,
    /// Their autopilot (a vehicles file's own profile wins).
    pub profile: Profile,
}

/// Runs `serve` until `duration` or Ctrl-C.
pub fn run(
    path: &Path,
    duration: Option<f64>,
    fleet: Fleet,
    emulate: bool,
    rate: f64,
    api: Option<SocketAddr>,
) -> Result<()> {
    let sc = Scenario::load(path)?;
    if let Some(d) = duration {
        if !(d.is_finite() && d > 0.0) {
            bail!("--duration {d}: must be finite and > 0");
        }
    }
    let n_q = sc.system.n_q();
    let (vehicles, profile) = match &fleet.vehicles {
        Some(file) => {
            let f = VehiclesFile::load(file).with_context(|| format!("--vehicles {}", file.display()))?;
            (f.vehicle, f.profile)
        }
        None => {
            let v = VehicleEndpoint::sitl(n_q, fleet.gcs_port_base, fleet.sysid_base).with_context(|| {
                format!(
                    "--gcs-port-base {} / --sysid-base {} for {n_q} vehicles: ports run past 65535 or ids past 255",
                    fleet.gcs_port_base, fleet.sysid_base
                )
            })?;
            (v, fleet.profile)
        }
    };
    if vehicles.len() != n_q {
        bail!("{} vehicles listed for the scenario's {n_q} quadrotors", vehicles.len());
    }
    if emulate && profile != Profile::Px4 {
        bail!("--profile {profile:?} with --emulate: the emulated vehicles are PX4-like");
    }
    let first_sysid = vehicles[0].sysid;
    if emulate && vehicles.iter().enumerate().any(|(j, v)| usize::from(v.sysid) != usize::from(first_sysid) + j) {
        bail!("--emulate needs consecutive system ids (the emulated vehicle j is sysid {first_sysid} + j)");
    }
    for (j, v) in vehicles.iter().enumerate() {
        println!("vehicle {j}: expecting sysid {} on udp {}", v.sysid, v.listen);
    }
    let listen: Vec<SocketAddr> = vehicles.iter().map(|v| v.listen).collect();
    let (status_tx, status_rx) = tokio::sync::watch::channel(skyhose::service::status::Status::default());
    let status = api.map(|_| std::sync::Arc::new(status_tx));
    let cfg = ServeConfig { vehicles, duration, rate, profile, status };
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
    let report = rt.block_on(async {
        let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
        let (api_stop_tx, api_stop_rx) = tokio::sync::oneshot::channel::<()>();
        let api_task = match api {
            Some(addr) => {
                let (listener, bound) =
                    skyhose::api::bind(addr).await.with_context(|| format!("--api {addr}: cannot listen"))?;
                println!("API on http://{bound}/api/v1/status");
                Some(tokio::spawn(skyhose::api::run(listener, status_rx, async {
                    let _ = api_stop_rx.await;
                })))
            }
            None => None,
        };
        let emulator = emulate.then(|| {
            let fleet =
                EmulatedFleet::new(&sc.plant, sc.initial.clone(), first_sysid, skyhose::control::DEFAULT_THRUST_FACTOR);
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
        let _ = api_stop_tx.send(());
        if let Some(t) = api_task {
            let _ = t.await;
        }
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
        anyhow::Ok(report?)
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
