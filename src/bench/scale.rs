//! `skyhose bench scale`: what one control tick, the start-up design and the planning cost
//! as the hose grows and the team with it (issue 20's table). Every cell is the product's
//! own code: the service's [`ControlCore`] built for a charged fire hose of n links of
//! 0.5 m (0.6 kg per point, 1.2 kg/m) under v heavy-lift vehicles of 10 kg spread along it,
//! fed each vehicle's telemetry (attitude, position, IMU, attitude target: what PX4 streams
//! at 50 Hz) and ticked at 50 Hz of wall time on this thread; the mission planner compiling and checking
//! a 5 m move in 40 s.
#![allow(non_snake_case)]

use std::time::{Duration, Instant};

use nalgebra::{Matrix3, Vector3};

use crate::config::Scenario;
use crate::control::DEFAULT_THRUST_FACTOR;
use crate::link::codec::Telemetry;
use crate::service::core::ControlCore;

/// The tick period the table is measured at \[s\] (50 Hz).
pub const TICK: f64 = 0.02;

/// Ticks (a second at 50 Hz) after which a cell counts as settled.
pub const SETTLED_TICKS: usize = 50;

/// One cell of the table.
#[derive(Debug, Clone)]
pub struct ScaleRow {
    /// Links.
    pub n: usize,
    /// Vehicles.
    pub vehicles: usize,
    /// The model's state dimension n_x = 6 + 6n + 6 n_Q (the linearisation's layout).
    pub nx: usize,
    /// The start-up design: [`ControlCore::new`] (the cascade's coarse and fine gains, the
    /// filter), or why it failed.
    pub design: Result<Duration, String>,
    /// Ingest + tick, each of `ticks` ticks after the first, sorted.
    pub ticks: Vec<Duration>,
    /// The same after the first [`SETTLED_TICKS`] (the two-rate filter's chain built up),
    /// sorted.
    pub settled: Vec<Duration>,
    /// The first tick (the filter's first linearisation).
    pub first_tick: Duration,
    /// The estimator: "dense" or "two-rate", and for the two-rate filter its covariance
    /// lane's record (each job's run on its thread, each join's wait on the control thread).
    pub estimator: (&'static str, crate::service::core::LaneRecord),
    /// Planning the 5 m move: compile + validate, with the method and the residual, or why
    /// it was refused.
    pub planning: (Duration, Result<(String, f64), String>),
    /// Resident memory grown by the cell (the core and its filter) \[bytes\], and the
    /// process's peak so far.
    pub memory: (i64, u64),
}

impl ScaleRow {
    /// The q-quantile of the ticks after the first.
    pub fn tick_quantile(&self, q: f64) -> Duration {
        quantile(&self.ticks, q)
    }

