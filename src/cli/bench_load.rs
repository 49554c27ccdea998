//! `skyhose bench load`: the service under API load during a mission. Starts `serve` as a
//! child process (a flying emulated team), starts a mission, measures the control tick's
//! latency idle, then again while `--rate` API requests per second (status, vehicles,
//! tracking, missions, over keep-alive connections) and `--streams` live-stream clients run;
//! samples the service's resident memory throughout (`--seconds 1800` is the 30-minute soak;
//! its mission ends after 10 minutes, the battery check refusing longer ones, and the team
//! then holds its formation under the same load).

use std::io::BufRead;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use tokio::io::{AsyncBufReadExt, AsyncReadExt, AsyncWriteExt, BufReader};
use tokio::net::TcpStream;

const TOKEN: &str = "bench-load-token-0123456789";
/// Keep-alive connections the request load is spread over.
const CONNECTIONS: usize = 8;
const PATHS: [&str; 4] = ["/api/v1/status", "/api/v1/vehicles", "/api/v1/tracking", "/api/v1/missions"];

/// `skyhose bench load` arguments.
#[derive(clap::Args, Debug)]
pub struct LoadArgs {
    /// The service file to run (a team that flies from the start).
    #[arg(long, default_value = "configs/bench-air.toml")]
    config: std::path::PathBuf,
    /// API requests per second during the load.
    #[arg(long, default_value_t = 1000.0)]
    rate: f64,
    /// Live-stream (SSE) clients during the load.
    #[arg(long, default_value_t = 10)]
    streams: usize,
    /// Seconds of load (1800: the soak).
    #[arg(long, default_value_t = 30.0)]
    seconds: f64,
    /// Seconds of the idle reference before the load (at least 10: the tick window).
    #[arg(long, default_value_t = 30.0)]
    idle: f64,
    /// Instead of API traffic, a busy loop on one core for the load's seconds: the control
    /// experiment telling what any contention for this machine's cores does to the tick.
    #[arg(long)]
    cpu_hog: bool,
    /// Run the service's control thread on SCHED_FIFO at this priority (`serve
    /// --realtime-priority`; needs CAP_SYS_NICE or root); 0: the normal scheduler [default:
    /// the config's, 50].
    #[arg(long)]
    realtime_priority: Option<u8>,
    /// Run the service under this program (a heap profiler: `--wrap heaptrack`); the RSS
    /// figures are then the wrapper's, not the service's.
    #[arg(long)]
    pub wrap: Option<String>,
    /// Keep the service's log (its stderr: each missed deadline, with its cause) in this file.
    #[arg(long)]
    serve_log: Option<std::path::PathBuf>,
}

/// One HTTP/1.1 request on a keep-alive connection: (status, body).
async fn request(conn: &mut BufReader<TcpStream>, method: &str, path: &str, body: &str) -> Result<(u16, Vec<u8>)> {
    let req = format!(
        "{method} {path} HTTP/1.1\r\nHost: bench\r\nAuthorization: Bearer {TOKEN}\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
        body.len()
    );
    conn.get_mut().write_all(req.as_bytes()).await?;
    let mut line = String::new();
    conn.read_line(&mut line).await?;
    let status = line.split_whitespace().nth(1).and_then(|s| s.parse().ok()).context("no status line")?;
    let mut length = 0usize;
    loop {
        line.clear();
        conn.read_line(&mut line).await?;
        if line == "\r\n" || line.is_empty() {
            break;
        }
        if let Some(v) = line.to_ascii_lowercase().strip_prefix("content-length:") {
            length = v.trim().parse().unwrap_or(0);
        }
    }
    let mut buf = vec![0u8; length];
    conn.read_exact(&mut buf).await?;
    Ok((status, buf))
}

async fn connect(addr: &str) -> Result<BufReader<TcpStream>> {
    Ok(BufReader::new(TcpStream::connect(addr).await.with_context(|| format!("connect {addr}"))?))
}

async fn status(addr: &str) -> Result<serde_json::Value> {
    let mut c = connect(addr).await?;
    let (_, body) = request(&mut c, "GET", "/api/v1/status", "").await?;
    Ok(serde_json::from_slice(&body)?)
}

