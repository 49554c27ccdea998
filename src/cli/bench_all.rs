//! `skyhose bench all`: every figure the earlier benchmarks print, measured in one run, in
//! one table (Markdown, to paste into docs/performance.md), with the machine it ran on.

use anyhow::Result;
use skyhose::bench;

/// One row: what, the value, its unit, against what.
struct Row(String, String, &'static str, String);

fn ms(d: std::time::Duration) -> String {
    format!("{:.3}", d.as_secs_f64() * 1e3)
}

fn us(d: std::time::Duration) -> String {
    format!("{:.3}", d.as_secs_f64() * 1e6)
}

/// The machine: CPU model, cores, the compiler that built this binary's tests.
fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    format!("{cpu}, {cores} cores, {} {}", std::env::consts::OS, std::env::consts::ARCH)
}

/// Runs everything (about a minute) and prints the table.
pub fn run() -> Result<()> {
    let mut rows = Vec::new();
    eprintln!("dynamics ...");
    let dyn_rows = bench::dynamics_table(&[5, 10, 20, 50, 100], 1e-3, |n| eprintln!("  n = {n}"));
    for r in &dyn_rows {
        rows.push(Row(format!("dynamics eval, chain (b), n = {}", r.n), us(r.chain_eval), "µs", "O(n)".into()));
        rows.push(Row(format!("dynamics eval, dense (a), n = {}", r.n), us(r.dense_eval), "µs", "O(n³)".into()));
        rows.push(Row(
            format!("10 s simulated, chain (b), n = {}", r.n),
            ms(r.chain_sim),
            "ms",
            format!("dt {:.2} ms", r.dt * 1e3),
        ));
        let (dense, how) = match r.dense_sim {
            Ok(d) => (d, "measured"),
            Err(d) => (d, "projected from one eval"),
        };
        rows.push(Row(format!("10 s simulated, dense (a), n = {}", r.n), ms(dense), "ms", how.into()));
    }
    if let (Some(a), Some(b)) = (dyn_rows.iter().find(|r| r.n == 10), dyn_rows.iter().find(|r| r.n == 100)) {
        let ratio = b.chain_eval.as_secs_f64() / a.chain_eval.as_secs_f64();
        rows.push(Row("chain eval n = 100 / n = 10".into(), format!("{ratio:.2}"), "×", "linear: ≈ 10".into()));
    }
    eprintln!("flatness ...");
    for r in bench::flatness::flatness_table(&[2, 5, 10, 20]) {
        rows.push(Row(
            format!("flatness sample, n = {} (order {})", r.n, r.order),
            us(r.sample),
            "µs",
            format!("residual on the paper's trajectory {:.1e}", r.residual),
        ));
    }
    eprintln!("simulation cost against n (the paper's study) ...");
    for r in bench::control::simtime_table(&[2, 10, 50], |_| {}) {
        rows.push(Row(format!("10 s under ff, n = {}", r.n), ms(r.wall), "ms", format!("dt {:.2} ms", r.dt * 1e3)));
    }
    eprintln!("Riccati, control step, estimator ...");
    let c = bench::control::control_figures();
    rows.push(Row(
        format!("Riccati sweep, 25 s horizon, n_x = {}", c.nx),
        ms(c.riccati),
        "ms",
        "setpoint-2quad".into(),
    ));
    rows.push(Row("LQR control step".into(), us(c.control_step), "µs", "δx, K(t), u".into()));
    for n in [5, 10, 20] {
        rows.push(Row(
            format!("EKF cycle, n = {n}"),
            ms(bench::control::estimator_cycle(n)),
            "ms",
            "propagate 20 ms + update with 10 measurements".into(),
        ));
    }
    eprintln!("telemetry-to-setpoint latency (5 s of flight) ...");
    let l = bench::link::service_latency(5.0, false)?;
    rows.push(Row("telemetry → setpoint, one 100 Hz tick, p50".into(), ms(l.p50), "ms", format!("{} ticks", l.ticks)));
    rows.push(Row("telemetry → setpoint, p99".into(), ms(l.p99), "ms", "target < 1 ms".into()));
    rows.push(Row(
        "telemetry → setpoint, max".into(),
        ms(l.max),
        "ms",
        format!("{:.1} frames per tick", l.frames_per_tick),
    ));
    println!("skyhose {} bench all on {}", env!("CARGO_PKG_VERSION"), machine());
    println!();
    println!("| figure | value | unit | note |");
    println!("| --- | ---: | --- | --- |");
    for Row(what, value, unit, note) in rows {
        println!("| {what} | {value} | {unit} | {note} |");
    }
    Ok(())
}
