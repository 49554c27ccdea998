//! `skyhose equilibrium`, `plan` and `bench`: look at a scenario without flying it.

use std::fs::File;
use std::io::BufWriter;

use anyhow::{Context, Result, bail};

use skyhose::bench;
use skyhose::config::Scenario;
use skyhose::export::{EquilibriumDoc, PlanSampleDoc, parse_times};

/// `skyhose equilibrium`.
pub fn equilibrium(path: &std::path::Path) -> Result<()> {
    let sc = Scenario::load(path)?;
    let Some(eq) = &sc.equilibrium else {
        bail!("{}: the initial state is explicit, so there is no equilibrium to print", path.display());
    };
    println!("{}", serde_json::to_string_pretty(&EquilibriumDoc::from(eq))?);
    Ok(())
}

/// `skyhose plan`.
pub fn plan(path: &std::path::Path, times: Option<&str>, out: &std::path::Path) -> Result<()> {
    let sc = Scenario::load(path)?;
    let Some(traj) = &sc.trajectory else {
        bail!("{}: no trajectory (explicit initial state without [trajectory])", path.display());
    };
    let spec = times.map(str::to_owned).unwrap_or_else(|| format!("0:0.01:{}", sc.run.duration));
    let times = parse_times(&spec).map_err(anyhow::Error::msg)?;
    let mut samples = Vec::with_capacity(times.len());
    for t in times {
        let s = traj.sample(&sc.system, t).with_context(|| format!("planning {}", sc.name))?;
        samples.push(PlanSampleDoc::from(&s));
    }
    let file = File::create(out).with_context(|| format!("creating {}", out.display()))?;
    serde_json::to_writer(BufWriter::new(file), &samples).with_context(|| format!("writing {}", out.display()))?;
    println!("{}: {} samples written to {}", sc.name, samples.len(), out.display());
    Ok(())
}

/// `skyhose bench dynamics`.
pub fn bench_dynamics(ns: &[usize], dt: f64) -> Result<()> {
    if !(dt.is_finite() && dt > 0.0) {
        bail!("--dt {dt}: must be finite and > 0");
    }
    let rows = bench::dynamics_table(ns, dt, |n| eprintln!("measuring n = {n} ..."));
    print!("{}", bench::dynamics_report(&rows, dt));
    Ok(())
}

/// `skyhose bench control`.
/// `skyhose bench scale`: one row per (n, vehicles), printed as each is measured.
pub fn bench_scale(ns: &[usize], vehicles: &[usize], ticks: usize) -> Result<()> {
    eprintln!(
        "control tick (ingest 4 messages per vehicle + estimate + cascade + setpoints) at 50 Hz on this thread; \
         start-up design = the service's ControlCore (coarse and fine cascade gains, filter); one core"
    );
    let mut rows = Vec::new();
    for &n in ns {
        for &v in vehicles {
            if v < 2 || v > n + 1 {
                continue;
            }
            eprintln!("  n = {n}, {v} vehicles ...");
            match bench::scale::measure(n, v, ticks) {
                Ok(row) => {
                    eprint!("{}", bench::scale::report(std::slice::from_ref(&row)).lines().last().unwrap_or(""));
                    eprintln!();
                    rows.push(row);
                }
                Err(e) => eprintln!("  n = {n}, {v} vehicles: {e}"),
            }
        }
    }
    print!("{}", bench::scale::report(&rows));
    Ok(())
}

pub fn bench_control() -> Result<()> {
    let f = bench::control::control_figures();
    println!("LQR on setpoint-2quad (n = 10, n_Q = 2, n_x = {}), one core", f.nx);
    println!("  Riccati sweep, 25 s horizon (exact Hamiltonian steps): {:.1} ms", f.riccati.as_secs_f64() * 1e3);
    println!(
        "  one control step (error state, K(t) lookup, u = u_d - K dx): {:.2} us",
        f.control_step.as_secs_f64() * 1e6
    );
    println!("EKF cycle (propagate 20 ms + update with 10 measurements), two quadrotors, 1 m hose:");
    for n in [5, 10, 20] {
        println!("  n = {n:>2}: {:.3} ms", bench::control::estimator_cycle(n).as_secs_f64() * 1e3);
    }
    Ok(())
}

