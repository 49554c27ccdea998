//! `skyhose serve`: the minimal service loop over UDP, optionally with the emulated fleet.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};

/// `println!` that ignores a closed stdout (a parent that stopped reading must not make the
/// service panic while it stops: found by heaptrack, the end-of-run summary panicking).
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

use anyhow::{Context, Result, bail};
use skyhose::config::Scenario;
use skyhose::config::service::{DEFAULT_PATH, FleetStart, ServiceConfig};
use skyhose::config::vehicles::{VehicleEndpoint, VehiclesFile};
use skyhose::emulator::{Fleet as EmulatedFleet, udp};
use skyhose::link::profile::Profile;
use skyhose::service::ServeConfig;
use skyhose::service::serve::serve_on_control_thread;

/// `skyhose serve`: with no arguments, what configs/default.toml says (the emulated fleet of
/// the paper's setpoint system and the API on 127.0.0.1:8080); with `--config FILE`, that
/// file; with only flags (`--scenario` …), those. Flags override the file.
#[derive(clap::Args, Debug)]
pub struct ServeArgs {
    /// The service's configuration file (default: configs/default.toml when no --scenario).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Scenario TOML file (system, formation, trajectory and plant step).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Stop after this many seconds (default: until Ctrl-C).
    #[arg(long)]
    duration: Option<f64>,
    /// Vehicle j's link is 127.0.0.1:(this + j), the ground side, PX4 SITL style [default: 14540].
    #[arg(long)]
    gcs_port_base: Option<u16>,
    /// System id of vehicle 0 (vehicle j is this + j) [default: 1].
    #[arg(long)]
    sysid_base: Option<u8>,
    /// Also run the emulated fleet in-process (no hardware or SITL needed).
    #[arg(long)]
    emulate: bool,
    /// The vehicles' autopilot: px4, or ardupilot (needs GUID_OPTIONS = 8 on the vehicles).
    #[arg(long)]
    profile: Option<Profile>,
    /// A vehicles file (`[[vehicle]] listen = "HOST:PORT", sysid = N`, and `profile`)
    /// instead of the PX4 SITL ports; see configs/px4-fleet.example.toml.
    #[arg(long)]
    vehicles: Option<PathBuf>,
    /// Serve the REST API here (e.g. 127.0.0.1:8080; port 0 picks a free one).
    #[arg(long)]
    api: Option<SocketAddr>,
    /// Control rate [Hz] [default: 100].
    #[arg(long)]
    rate: Option<f64>,
    /// The control thread on SCHED_FIFO at this priority (1..=99; needs CAP_SYS_NICE or
    /// root); 0: the normal scheduler [default: the file's `[control] realtime_priority`, 50].
    #[arg(long)]
    realtime_priority: Option<u8>,
    /// Write a .tlog of all MAVLink traffic here (8-byte big-endian µs + raw frame, both ways).
    #[arg(long)]
    tlog: Option<PathBuf>,
    /// Write the structured journal here (JSON lines: each tick's estimate, desired state and
    /// commands; events).
    #[arg(long)]
    journal: Option<PathBuf>,
    /// The bearer token the API's commands need (default: the file's, else one generated and
    /// printed at start).
    #[arg(long)]
    token: Option<String>,
    /// Where the emulated fleet starts: air (hovering, taken on the LQR at once) or ground
    /// (disarmed, the hose on the ground; fly it with a mission).
    #[arg(long)]
    start: Option<String>,
    /// Fault injection (tests): cut the emulated vehicle J's link at S seconds, as "J:S".
    #[arg(long, hide = true)]
    emulate_cut: Option<String>,
}

impl ServeArgs {
    /// The configuration these arguments select.
    pub fn resolve(mut self) -> Result<(ServiceConfig, Option<(usize, f64)>)> {
        let cut = match self.emulate_cut.take() {
            None => None,
            Some(s) => {
                let parsed = s.split_once(':').and_then(|(j, t)| Some((j.parse().ok()?, t.parse().ok()?)));
                Some(parsed.with_context(|| format!("--emulate-cut {s:?}: expected VEHICLE:SECONDS"))?)
            }
        };
        Ok((self.resolve_config()?, cut))
    }

