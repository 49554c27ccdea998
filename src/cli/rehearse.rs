//! `skyhose rehearse`: a mission flown many times in virtual time, on every core, and its
//! report; `skyhose rehearse merge`: the shards' flight records into one report.

use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use skyhose::config::Scenario;
use skyhose::config::service::ServiceConfig;
use skyhose::mission::Mission;
use skyhose::rehearsal::{Conditions, FlightRecord, Rehearsal, Report, Shard};

use super::progress::LazyProgress;

/// `skyhose rehearse`.
#[derive(clap::Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct RehearseArgs {
    #[command(subcommand)]
    merge: Option<MergeCommand>,
    #[command(flatten)]
    run: RunArgs,
}

#[derive(clap::Subcommand)]
enum MergeCommand {
    /// Combine shards' flight records (JSON lines) into one report, the same as the
    /// unsharded run's.
    Merge {
        /// The shards' `--out` files.
        #[arg(required = true)]
        flights: Vec<PathBuf>,
        /// The conditions file the campaign flew (for its thresholds).
        #[arg(long)]
        conditions: Option<PathBuf>,
        /// Where to write the report (.json, or .html for people).
        #[arg(long)]
        report: Option<PathBuf>,
        /// Flights the campaign has (a merge short of them is refused).
        #[arg(long)]
        seeds: Option<usize>,
    },
}

#[derive(clap::Args)]
struct RunArgs {
    /// The service configuration (scenario, start, profile, limits, rate).
    #[arg(long)]
    config: Option<PathBuf>,
    /// The mission, as the API takes it (JSON).
    #[arg(long)]
    mission: Option<PathBuf>,
    /// The conditions of the day: distributions per seed, and the go/no-go thresholds.
    #[arg(long)]
    conditions: Option<PathBuf>,
    /// Flights in the campaign.
    #[arg(long, default_value_t = 32)]
    seeds: u64,
    /// The campaign's first seed.
    #[arg(long, default_value_t = 1)]
    first_seed: u64,
    /// Fly this one seed only (a worst flight, again).
    #[arg(long, conflicts_with_all = ["seeds", "shard"])]
    seed: Option<u64>,
    /// Worker threads [default: every core].
    #[arg(long)]
    jobs: Option<usize>,
    /// Fly every n-th seed of the campaign: i/n (0 <= i < n).
    #[arg(long)]
    shard: Option<String>,
    /// Write each flight as a JSON line here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Write the report here (.json, or .html for people).
    #[arg(long)]
    report: Option<PathBuf>,
}

/// Runs `rehearse` or `rehearse merge`.
pub fn run(args: RehearseArgs) -> Result<()> {
    match args.merge {
        Some(MergeCommand::Merge { flights, conditions, report, seeds }) => {
            merge(&flights, conditions.as_deref(), report.as_deref(), seeds)
        }
        None => rehearse(args.run),
    }
}

pub(crate) fn load_conditions(path: Option<&Path>) -> Result<Conditions> {
    match path {
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("--conditions {}", p.display()))?;
            Conditions::from_toml(&text).with_context(|| format!("--conditions {}", p.display()))
        }
        None => Ok(Conditions::default()),
    }
}