/// CPU time the hypervisor gave to others while this machine's CPUs wanted to run, all
/// CPUs together (the `steal` column of /proc/stat) \[ms\]: a virtual machine's stalls.
fn stolen_ms() -> f64 {
    let ticks = std::fs::read_to_string("/proc/stat")
        .ok()
        .and_then(|s| s.lines().next().and_then(|l| l.split_whitespace().nth(8)).and_then(|v| v.parse::<f64>().ok()));
    ticks.map_or(f64::NAN, |t| t * 10.0) // USER_HZ = 100
}

/// Per-second samples (steal so far, misses so far) → (seconds in which a miss happened, of
/// those the ones with stolen time within a second either side, the fraction of all seconds
/// with stolen time within a second either side: what chance alone would give).
fn misses_and_steal(v: &[(f64, u64)]) -> (usize, usize, f64) {
    if v.len() < 3 {
        return (0, 0, f64::NAN);
    }
    let stole: Vec<bool> = v.windows(2).map(|w| w[1].0 > w[0].0).collect();
    let missed: Vec<bool> = v.windows(2).map(|w| w[1].1 > w[0].1).collect();
    let near = |i: usize| stole[i.saturating_sub(1)..(i + 2).min(stole.len())].iter().any(|&s| s);
    let with_miss = missed.iter().filter(|&&m| m).count();
    let aligned = (0..missed.len()).filter(|&i| missed[i] && near(i)).count();
    let chance = (0..stole.len()).filter(|&i| near(i)).count() as f64 / stole.len() as f64;
    (with_miss, aligned, chance)
}

fn rss_kib(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    s.lines().find(|l| l.starts_with("VmRSS:"))?.split_whitespace().nth(1)?.parse().ok()
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((q * (v.len() - 1) as f64).round() as usize).min(v.len() - 1)]
}

/// Runs the benchmark and prints its table.
pub fn run(args: LoadArgs) -> Result<()> {
    if !(args.rate.is_finite() && args.rate > 0.0 && args.seconds > 0.0 && args.idle >= 10.0) {
        bail!("--rate and --seconds must be positive and --idle at least 10 s");
    }
    let exe = std::env::current_exe()?;
    let mut command = match &args.wrap {
        Some(w) => {
            let mut c = std::process::Command::new(w);
            c.arg(exe);
            c
        }
        None => std::process::Command::new(exe),
    };
    let mut child = command
        .args(["serve", "--config"])
        .arg(&args.config)
        .args(["--api", "127.0.0.1:0", "--token", TOKEN])
        .args(args.realtime_priority.map(|p| ["--realtime-priority".to_string(), p.to_string()]).into_iter().flatten())
        .stdout(std::process::Stdio::piped())
        .stderr(match &args.serve_log {
            Some(path) => {
                std::fs::File::create(path).with_context(|| format!("--serve-log {}", path.display()))?.into()
            }
            None => std::process::Stdio::null(),
        })
        .spawn()?;
    let pid = child.id();
    let mut lines = std::io::BufReader::new(child.stdout.take().context("serve's stdout")?).lines();
    let addr = loop {
        let line = lines.next().context("serve ended before printing its API address")??;
        if let Some(rest) = line.strip_prefix("API on http://") {
            break rest.trim_end_matches("/api/v1/status").to_string();
        }
    };
    std::thread::spawn(move || for _ in lines {});
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
    let result = rt.block_on(measure(&args, &addr, pid));
    let _ = child.kill();
    let _ = child.wait();
    result
}