    /// The q-quantile of the settled ticks.
    pub fn settled_quantile(&self, q: f64) -> Duration {
        quantile(&self.settled, q)
    }
}

fn quantile(sorted: &[Duration], q: f64) -> Duration {
    if sorted.is_empty() {
        return Duration::ZERO;
    }
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

/// The scenario of one cell: vehicles at evenly spread joints, 0.85 of the hose between
/// them as their spacing, the hanging equilibrium.
pub fn scenario_text(n: usize, vehicles: usize) -> String {
    let mut s = format!(
        "name = \"scale-{n}-{vehicles}\"\n[hose]\nlinks = {n}\nlength = 0.5\nmass = 0.6\n\n[initial]\nkind = \"equilibrium\"\n\n[control]\nthrust_factor = 2.5\n"
    );
    for j in 0..vehicles {
        let index = (j as f64 * n as f64 / (vehicles - 1) as f64).round() as usize;
        let x = 0.85 * 0.5 * index as f64;
        s += &format!(
            "\n[[quadrotors]]\nindex = {index}\nmass = 10.0\ninertia = [0.6, 0.6, 1.0]\nposition = [{x}, 0.0, 0.0]\n"
        );
    }
    s
}

fn resident() -> (i64, u64) {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let field = |name: &str| {
        status
            .lines()
            .find(|l| l.starts_with(name))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|v| v.parse::<u64>().ok())
            .unwrap_or(0)
            * 1024
    };
    (field("VmRSS:") as i64, field("VmHWM:"))
}

/// What each vehicle streams at the hanging equilibrium at vehicle time `t`.
fn telemetry(sc: &Scenario, t: f64) -> Vec<Vec<Telemetry>> {
    let p = &sc.system;
    let eq = sc.equilibrium.as_ref().expect("the cell hangs in equilibrium");
    eq.quads
        .iter()
        .zip(p.quads())
        .map(|(q, spec)| {
            let R: Matrix3<f64> = q.R;
            let max = DEFAULT_THRUST_FACTOR * spec.mass * p.g();
            vec![
                Telemetry::AttitudeTarget { t, R, thrust: q.f / max },
                Telemetry::Attitude { t, R, Omega: Vector3::zeros() },
                Telemetry::LocalPosition { t, position: q.position, velocity: Vector3::zeros() },
                Telemetry::Imu {
                    t,
                    // At rest the accelerometer feels thrust and hose together: g e3 (the
                    // thrust alone, what this fed before, is off by the hose's pull and made
                    // every filter gate and reset once a second).
                    specific_force: R.transpose() * Vector3::z() * p.g(),
                    gyro: Vector3::zeros(),
                },
            ]
        })
        .collect()
}

fn planning(sc: &Scenario) -> (Duration, Result<(String, f64), String>) {
    let p = &sc.system;
    let eq = sc.equilibrium.clone().expect("the cell hangs in equilibrium");
    let mission: crate::mission::Mission = serde_json::from_str(
        r#"{"steps": [{"kind": "hold", "duration": 2}, {"kind": "move", "formation": {"offset": [5, 0, 0]}, "duration": 40}, {"kind": "hold", "duration": 2}]}"#,
    )
    .expect("the bench mission parses");
    let mut limits = crate::safety::Limits::unbounded();
    limits.max_tilt_deg = 35.0;
    let max_thrust: Vec<f64> = p.quads().iter().map(|q| DEFAULT_THRUST_FACTOR * q.mass * p.g()).collect();
    let start = Instant::now();
    let result = crate::mission::compile(p, &eq, eq.x[0], &mission)
        .and_then(|plan| crate::mission::validate(p, &plan, &limits, &max_thrust, None))
        .map(|a| (a.method.describe(), a.dynamics_residual))
        .map_err(|e| e.to_string());
    (start.elapsed(), result)
}

/// Measures one cell: `ticks` steady ticks after the first.
pub fn measure(n: usize, vehicles: usize, ticks: usize) -> Result<ScaleRow, String> {
    if vehicles < 2 || vehicles > n + 1 {
        return Err(format!("vehicles = {vehicles}: between 2 and n + 1 = {} on a hose of {n} links", n + 1));
    }
    let sc = Scenario::from_toml(&scenario_text(n, vehicles)).map_err(|e| e.to_string())?;
    let nx = crate::linearize::Layout::of(&sc.system).nx();
    let planned = planning(&sc);
    let before = resident();
    let start = Instant::now();
    let core = ControlCore::new(&sc);
    let design = start.elapsed();
    let mut core = match core {
        Ok(c) => c,
        Err(e) => {
            return Ok(ScaleRow {
                n,
                vehicles,
                nx,
                design: Err(e.to_string()),
                ticks: Vec::new(),
                settled: Vec::new(),
                first_tick: Duration::ZERO,
                estimator: ("", Default::default()),
                planning: planned,
                memory: (0, before.1),
            });
        }
    };
    let two_rate = n >= crate::service::core::TWO_RATE_FROM_LINKS;
    if two_rate {
        core.use_two_rate(0.0, crate::service::core::lane_window(n));
    }
    let sysids: Vec<u8> = (1..=vehicles as u8).collect();
    let mut times = Vec::with_capacity(ticks);
    let mut first_tick = Duration::ZERO;
    // Paced at 50 Hz of wall time, as the service ticks: what runs beside the loop (the
    // two-rate filter's covariance jobs) has the time between ticks it has in flight.
    // The two-rate filter's dense start ([`crate::estimate::LANE_DENSE_START`]) is run
    // first, untimed and unpaced: the service's chain starts from a converged take-off, so
    // the ticks timed are those of a running chain (paced through its dense updates, about
    // 100 ms each at n = 100, the loop fell a second behind and then waited for its jobs).
    let warm = if two_rate { (crate::estimate::LANE_DENSE_START / TICK).ceil() as usize } else { 0 };
    for k in 0..warm {
        let t = (k + 1) as f64 * TICK;
        for (j, messages) in telemetry(&sc, t).iter().enumerate() {
            for m in messages {
                core.ingest(j, m, t);
            }
        }
        std::hint::black_box(core.tick(t, &sysids).ok());
    }
    let paced = Instant::now();
    for k in 0..=ticks {
        // From the filter's start on: before the first telemetry its inputs are zero.
        let t = (warm + k + 1) as f64 * TICK;
        if let Some(rest) = Duration::from_secs_f64(k as f64 * TICK).checked_sub(paced.elapsed()) {
            std::thread::sleep(rest);
        }
        let streams = telemetry(&sc, t);
        let start = Instant::now();
        for (j, messages) in streams.iter().enumerate() {
            for m in messages {
                core.ingest(j, m, t);
            }
        }
        let out = core.tick(t, &sysids);
        let took = start.elapsed();
        std::hint::black_box(&out);
        if k == 0 {
            first_tick = took;
        } else {
            times.push(took);
        }
    }
    let mut settled = times.get(SETTLED_TICKS..).unwrap_or_default().to_vec();
    settled.sort();
    times.sort();
    let after = resident();
    Ok(ScaleRow {
        n,
        vehicles,
        nx,
        design: Ok(design),
        ticks: times,
        settled,
        first_tick,
        estimator: (if two_rate { "two-rate" } else { "dense" }, core.lane_record().clone()),
        planning: planned,
        memory: (after.0 - before.0, after.1),
    })
}

/// The table as `skyhose bench scale` prints it (Markdown).
pub fn report(rows: &[ScaleRow]) -> String {
    use std::fmt::Write;
    let ms = |d: Duration| format!("{:.2}", d.as_secs_f64() * 1e3);
    let mut out = String::new();
    let _ = writeln!(
        out,
        "| n | vehicles | n_x | estimator | tick p50 ms | tick p99 ms | p99 after 1 s ms | first tick ms | covariance job p50 / max ms | joins waited | start-up design s | planning 5 m / 40 s | memory MB (core; peak) |"
    );
    let _ = writeln!(out, "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    for r in rows {
        let design = match &r.design {
            Ok(d) => format!("{:.2}", d.as_secs_f64()),
            Err(e) => format!("failed: {e}"),
        };
        let plan = match &r.planning.1 {
            Ok((method, residual)) => {
                format!("{:.2} s, {method}, residual {residual:.1e} m/s²", r.planning.0.as_secs_f64())
            }
            Err(e) => format!("{:.2} s, refused: {e}", r.planning.0.as_secs_f64()),
        };
        let (kind, lane) = &r.estimator;
        let (job, waited) = if lane.jobs.is_empty() {
            ("–".to_string(), "–".to_string())
        } else {
            let mut jobs = lane.jobs.clone();
            jobs.sort();
            let waited = lane.waits.iter().filter(|w| w.as_secs_f64() > 1e-4).count();
            (
                format!("{} / {}", ms(jobs[jobs.len() / 2]), ms(jobs[jobs.len() - 1])),
                format!("{waited} of {}", lane.waits.len()),
            )
        };
        let _ = writeln!(
            out,
            "| {} | {} | {} | {kind} | {} | {} | {} | {} | {job} | {waited} | {design} | {plan} | {:.1}; {:.0} |",
            r.n,
            r.vehicles,
            r.nx,
            ms(r.tick_quantile(0.5)),
            ms(r.tick_quantile(0.99)),
            ms(r.settled_quantile(0.99)),
            ms(r.first_tick),
            r.memory.0 as f64 / 1e6,
            r.memory.1 as f64 / 1e6
        );
    }
    out
}