    fn resolve_config(self) -> Result<ServiceConfig> {
        let from_file = |path: &Path| ServiceConfig::load(path).with_context(|| format!("--config {}", path.display()));
        let mut c = match (&self.config, &self.scenario) {
            (Some(file), _) => from_file(file)?,
            (None, Some(s)) => ServiceConfig::for_scenario(s.clone()),
            (None, None) => from_file(Path::new(DEFAULT_PATH)).context(
                "no --scenario, and configs/default.toml is not here: run from the repository, or pass --config",
            )?,
        };
        if let Some(s) = self.scenario {
            c.scenario = s;
        }
        c.duration = self.duration.or(c.duration);
        c.gcs_port_base = self.gcs_port_base.unwrap_or(c.gcs_port_base);
        c.sysid_base = self.sysid_base.unwrap_or(c.sysid_base);
        c.emulate |= self.emulate;
        c.profile = self.profile.unwrap_or(c.profile);
        if self.vehicles.is_some() {
            c.vehicles = self.vehicles;
        }
        if let Some(a) = self.api {
            // Reads need the token beyond loopback, as for the file's own address.
            c.read_limits.reads_need_token = !a.ip().is_loopback();
        }
        c.api = self.api.or(c.api);
        c.rate = self.rate.unwrap_or(c.rate);
        c.realtime_priority = self.realtime_priority.unwrap_or(c.realtime_priority);
        if self.tlog.is_some() {
            c.tlog = self.tlog;
        }
        if self.journal.is_some() {
            c.journal = self.journal;
        }
        if self.token.is_some() {
            c.token = self.token;
        }
        match self.start.as_deref() {
            None => {}
            Some("air") => (c.start, c.engage) = (FleetStart::Air, true),
            Some("ground") => (c.start, c.engage) = (FleetStart::Ground, false),
            Some(other) => bail!("--start {other:?}: air or ground"),
        }
        c.validate()?;
        Ok(c)
    }
}

