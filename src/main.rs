//! The `skyhose` command line: `sim`, `equilibrium`, `plan` and `bench`.

use std::fs::File;
use std::io::{BufWriter, IsTerminal};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};

use skyhose::bench;
use skyhose::config::Scenario;
use skyhose::export::{EquilibriumDoc, PlanSampleDoc, parse_times};
use skyhose::model::{ChainDynamics, DenseDynamics, Dynamics};
use skyhose::sim::{Accuracy, RunOutcome, run_open_loop};
use skyhose::trace::TraceWriter;

/// A run shows a progress bar once it has taken this long (and only on a terminal).
const PROGRESS_AFTER: Duration = Duration::from_secs(1);

#[derive(Parser)]
#[command(name = "skyhose", version, about = "Ground control for a team of quadrotors carrying one flexible hose")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate a scenario open loop (constant inputs) and write a CSV trace.
    Sim(SimArgs),
    /// Print the scenario's static hanging equilibrium as JSON (format in README.md).
    Equilibrium {
        /// Scenario TOML file.
        #[arg(long)]
        scenario: PathBuf,
    },
    /// Write the scenario's desired trajectory (every state and input from flatness) as JSON.
    Plan {
        /// Scenario TOML file (its [trajectory], or holding its equilibrium).
        #[arg(long)]
        scenario: PathBuf,
        /// Sample times t0:dt:t1 in seconds [default: 0:0.01:the scenario's sim.duration].
        #[arg(long, allow_hyphen_values = true)]
        times: Option<String>,
        /// Output JSON file (format in README.md).
        #[arg(long)]
        out: PathBuf,
    },
    /// Print benchmark figures.
    Bench {
        #[command(subcommand)]
        which: BenchCommand,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum Formulation {
    /// Link tensions, linear in n (default).
    Chain,
    /// The paper's dense mass matrix, O(n³).
    Dense,
}

#[derive(clap::Args)]
#[command(allow_negative_numbers = true)]
struct SimArgs {
    /// Scenario TOML file (see configs/scenarios/).
    #[arg(long)]
    scenario: PathBuf,
    /// Simulated time in seconds [default: the scenario's sim.duration].
    #[arg(long)]
    duration: Option<f64>,
    /// Integration step in seconds [default: the scenario's sim.dt].
    #[arg(long)]
    dt: Option<f64>,
    /// Write one CSV row every this many steps [default: the scenario's sim.sample_every].
    #[arg(long)]
    sample_every: Option<usize>,
    /// CSV trace output (columns in README.md); without it only a summary is printed.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Equations of motion to integrate.
    #[arg(long, value_enum, default_value_t = Formulation::Chain)]
    dynamics: Formulation,
    /// Use the high-accuracy reference mode (16 substeps per step).
    #[arg(long)]
    reference: bool,
}

#[derive(Subcommand)]
enum BenchCommand {
    /// Cost of one dynamics evaluation and of 10 s of simulation versus n, both formulations.
    Dynamics {
        /// Numbers of links to measure.
        #[arg(long, value_delimiter = ',', default_values_t = [5usize, 10, 20, 50, 100, 200, 500, 1000])]
        n: Vec<usize>,
        /// Integration step in seconds.
        #[arg(long, default_value_t = 1e-3)]
        dt: f64,
    },
    /// Cost of one flatness sample and the dynamics residual of the flat trajectory versus n.
    Flatness {
        /// Numbers of links to measure.
        #[arg(long, value_delimiter = ',', default_values_t = [2usize, 5, 10, 20, 50])]
        n: Vec<usize>,
    },
}

fn main() -> ExitCode {
    let result = match Cli::parse().command {
        Command::Sim(args) => sim(args),
        Command::Equilibrium { scenario } => equilibrium(&scenario),
        Command::Plan { scenario, times, out } => plan(&scenario, times.as_deref(), &out),
        Command::Bench { which: BenchCommand::Dynamics { n, dt } } => bench_dynamics(&n, dt),
        Command::Bench { which: BenchCommand::Flatness { n } } => {
            print!("{}", bench::flatness::flatness_report(&bench::flatness::flatness_table(&n)));
            Ok(())
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn equilibrium(path: &std::path::Path) -> Result<()> {
    let sc = Scenario::load(path)?;
    let Some(eq) = &sc.equilibrium else {
        bail!("{}: the initial state is explicit, so there is no equilibrium to print", path.display());
    };
    println!("{}", serde_json::to_string_pretty(&EquilibriumDoc::from(eq))?);
    Ok(())
}

fn plan(path: &std::path::Path, times: Option<&str>, out: &std::path::Path) -> Result<()> {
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

fn sim(args: SimArgs) -> Result<()> {
    let mut sc = Scenario::load(&args.scenario)?;
    if let Some(d) = args.duration {
        if !(d.is_finite() && d >= 0.0) {
            bail!("--duration {d}: must be finite and >= 0");
        }
        sc.run.duration = d;
    }
    if let Some(dt) = args.dt {
        if !(dt.is_finite() && dt > 0.0) {
            bail!("--dt {dt}: must be finite and > 0");
        }
        sc.run.dt = dt;
    }
    if let Some(k) = args.sample_every {
        if k == 0 {
            bail!("--sample-every 0: must be >= 1");
        }
        sc.run.sample_every = k;
    }
    if args.reference {
        sc.run.accuracy = Accuracy::Reference;
    }
    match args.dynamics {
        Formulation::Chain => simulate(&sc, ChainDynamics::new(), args.out),
        Formulation::Dense => simulate(&sc, DenseDynamics::new(), args.out),
    }
}

fn simulate<D: Dynamics>(sc: &Scenario, dynamics: D, out: Option<PathBuf>) -> Result<()> {
    let p = &sc.system;
    let mut writer = match &out {
        Some(path) => {
            let file = File::create(path).with_context(|| format!("creating {}", path.display()))?;
            Some(TraceWriter::new(BufWriter::new(file), p)?)
        }
        None => None,
    };
    let started = Instant::now();
    let mut bar: Option<ProgressBar> = None;
    let mut io_error = None;
    let (mut e0, mut e_last, mut worst_constraint) = (None, 0.0, 0.0_f64);
    let mut state = sc.initial.clone();
    let outcome = run_open_loop(p, dynamics, &mut state, &sc.inputs, &[], &sc.run, |s| {
        e0.get_or_insert(s.energy);
        e_last = s.energy;
        worst_constraint = worst_constraint.max(s.constraint_err);
        if let (Some(w), None) = (writer.as_mut(), &io_error) {
            if let Err(e) = w.write(p, s) {
                io_error = Some(e);
            }
        }
        if bar.is_none() && started.elapsed() > PROGRESS_AFTER && std::io::stderr().is_terminal() {
            let b = ProgressBar::new((sc.run.duration * 1000.0) as u64);
            b.set_style(
                ProgressStyle::with_template("{bar:40} {pos}/{len} ms simulated, eta {eta}").expect("static template"),
            );
            bar = Some(b);
        }
        if let Some(b) = &bar {
            b.set_position((s.t * 1000.0) as u64);
        }
    });
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    if let Some(e) = io_error {
        return Err(e).context("writing the trace");
    }
    if let Some(w) = writer {
        w.finish().context("flushing the trace")?;
    }
    let wall = started.elapsed();
    match outcome {
        RunOutcome::Completed { steps } => println!(
            "{}: {steps} steps of {} s in {:.3} s wall; energy {:.9} -> {:.9} J; max constraint error {:.2e}",
            sc.name,
            sc.run.dt,
            wall.as_secs_f64(),
            e0.unwrap_or(0.0),
            e_last,
            worst_constraint
        ),
        RunOutcome::Diverged { t } => bail!("{}: the simulation diverged at t = {t} s (try a smaller --dt)", sc.name),
    }
    if let Some(path) = out {
        println!("trace written to {}", path.display());
    }
    Ok(())
}

fn bench_dynamics(ns: &[usize], dt: f64) -> Result<()> {
    if !(dt.is_finite() && dt > 0.0) {
        bail!("--dt {dt}: must be finite and > 0");
    }
    let rows = bench::dynamics_table(ns, dt, |n| eprintln!("measuring n = {n} ..."));
    print!("{}", bench::dynamics_report(&rows, dt));
    Ok(())
}