async fn measure(args: &LoadArgs, addr: &str, pid: u32) -> Result<()> {
    // The team must be flying (links up, the LQR engaged) before the mission.
    let ready = Instant::now() + Duration::from_secs(60);
    loop {
        let flying = status(addr).await.is_ok_and(|s| s["team"]["mode"] == "flying" && s["ticks"].as_u64() > Some(100));
        if flying {
            break;
        }
        if Instant::now() > ready {
            bail!("the team was not flying within 60 s of the start");
        }
        tokio::time::sleep(Duration::from_millis(500)).await;
    }
    // The mission lasts the run, or 10 minutes at most: the battery check refuses longer
    // ones (a soak goes on after it, the team holding its last formation).
    let total = (args.idle + args.seconds + 10.0).min(600.0);
    let mission = serde_json::json!({"name": "load", "steps": [
        {"kind": "hold", "duration": 2},
        {"kind": "track", "trajectory": {"kind": "sines", "axes": [[{"amplitude": 0.3, "frequency": 0.05}], [], []]}, "duration": total, "ramp": 3}
    ]})
    .to_string();
    let mut c = connect(addr).await?;
    let (code, body) = request(&mut c, "POST", "/api/v1/missions", &mission).await?;
    let id = serde_json::from_slice::<serde_json::Value>(&body)?["id"].as_u64();
    let Some(id) = id.filter(|_| code < 300) else {
        bail!("mission refused ({code}): {}", String::from_utf8_lossy(&body));
    };
    request(&mut c, "POST", &format!("/api/v1/missions/{id}/start"), "").await?;
    let rss0 = rss_kib(pid);
    let idle_first = status(addr).await?;
    let steal_start = stolen_ms();
    // Every second to the end: (the hypervisor's steal so far, the misses so far), to see
    // whether the misses come with stolen time.
    let end = Instant::now() + Duration::from_secs_f64(args.idle + args.seconds);
    let seconds = {
        let addr = addr.to_string();
        tokio::spawn(async move {
            let (mut v, mut listed) = (Vec::new(), std::collections::BTreeMap::new());
            let mut tick = tokio::time::interval(Duration::from_secs(1));
            while Instant::now() < end {
                tick.tick().await;
                if let Ok(s) = status(&addr).await {
                    v.push((stolen_ms(), s["deadline_misses"].as_u64().unwrap_or(0)));
                    // The latest misses, each kept once (by its due time).
                    for m in s["deadline_miss_causes"]["recent"].as_array().into_iter().flatten() {
                        listed.insert((m["t"].as_f64().unwrap_or(0.0) * 1e6) as u64, m.clone());
                    }
                }
            }
            (v, listed)
        })
    };
    // The tick figures are the status's, over its last TICK_WINDOW ticks (10 s at 100 Hz):
    // one sample per window, idle then loaded.
    let window = Duration::from_secs(10);
    let mut idle = Vec::new();
    let idle_end = Instant::now() + Duration::from_secs_f64(args.idle);
    while idle.len() < (args.idle / window.as_secs_f64()).floor() as usize {
        tokio::time::sleep(window).await;
        idle.push(status(addr).await?);
    }
    tokio::time::sleep(idle_end.saturating_duration_since(Instant::now())).await;
    let idle_last = status(addr).await?;
    let steal_idle = stolen_ms();
    // The load: SSE clients and paced requests.
    let stop = Instant::now() + Duration::from_secs_f64(args.seconds);
    let hog = args.cpu_hog.then(|| {
        std::thread::spawn(move || {
            let mut x = 0u64;
            while Instant::now() < stop {
                for _ in 0..10_000 {
                    x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
                }
            }
        })
    });
    let (streams_wanted, rate) = if args.cpu_hog { (0, 0.0) } else { (args.streams, args.rate) };
    let mut streams = Vec::new();
    for _ in 0..streams_wanted {
        let addr = addr.to_string();
        streams.push(tokio::spawn(async move {
            let mut c = connect(&addr).await?;
            c.get_mut().write_all(b"GET /api/v1/stream HTTP/1.1\r\nHost: bench\r\n\r\n").await?;
            let (mut events, mut line) = (0usize, String::new());
            while Instant::now() < stop {
                line.clear();
                if tokio::time::timeout(Duration::from_secs(2), c.read_line(&mut line)).await.is_err() {
                    break;
                }
                if line.starts_with("event: status") {
                    events += 1;
                }
            }
            anyhow::Ok(events)
        }));
    }
    let mut workers = Vec::new();
    let per = Duration::from_secs_f64(CONNECTIONS as f64 / args.rate);
    for k in 0..if rate > 0.0 { CONNECTIONS } else { 0 } {
        let addr = addr.to_string();
        workers.push(tokio::spawn(async move {
            let mut c = connect(&addr).await?;
            let mut tick = tokio::time::interval(per);
            tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Burst);
            let (mut lat, mut errors, mut n) = (Vec::new(), 0usize, k);
            while Instant::now() < stop {
                tick.tick().await;
                let t0 = Instant::now();
                match request(&mut c, "GET", PATHS[n % PATHS.len()], "").await {
                    Ok((200, _)) => lat.push(t0.elapsed().as_secs_f64()),
                    _ => errors += 1,
                }
                n += 1;
            }
            anyhow::Ok((lat, errors))
        }));
    }
    let mut rss = vec![rss0.unwrap_or(0)];
    let mut loaded = Vec::new();
    let mut next_window = Instant::now() + window;
    while Instant::now() < stop {
        tokio::time::sleep(Duration::from_secs(5).min(stop.saturating_duration_since(Instant::now()))).await;
        rss.extend(rss_kib(pid));
        if Instant::now() >= next_window && Instant::now() < stop {
            loaded.push(status(addr).await?);
            next_window += window;
        }
    }
    let loaded_last = status(addr).await?;
    let steal_loaded = stolen_ms();
    if let Some(h) = hog {
        let _ = h.join();
    }
    let (mut lat, mut errors) = (Vec::new(), 0);
    for w in workers {
        let (l, e) = w.await??;
        lat.extend(l);
        errors += e;
    }
    let events: Vec<usize> = {
        let mut v = Vec::new();
        for s in streams {
            v.push(s.await??);
        }
        v
    };
    let answered = lat.len();
    let ms = |v: &serde_json::Value, k: &str| v["tick_latency"][k].as_f64().unwrap_or(f64::NAN);
    let misses = |v: &serde_json::Value| v["deadline_misses"].as_u64().unwrap_or(0);
    // Per figure over the phase's windows: the median window and the worst one.
    let over = |v: &[serde_json::Value], k: &str| -> (f64, f64) {
        let mut x: Vec<f64> = v.iter().map(|s| ms(s, k)).collect();
        let worst = x.iter().copied().fold(f64::NAN, f64::max);
        (quantile(&mut x, 0.5), worst)
    };
    println!(
        "skyhose bench load: {} during a mission (control thread: {}); {} s idle, then {} s of {}",
        args.config.display(),
        match idle_first["realtime_priority"].as_u64() {
            Some(0) => "normal scheduling".to_string(),
            Some(p) => format!("SCHED_FIFO {p}"),
            None => "unknown".to_string(),
        },
        args.idle,
        args.seconds,
        if args.cpu_hog { "a busy loop on one core (no API traffic)" } else { "API load" }
    );
    println!();
    println!(
        "Tick figures per 10-s window of {} ticks ({} idle windows, {} loaded): median window (worst window).",
        idle_last["tick_latency"]["ticks"],
        idle.len(),
        loaded.len()
    );
    println!();
    println!("| figure | idle | under load |");
    println!("| --- | ---: | ---: |");
    for (k, name) in [
        ("p50_ms", "control tick work p50 [ms]"),
        ("p99_ms", "control tick work p99 [ms]"),
        ("max_ms", "control tick work max [ms]"),
        ("late_p99_ms", "tick wake-up lateness p99 [ms]"),
        ("late_max_ms", "tick wake-up lateness max [ms]"),
    ] {
        let (i, iw) = over(&idle, k);
        let (l, lw) = over(&loaded, k);
        println!("| {name} | {i:.3} ({iw:.3}) | {l:.3} ({lw:.3}) |");
    }
    let idle_misses = misses(&idle_last) - misses(&idle_first);
    let load_misses = misses(&loaded_last) - misses(&idle_last);
    println!(
        "| deadline misses (per minute) | {idle_misses} ({:.2}/min) | {load_misses} ({:.2}/min) |",
        idle_misses as f64 * 60.0 / args.idle,
        load_misses as f64 * 60.0 / args.seconds
    );
    println!(
        "| CPU time stolen by the hypervisor [ms] | {:.0} | {:.0} |",
        steal_idle - steal_start,
        steal_loaded - steal_idle
    );
    let by_cause = |a: &serde_json::Value, b: &serde_json::Value| {
        let n = |v: &serde_json::Value, k: &str| v["deadline_miss_causes"][k].as_u64().unwrap_or(0);
        let d = |k: &str| n(b, k).saturating_sub(n(a, k));
        format!("{} / {} / {}", d("own_work"), d("cpu_contention"), d("not_scheduled"))
    };
    println!(
        "| of which own work / CPU contention / not scheduled | {} | {} |",
        by_cause(&idle_first, &idle_last),
        by_cause(&idle_last, &loaded_last)
    );
    let (per_second, listed) = seconds.await.unwrap_or_default();
    let (with_miss, aligned, chance) = misses_and_steal(&per_second);
    println!(
        "| seconds with a miss, of which with steal within ±1 s (chance) | {with_miss}, {aligned} ({:.0} % of all seconds have steal within ±1 s) | |",
        chance * 100.0
    );
    println!(
        "| p99 under load / idle (median windows) | | {:.2} |",
        over(&loaded, "p99_ms").0 / over(&idle, "p99_ms").0
    );
    println!(
        "| API requests answered 200 per second | | {:.0} (asked {:.0}; {errors} failed) |",
        answered as f64 / args.seconds,
        rate
    );
    println!(
        "| API latency p50 / p99 [ms] | | {:.2} / {:.2} |",
        quantile(&mut lat, 0.5) * 1e3,
        quantile(&mut lat, 0.99) * 1e3
    );
    let eps: Vec<String> = events.iter().map(|e| format!("{:.1}", *e as f64 / args.seconds)).collect();
    println!("| live-stream events per second, per client | | {} |", eps.join(", "));
    let (first, last, max) = (rss[0], *rss.last().unwrap_or(&0), rss.iter().copied().max().unwrap_or(0));
    println!(
        "| service RSS [MiB]: start / end / max | {:.1} | {:.1} / {:.1} |",
        first as f64 / 1024.0,
        last as f64 / 1024.0,
        max as f64 / 1024.0
    );
    println!("| team mode at the end | {} | {} |", idle_last["team"]["mode"], loaded_last["team"]["mode"]);
    println!();
    let every = (rss.len() / 12).max(1);
    let samples: Vec<String> = rss.iter().step_by(every).map(|k| format!("{:.1}", *k as f64 / 1024.0)).collect();
    println!("RSS [MiB] every {} s of the load: {}", 5 * every, samples.join(", "));
    if !listed.is_empty() {
        println!();
        println!(
            "Misses (ground time due; late = previous tick + waiting for a CPU + asleep past due + own work) [ms]:"
        );
        for m in listed.values() {
            let f = |k: &str| m[k].as_f64().unwrap_or(f64::NAN);
            println!(
                "- t {:.3} s: {:.1} = {:.1} + {:.1} + {:.1} + {:.1}: {}",
                f("t"),
                f("late_ms"),
                f("previous_ms"),
                f("queued_ms"),
                f("not_scheduled_ms"),
                f("own_work_ms"),
                m["cause"].as_str().unwrap_or("?")
            );
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn misses_are_matched_to_steal_a_second_either_side() {
        // Steal grows in seconds 2 and 7; misses in seconds 3 (next to steal) and 5 (not).
        let steal = [0.0, 0.0, 10.0, 10.0, 10.0, 10.0, 10.0, 20.0, 20.0, 20.0];
        let miss = [0, 0, 0, 1, 1, 2, 2, 2, 2, 2];
        let v: Vec<(f64, u64)> = steal.iter().copied().zip(miss).collect();
        let (with_miss, aligned, chance) = super::misses_and_steal(&v);
        assert_eq!((with_miss, aligned), (2, 1));
        // Seconds (transitions) 0..9 with steal within ±1: 0,1,2 and 5,6,7 → 6 of 9.
        assert!((chance - 6.0 / 9.0).abs() < 1e-12, "{chance}");
    }
}