/// Runs `serve` until its duration or Ctrl-C.
pub fn run(args: ServeArgs) -> Result<()> {
    let (c, cut) = args.resolve()?;
    let (path, duration, emulate, rate, api) = (&c.scenario, c.duration, c.emulate, c.rate, c.api);
    // (`resolve` validated the duration and the rate.)
    let sc = Scenario::load(path)?;
    let n_q = sc.system.n_q();
    let (vehicles, profile) = match &c.vehicles {
        Some(file) => {
            let f = VehiclesFile::load(file).with_context(|| format!("--vehicles {}", file.display()))?;
            (f.vehicle, f.profile)
        }
        None => {
            let v = VehicleEndpoint::sitl(n_q, c.gcs_port_base, c.sysid_base).with_context(|| {
                format!(
                    "--gcs-port-base {} / --sysid-base {} for {n_q} vehicles: ports run past 65535 or ids past 255",
                    c.gcs_port_base, c.sysid_base
                )
            })?;
            (v, c.profile)
        }
    };
    if !c.emulated_vehicles.is_empty() && !emulate {
        bail!("[[fleet.vehicle]] describes emulated vehicles; a real fleet's come from --vehicles or the SITL ports");
    }
    // A mixed emulated team: each vehicle's own autopilot.
    let profiles: Vec<Profile> = c.emulated_vehicles.iter().map(|v| v.kind.profile(profile)).collect();
    if vehicles.len() != n_q {
        bail!("{} vehicles listed for the scenario's {n_q} quadrotors", vehicles.len());
    }
    let first_sysid = vehicles[0].sysid;
    if emulate && vehicles.iter().enumerate().any(|(j, v)| usize::from(v.sysid) != usize::from(first_sysid) + j) {
        bail!("--emulate needs consecutive system ids (the emulated vehicle j is sysid {first_sysid} + j)");
    }
    for (j, v) in vehicles.iter().enumerate() {
        say!("vehicle {j}: expecting sysid {} on udp {}", v.sysid, v.listen);
    }
    let listen: Vec<SocketAddr> = vehicles.iter().map(|v| v.listen).collect();
    let (status_tx, status_rx) = tokio::sync::watch::channel(skyhose::api::Published::default());
    let status = api.map(|_| std::sync::Arc::new(status_tx));
    let (command_tx, command_rx) = tokio::sync::mpsc::channel(skyhose::service::serve::COMMAND_CAPACITY);
    let token: std::sync::Arc<str> = match &c.token {
        Some(t) => t.as_str().into(),
        None => skyhose::api::generate_token().into(),
    };
    let running = serde_json::json!({
        "scenario": c.scenario, "emulate": emulate, "start": format!("{:?}", c.start).to_lowercase(), "engage": c.engage,
        "rate": rate, "realtime_priority": c.realtime_priority, "profile": format!("{profile:?}").to_lowercase(), "api": api,
        "vehicles": vehicles.iter().map(|v| serde_json::json!({"listen": v.listen, "sysid": v.sysid})).collect::<Vec<_>>(),
        "tlog": c.tlog, "journal": c.journal, "safety": c.limits,
        "system": {"links": sc.system.n(), "quadrotors": n_q},
    });
    // Rehearsals over the API fly this very configuration (its conditions file read now, so
    // that a bad one stops the start with its field named).
    let conditions = match &c.rehearsal.conditions {
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("rehearsal.conditions {}", p.display()))?;
            skyhose::rehearsal::Conditions::from_toml(&text)
                .with_context(|| format!("rehearsal.conditions {}", p.display()))?
        }
        None => skyhose::rehearsal::Conditions::default(),
    };
    let rehearsals = skyhose::api::rehearsals::Rehearsals::new(skyhose::api::rehearsals::RehearsalSetup {
        config: c.clone(),
        scenario: sc.clone(),
        conditions,
    });
    let readers = std::sync::Arc::new(skyhose::service::readers::ReadCounters::default());
    let (ready_tx, ready_rx) = tokio::sync::oneshot::channel::<()>();
    let cfg = ServeConfig {
        readers: Some((readers.clone(), c.read_limits.clone())),
        forward: c.forward.clone(),
        vehicles,
        duration,
        rate,
        profile,
        profiles: profiles.clone(),
        status,
        tlog: c.tlog.clone(),
        journal: c.journal.clone(),
        idle: !c.engage,
        settle_first: c.settle_first,
        identify: c.identify,
        identify_bounds: c.identify_bounds,
        limits: c.limits.clone(),
        commands: api.map(|_| command_rx),
        signing_key: c.signing_key,
        background: None,
        realtime_priority: c.realtime_priority,
        ready: Some(ready_tx),
        loop_stall: None,
    };
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
    let report = rt.block_on(async {
        let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
        let (api_stop_tx, api_stop_rx) = tokio::sync::oneshot::channel::<()>();
        let api_task = match api {
            Some(addr) => {
                let (listener, bound) =
                    skyhose::api::bind(addr).await.with_context(|| format!("--api {addr}: cannot listen"))?;
                say!("API on http://{bound}/api/v1/status");
                say!("dashboard on http://{bound}/");
                if c.token.is_none() {
                    say!("API token (commands need Authorization: Bearer <token>): {token}");
                }
                let state = skyhose::api::ApiState {
                    status: status_rx,
                    commands: Some(command_tx),
                    token: token.clone(),
                    config: std::sync::Arc::new(running),
                    replay: None,
                    limits: c.read_limits.clone(),
                    readers: readers.clone(),
                    rehearsals: Some(rehearsals.clone()),
                };
                if c.read_limits.reads_need_token {
                    say!("reads need the token too (the API listens beyond loopback)");
                }
                Some(tokio::spawn(skyhose::api::run(listener, state, async {
                    let _ = api_stop_rx.await;
                })))
            }
            None => None,
        };
        let emulator = emulate.then(|| {
            let thrust = skyhose::control::DEFAULT_THRUST_FACTOR;
            // The vehicles as built: each one's real mass and inertia where given.
            let plant = skyhose::emulator::vehicle_spec::plant_with(&sc.plant, &c.emulated_vehicles);
            let mut fleet = match (c.start, &sc.equilibrium) {
                (FleetStart::Ground, Some(eq)) => {
                    EmulatedFleet::on_ground(&plant, &eq.state(&plant), c.limits.ground, first_sysid, thrust)
                }
                _ => {
                    let mut f = EmulatedFleet::new(&plant, sc.initial.clone(), first_sysid, thrust);
                    // A site with its ground: the flying team lands on it.
                    if c.limits.ground > -1e2 {
                        f.set_ground(skyhose::sim::ground::Ground::at(c.limits.ground));
                    }
                    f
                }
            };
            // The scenario's [sensors]: noise, latency (each way) and loss, seeded.
            fleet.set_sensors(sc.telemetry.clone());
            // The scenario's [wind] and [plant] physics.
            fleet.set_environment(sc.environment.clone());
            // Loops first: the profile's parameters then set over them (a hover thrust given
            // in [fleet.params] is kept, not relearnt on the loops).
            fleet.set_loops(c.emulated_loops);
            fleet.set_profile(profile, &c.emulated_params);
            let motor_tau = skyhose::emulator::autopilot::DEFAULT_MOTOR_TAU;
            fleet.fit_out(&plant, &c.emulated_vehicles, profile, &c.emulated_params, motor_tau);
            let emu =
                udp::UdpConfig { gcs: listen.clone(), dt: sc.run.dt, duration: None, cut, signing: c.signing_key };
            // The emulated vehicles stand in for autopilots on hardware of their own: a thread
            // of their own, on SCHED_FIFO one below the control thread (normal scheduling when
            // it is), so that a loaded ground machine does not starve them into a lost link.
            let priority = c.realtime_priority.saturating_sub(1);
            // It starts when the service's loop does (ServeConfig::ready).
            tokio::spawn(async move {
                let _ = ready_rx.await;
                skyhose::realtime::on_own_thread("emulator", priority, move || {
                    udp::run(fleet, emu, async {
                        let _ = stop_rx.await;
                    })
                })
                .await
            })
        });
        let ctrl_c = async {
            let _ = tokio::signal::ctrl_c().await;
        };
        let report = serve_on_control_thread(&sc, cfg, ctrl_c).await;
        let _ = stop_tx.send(());
        let _ = api_stop_tx.send(());
        if let Some(t) = api_task {
            let _ = t.await;
        }
        if let Some(handle) = emulator {
            if let Ok(Ok(Ok((stats, fleet)))) = handle.await {
                let d = sc.trajectory.as_ref().and_then(|t| t.sample(&sc.system, fleet.time()).ok());
                if let Some(d) = d {
                    let err = (fleet.state().x0 - d.x[0]).norm();
                    say!(
                        "emulator: {} frames sent, {} received; true |x0 - x0d| = {err:.3e} m",
                        stats.sent,
                        stats.received
                    );
                }
            }
        }
        anyhow::Ok(report?)
    })?;
    say!(
        "serve stopped: {} ticks ({} withheld: non-finite), {} telemetry messages, {} setpoints, OFFBOARD at {:?}",
        report.ticks,
        report.withheld,
        report.telemetry,
        report.setpoints,
        report.offboard_at
    );
    let m = &report.miss_causes;
    say!(
        "control deadline: {} of {} ticks missed their {:.1} ms period (own work {}, CPU contention {}, not scheduled {}, unknown {}); longest {:.3} ms",
        m.total(),
        report.ticks,
        1e3 / rate,
        m.own_work,
        m.cpu_contention,
        m.not_scheduled,
        m.unknown,
        report.longest_tick.as_secs_f64() * 1e3
    );
    if let Some(lane) = lane_summary("covariance lane", &report.lane) {
        say!("{lane}");
    }
    if let Some(behind) = lane_summary("take-off's dense estimate beside the loop", &report.behind) {
        say!("{behind}");
    }
    if let Some(path) = &c.tlog {
        say!("tlog: {} frames in {}", report.tlog_records, path.display());
    }
    if let Some(path) = &c.journal {
        say!("journal: {} lines in {}", report.journal_lines, path.display());
    }
    for (j, (mode, armed)) in report.modes.iter().enumerate() {
        let acked = report.commands[j].len();
        let left =
            if report.held.get(j).copied().unwrap_or(false) { "holding (acknowledged)" } else { "to its own failsafe" };
        say!(
            "vehicle {j}: last heartbeat mode {mode:?}, armed {armed:?}; {acked} commands ended; link lost at {:?}; left {left}",
            report.link_lost[j]
        );
    }
    Ok(())
}