fn rehearse(a: RunArgs) -> Result<()> {
    let (Some(config), Some(mission)) = (&a.config, &a.mission) else {
        bail!("rehearse needs --config SERVICE.toml and --mission MISSION.json (or: rehearse merge FLIGHTS...)");
    };
    let cfg = ServiceConfig::load(config).with_context(|| format!("--config {}", config.display()))?;
    let sc = Scenario::load(&cfg.scenario).with_context(|| format!("{}: scenario", config.display()))?;
    let text = std::fs::read_to_string(mission).with_context(|| format!("--mission {}", mission.display()))?;
    let m: Mission = serde_json::from_str(&text).with_context(|| format!("--mission {}", mission.display()))?;
    let conditions = load_conditions(a.conditions.as_deref())?;
    let thresholds = conditions.thresholds;
    let rehearsal = Rehearsal::new(&cfg, sc, m, conditions)?;
    let seeds = match (a.seed, &a.shard) {
        (Some(s), _) => vec![s],
        (None, Some(s)) => Shard::parse(s)?.seeds(a.first_seed, a.seeds),
        (None, None) => Shard::ALL.seeds(a.first_seed, a.seeds),
    };
    if seeds.is_empty() {
        bail!("--seeds {}: no flight to fly", a.seeds);
    }
    let jobs = a.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())).max(1);
    if jobs > 256 {
        bail!("--jobs {jobs}: at most 256");
    }
    let mut out = match &a.out {
        Some(p) => {
            Some(std::io::BufWriter::new(std::fs::File::create(p).with_context(|| format!("--out {}", p.display()))?))
        }
        None => None,
    };
    eprintln!(
        "rehearsing {} flights ({:.1} s of mission each, at most {:.0} s of flight) on {jobs} threads",
        seeds.len(),
        rehearsal.duration(),
        rehearsal.max_seconds()
    );
    let started = Instant::now();
    let records = fly_all(&rehearsal, &seeds, jobs, |r| {
        if let Some(w) = out.as_mut() {
            // A line per flight as it lands (an interrupted campaign keeps what it flew).
            let _ = serde_json::to_writer(&mut *w, r).map(|_| w.write_all(b"\n"));
            let _ = w.flush();
        }
    });
    let wall = started.elapsed().as_secs_f64();
    let flown: f64 = records.iter().map(|r| r.wall_seconds).sum();
    let simulated: f64 = records.iter().map(|r| r.flown).sum();
    let report = Report::of(&records, thresholds);
    println!(
        "{} flights in {wall:.1} s on {jobs} threads ({:.2} flights/s; {:.1} s of CPU per flight; mission time flown {:.0} s)",
        records.len(),
        records.len() as f64 / wall,
        flown / records.len() as f64,
        simulated
    );
    print_summary(&report);
    if let Some(p) = &a.report {
        write_report(p, &report, &rehearsal)?;
    }
    Ok(())
}