/// `skyhose bench simtime`.
pub fn bench_simtime(ns: &[usize]) -> Result<()> {
    let rows = bench::control::simtime_table(ns, |n| eprintln!("simulating n = {n} ..."));
    println!("10 s under the ff baseline, 1 m / 1 kg hose, two quadrotors, one core");
    println!("{:>6} {:>10} {:>12} {:>14}", "n", "dt ms", "wall ms", "per link ms");
    for r in &rows {
        let wall = r.wall.as_secs_f64() * 1e3;
        println!("{:>6} {:>10.4} {:>12.1} {:>14.3}", r.n, r.dt * 1e3, wall, wall / r.n as f64);
    }
    Ok(())
}

/// `skyhose bench latency`.
pub fn bench_latency(seconds: f64, offset_free: bool) -> Result<()> {
    if !(seconds.is_finite() && seconds > 0.2) {
        anyhow::bail!("--seconds must be a number above 0.2, got {seconds}");
    }
    let f = bench::link::service_latency(seconds, offset_free)?;
    let filter = if offset_free { "EKF with disturbance states" } else { "EKF" };
    println!(
        "telemetry in -> setpoint out, one 100 Hz tick: setpoint-3quad (n = 10), {filter} + cascaded LQR, one core"
    );
    println!("  ticks {}, frames per tick {:.1}", f.ticks, f.frames_per_tick);
    let ms = |d: std::time::Duration| d.as_secs_f64() * 1e3;
    println!("  p50 {:.3} ms   p99 {:.3} ms   max {:.3} ms   (target p99 < 1 ms)", ms(f.p50), ms(f.p99), ms(f.max));
    println!("  |x0 - x0d| at the end: {:.3e} m", f.final_x0_error);
    Ok(())
}

/// `skyhose linearize`.
pub fn linearize(path: &std::path::Path, t: f64, out: &std::path::Path) -> Result<()> {
    let sc = Scenario::load(path)?;
    let Some(traj) = &sc.trajectory else {
        bail!("{}: no trajectory to linearise about", path.display());
    };
    if !t.is_finite() {
        bail!("--t {t}: must be finite");
    }
    let d = traj.sample(&sc.system, t).with_context(|| format!("sampling {} at t = {t}", sc.name))?;
    let doc = skyhose::export::LinearizationDoc::new(&sc.system, &d);
    let file = File::create(out).with_context(|| format!("creating {}", out.display()))?;
    serde_json::to_writer(BufWriter::new(file), &doc).with_context(|| format!("writing {}", out.display()))?;
    println!(
        "{} at t = {t}: n_x = {}, n_z = {}, n_u = {} written to {}",
        sc.name,
        doc.state.len(),
        doc.reduced.state.len(),
        doc.input.len(),
        out.display()
    );
    Ok(())
}

/// `skyhose observability`.
pub fn observability(path: &std::path::Path, horizon: f64) -> Result<()> {
    use skyhose::estimate::SensorNoise;
    use skyhose::estimate::observability::{SensorKind::*, observability};
    let sc = Scenario::load(path)?;
    let Some(traj) = &sc.trajectory else {
        bail!("{}: no trajectory to linearise about", path.display());
    };
    if !(horizon.is_finite() && horizon > 0.0) {
        bail!("--horizon {horizon}: must be finite and > 0");
    }
    let noise = SensorNoise::default();
    let sets: [(&str, &[_]); 4] = [
        (
            "position, velocity, attitude, rates, accelerometer",
            &[Position, Velocity, Attitude, BodyRates, SpecificForce],
        ),
        ("without the accelerometer", &[Position, Velocity, Attitude, BodyRates]),
        ("position and attitude only", &[Position, Attitude]),
        ("position only", &[Position]),
    ];
    println!("{}: observability Gramian of the reduced linearisation over {horizon} s (default noise)", sc.name);
    println!("{:>52} {:>6} {:>12} {:>12}", "sensors on every vehicle", "rank", "lambda_min", "condition");
    let mut default = None;
    for (label, set) in sets {
        let o = observability(&sc.system, traj, set, &noise, horizon, 0.01).context("the trajectory is singular")?;
        println!("{label:>52} {:>3}/{:<2} {:>12.3e} {:>12.3e}", o.rank, o.dim, o.eigenvalues[0], o.condition);
        default.get_or_insert(o);
    }
    if let Some(o) = default {
        println!("weakest directions with every sensor (eigenvalue: dominant coordinates, weight):");
        for (lambda, parts) in &o.weakest {
            let p: Vec<String> = parts.iter().map(|(n, w)| format!("{n} {w:.2}")).collect();
            println!("  {lambda:.3e}: {}", p.join(", "));
        }
    }
    Ok(())
}