/// Jobs beside the loop (`what`: the two-rate filter's covariance lane, a long hose's
/// take-off estimate) in one line: their run times and the control thread's waits to join
/// them (a wait over 0.1 ms counts), or `None` when there were none.
fn lane_summary(what: &str, lane: &skyhose::service::core::LaneRecord) -> Option<String> {
    let ms = |d: &std::time::Duration| d.as_secs_f64() * 1e3;
    let mut jobs: Vec<f64> = lane.jobs.iter().map(ms).collect();
    jobs.sort_by(f64::total_cmp);
    let (p50, max) = (*jobs.get(jobs.len() / 2)?, *jobs.last()?);
    let waits: Vec<f64> = lane.waits.iter().map(ms).filter(|w| *w > 0.1).collect();
    let longest = waits.iter().copied().fold(0.0, f64::max);
    Some(format!(
        "{what}: {} jobs, p50 {p50:.1} ms, max {max:.1} ms; {} of {} joins waited, the longest {longest:.1} ms",
        jobs.len(),
        waits.len(),
        lane.waits.len()
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lane_summary_gives_job_times_and_the_joins_that_waited() {
        let d = |ms: f64| std::time::Duration::from_secs_f64(ms * 1e-3);
        let lane = skyhose::service::core::LaneRecord {
            jobs: vec![d(10.0), d(30.0), d(20.0)],
            waits: vec![d(0.0), d(5.0), d(0.05)],
        };
        assert_eq!(
            lane_summary("covariance lane", &lane).as_deref(),
            Some("covariance lane: 3 jobs, p50 20.0 ms, max 30.0 ms; 1 of 3 joins waited, the longest 5.0 ms")
        );
        assert_eq!(lane_summary("covariance lane", &Default::default()), None, "the dense filter has no lane");
    }
}