/// Flies `seeds` on `jobs` threads; `each` sees every record as it lands (in the order they
/// land); the result is in seed order.
fn fly_all(
    rehearsal: &Rehearsal,
    seeds: &[u64],
    jobs: usize,
    mut each: impl FnMut(&FlightRecord),
) -> Vec<FlightRecord> {
    let next = AtomicUsize::new(0);
    let mut records: Vec<FlightRecord> = Vec::with_capacity(seeds.len());
    let (tx, rx) = std::sync::mpsc::channel::<FlightRecord>();
    std::thread::scope(|s| {
        for _ in 0..jobs.min(seeds.len()) {
            let tx = tx.clone();
            let next = &next;
            s.spawn(move || {
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&seed) = seeds.get(k) else { break };
                    let t = Instant::now();
                    let mut r = rehearsal.fly(seed);
                    r.wall_seconds = t.elapsed().as_secs_f64();
                    if tx.send(r).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        let mut progress = LazyProgress::new("rehearsing");
        for r in rx {
            each(&r);
            records.push(r);
            progress.set(records.len() as f64 / seeds.len() as f64);
        }
    });
    records.sort_by_key(|r| r.seed);
    records
}

fn print_summary(r: &Report) {
    let spread = |s: Option<skyhose::rehearsal::report::Spread>| {
        s.map_or("-".to_string(), |s| format!("median {:.4}, p95 {:.4}, worst {:.4}", s.median, s.p95, s.worst))
    };
    println!("completion {:.3} ({:?})", r.completion_rate, r.outcomes);
    println!("worst |x0 - x0d| [m]: {}", spread(r.x0_error));
    println!("  after the first step [m]: {}", spread(r.x0_error_after_first_step));
    println!("worst hose point error [m]: {}", spread(r.point_error));
    println!("lowest hose point above ground [m]: {}", spread(r.lowest_point));
    println!("peak thrust fraction: {}", spread(r.peak_thrust));
    println!("longest sustained moment saturation [s]: {}", spread(r.longest_saturation));
    println!("most saturated vehicle's share of flown time: {}", spread(r.saturated_share));
    println!(
        "filter resets while flying: {} of {} flights, {} in all",
        r.filter_resets.0, r.flights, r.filter_resets.1
    );
    if !r.failsafes.is_empty() {
        println!("failsafes: {:?}", r.failsafes);
    }
    for w in &r.worst {
        println!(
            "  worst: seed {} {:?} {} {}",
            w.seed,
            w.outcome,
            w.worst_x0_error.map_or("-".into(), |e| format!("{e:.4} m")),
            w.reason.as_deref().unwrap_or("")
        );
    }
    println!("{}", if r.verdict.go { "GO".to_string() } else { format!("NO-GO: {}", r.verdict.missed.join("; ")) });
}

fn write_report(path: &Path, report: &Report, rehearsal: &Rehearsal) -> Result<()> {
    let text = if path.extension().is_some_and(|e| e == "html") {
        let worst = report.worst.first().map(|w| rehearsal.fly_with(w.seed, Some(2.0)).1).unwrap_or_default();
        skyhose::plot::rehearsal::html(report, &worst)
    } else {
        serde_json::to_string_pretty(report)? + "\n"
    };
    std::fs::write(path, text).with_context(|| format!("--report {}", path.display()))
}

fn merge(files: &[PathBuf], conditions: Option<&Path>, report: Option<&Path>, seeds: Option<usize>) -> Result<()> {
    let thresholds = load_conditions(conditions)?.thresholds;
    let mut records: Vec<FlightRecord> = Vec::new();
    for f in files {
        let file = std::fs::File::open(f).with_context(|| format!("{}", f.display()))?;
        for (k, line) in std::io::BufReader::new(file).lines().enumerate() {
            let line = line.with_context(|| format!("{}: line {}", f.display(), k + 1))?;
            if line.trim().is_empty() {
                continue;
            }
            let r: FlightRecord = serde_json::from_str(&line)
                .with_context(|| format!("{}: line {}: not a flight record", f.display(), k + 1))?;
            records.push(r);
        }
    }
    records.sort_by_key(|r| r.seed);
    if let Some(w) = records.windows(2).find(|w| w[0].seed == w[1].seed) {
        bail!("seed {} appears twice: the shards overlap", w[0].seed);
    }
    if let Some(n) = seeds.filter(|&n| n != records.len()) {
        bail!("--seeds {n}: the files hold {} flights", records.len());
    }
    let r = Report::of(&records, thresholds);
    println!("{} flights merged from {} files", records.len(), files.len());
    print_summary(&r);
    if let Some(p) = report {
        let text = if p.extension().is_some_and(|e| e == "html") {
            skyhose::plot::rehearsal::html(&r, &[])
        } else {
            serde_json::to_string_pretty(&r)? + "\n"
        };
        std::fs::write(p, text).with_context(|| format!("--report {}", p.display()))?;
    }
    Ok(())
}

/// `skyhose bench rehearsal`: the README demo mission (configs/default.toml, its take-off and
/// landing included; configs/missions/demo.json) flown `seeds` times on one thread, the
/// default conditions: simulated time against wall time per flight.
pub fn bench(seeds: u64) -> Result<()> {
    let config = Path::new("configs/default.toml");
    let cfg = ServiceConfig::load(config).context("configs/default.toml: run from the repository")?;
    let sc = Scenario::load(&cfg.scenario)?;
    let text = std::fs::read_to_string("configs/missions/demo.json").context("configs/missions/demo.json")?;
    let m: Mission = serde_json::from_str(&text)?;
    let rehearsal = Rehearsal::new(&cfg, sc, m, Conditions::default())?;
    println!("| seed | outcome | plant time [s] | mission time [s] | wall [s] | x real time |");
    println!("| ---: | --- | ---: | ---: | ---: | ---: |");
    let (mut sim, mut wall) = (0.0, 0.0);
    for seed in 1..=seeds.max(1) {
        let t = Instant::now();
        let r = rehearsal.fly(seed);
        let w = t.elapsed().as_secs_f64();
        println!(
            "| {seed} | {:?} | {:.1} | {:.1} | {w:.2} | {:.1} |",
            r.outcome,
            r.simulated,
            r.flown,
            r.simulated / w
        );
        sim += r.simulated;
        wall += w;
    }
    println!(
        "one thread: {:.1} s of flight in {wall:.2} s: {:.1}x real time per core, {:.3} flights/s per core",
        sim,
        sim / wall,
        seeds.max(1) as f64 / wall
    );
    Ok(())
}