/// `skyhose emulate`: the scenario's fleet as PX4-like MAVLink vehicles on UDP.
/// What `emulate` runs.
pub struct EmulateArgs {
    /// The scenario file.
    pub scenario: std::path::PathBuf,
    /// Stop after this many seconds.
    pub duration: Option<f64>,
    /// Vehicle j's ground-station port is this + j.
    pub gcs_port_base: u16,
    /// Vehicle 0's system id.
    pub sysid_base: u8,
    /// "air" or "ground".
    pub start: String,
    /// The protocol the vehicles speak.
    pub profile: skyhose::link::profile::Profile,
    /// NAME=VALUE parameters.
    pub params: Vec<String>,
    /// "geometric" or "native".
    pub loops: String,
}

/// The emulated fleet on UDP until its duration or Ctrl-C.
pub fn emulate(a: &EmulateArgs) -> Result<()> {
    use skyhose::emulator::{Fleet, udp};
    let (duration, gcs_port_base, sysid_base) = (a.duration, a.gcs_port_base, a.sysid_base);
    let sc = Scenario::load(&a.scenario)?;
    let mut params = std::collections::BTreeMap::new();
    let defaults = skyhose::emulator::params::ParamTable::defaults(a.profile, 1);
    for kv in &a.params {
        let parsed = kv.split_once('=').and_then(|(k, v)| Some((k.trim(), v.trim().parse::<f64>().ok()?)));
        let Some((name, value)) = parsed.filter(|(_, v)| v.is_finite()) else {
            bail!("--param {kv:?}: expected NAME=VALUE with a finite number");
        };
        if defaults.get(name).is_none() {
            bail!("--param {name}: not a parameter of the emulated {:?} vehicles", a.profile);
        }
        params.insert(name.to_string(), value);
    }
    if let Some(d) = duration {
        if !(d.is_finite() && d > 0.0) {
            bail!("--duration {d}: must be finite and > 0");
        }
    }
    let start = match &sc.equilibrium {
        Some(eq) => eq.state(&sc.system),
        None => sc.initial.clone(),
    };
    let thrust = skyhose::control::DEFAULT_THRUST_FACTOR;
    let mut fleet = match a.start.as_str() {
        "air" => Fleet::new(&sc.plant, start, sysid_base, thrust),
        "ground" => Fleet::on_ground(&sc.plant, &start, 0.0, sysid_base, thrust),
        other => bail!("--start {other:?}: air or ground"),
    };
    let loops = match a.loops.as_str() {
        "geometric" => skyhose::emulator::onboard::Loops::Geometric,
        "native" => skyhose::emulator::onboard::Loops::Native,
        other => bail!("--loops {other:?}: geometric or native"),
    };
    fleet.set_loops(loops);
    fleet.set_profile(a.profile, &params);
    // The scenario's [sensors]: noise, latency (each way) and loss, seeded.
    fleet.set_sensors(sc.telemetry.clone());
    let n_q = sc.system.n_q();
    let gcs: Vec<std::net::SocketAddr> = (0..n_q)
        .map(|j| {
            let port = u16::try_from(j).ok().and_then(|j| gcs_port_base.checked_add(j));
            port.map(|p| std::net::SocketAddr::from(([127, 0, 0, 1], p)))
                .with_context(|| format!("--gcs-port-base {gcs_port_base}: vehicle {j}'s port runs past 65535"))
        })
        .collect::<Result<_>>()?;
    for (j, g) in gcs.iter().enumerate() {
        println!("vehicle {j}: sysid {}, telemetry to udp {g} (connect with udpin:{g})", sysid_base as usize + j);
    }
    let cfg = udp::UdpConfig { gcs, dt: sc.run.dt, duration, cut: None, signing: None };
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().context("starting the runtime")?;
    let stats = rt.block_on(async {
        let stop = async {
            let _ = tokio::signal::ctrl_c().await;
        };
        udp::run(fleet, cfg, stop).await.map(|(stats, _)| stats)
    })?;
    println!("emulator stopped: {} frames sent, {} received, {} rejected", stats.sent, stats.received, stats.rejected);
    Ok(())
}
