//! `skyhose sim`: open-loop or closed-loop runs of a scenario, with trace, figures and
//! summary.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::ValueEnum;

use super::progress::LazyProgress;
use skyhose::config::Scenario;
use skyhose::config::schema::ControllerKind;
use skyhose::estimate::EkfConfig;
use skyhose::model::{ChainDynamics, DenseDynamics, Dynamics, SystemParams};
use skyhose::scenario::floor::NoiseAwareChoice;
use skyhose::scenario::{EstimatorKind, FlightRecord, StateSource, build_controller_with, fly, summarize};
use skyhose::sim::{Accuracy, RunOutcome, Sample, run_open_loop};
use skyhose::trace::TraceWriter;

/// Samples of the figures and summary: every this many plant steps (10 ms at 1 ms).
const RECORD_EVERY: usize = 10;
/// Hose snapshots, as fractions of the run.
const SNAPSHOT_FRACTIONS: [f64; 6] = [0.0, 0.05, 0.1, 0.2, 0.5, 1.0];

/// Which inputs drive the run.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum, Debug)]
pub enum ControllerArg {
    /// The paper's finite-horizon LQR.
    Lqr,
    /// The paper's baseline: position control with cable feed-forward.
    Ff,
    /// The flat feed-forward inputs only.
    OpenLoop,
    /// Constant inputs (the equilibrium's thrusts or `[open_loop]`), no trajectory.
    Constant,
}

/// What the controller is fed.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum, Debug)]
pub enum EstimatorArg {
    /// The simulator's true state.
    Truth,
    /// The EKF on simulated telemetry (`[sensors]`).
    Ekf,
    /// The quasi-static shape of the measured formation.
    QuasiStatic,
}

/// Equations of motion to integrate in constant-input runs.
#[derive(Clone, Copy, ValueEnum, Debug)]
pub enum Formulation {
    /// Link tensions, linear in n (default).
    Chain,
    /// The paper's dense mass matrix, O(n³).
    Dense,
}

/// Arguments of `sim`.
#[derive(clap::Args, Debug)]
#[command(allow_negative_numbers = true)]
pub struct SimArgs {
    /// Scenario TOML file (see configs/scenarios/).
    #[arg(long)]
    pub scenario: PathBuf,
    /// Controllers to fly, comma separated; the first writes the trace, all appear in the
    /// figure and summary [default: the scenario's control.controller].
    #[arg(long, value_enum, value_delimiter = ',')]
    pub controller: Vec<ControllerArg>,
    /// Simulated time in seconds [default: the scenario's sim.duration].
    #[arg(long)]
    pub duration: Option<f64>,
    /// Integration step in seconds [default: the scenario's sim.dt].
    #[arg(long)]
    pub dt: Option<f64>,
    /// Write one CSV row every this many steps [default: the scenario's sim.sample_every].
    #[arg(long)]
    pub sample_every: Option<usize>,
    /// CSV trace output (columns in README.md).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Error figure (SVG); the hose snapshots go to the same name with `-snapshots.svg`.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Summary JSON (an array, one object per controller: final and peak errors, settling
    /// times, wall time).
    #[arg(long)]
    pub summary: Option<PathBuf>,
    /// The state the controller uses: truth, or an estimate from simulated telemetry.
    #[arg(long, value_enum, default_value_t = EstimatorArg::Truth)]
    pub estimator: EstimatorArg,
    /// Seed of the simulated sensor noise [default: the scenario's sensors.seed].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Equations of motion for `--controller constant`.
    #[arg(long, value_enum, default_value_t = Formulation::Chain)]
    pub dynamics: Formulation,
    /// Use the high-accuracy reference mode (16 substeps per step) for constant-input runs.
    #[arg(long)]
    pub reference: bool,
}

fn apply_overrides(sc: &mut Scenario, args: &SimArgs) -> Result<()> {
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
    if let Some(seed) = args.seed {
        sc.telemetry.seed = seed;
    }
    Ok(())
}

/// Runs `skyhose sim`.
pub fn run(args: SimArgs) -> Result<()> {
    let mut sc = Scenario::load(&args.scenario)?;
    apply_overrides(&mut sc, &args)?;
    let controllers = if args.controller.is_empty() {
        vec![match sc.control.controller {
            ControllerKind::Lqr => ControllerArg::Lqr,
            ControllerKind::Ff => ControllerArg::Ff,
            ControllerKind::OpenLoop => ControllerArg::OpenLoop,
        }]
    } else {
        args.controller.clone()
    };
    if controllers.contains(&ControllerArg::Constant) {
        if controllers.len() > 1 || args.plot.is_some() || args.summary.is_some() {
            bail!("--controller constant runs alone and writes only the trace (no --plot or --summary)");
        }
        return match args.dynamics {
            Formulation::Chain => constant(&sc, ChainDynamics::new(), args.out.as_deref()),
            Formulation::Dense => constant(&sc, DenseDynamics::new(), args.out.as_deref()),
        };
    }
    closed_loop(&sc, &controllers, &args)
}

fn trace_writer(path: Option<&Path>, p: &SystemParams) -> Result<Option<TraceWriter<BufWriter<File>>>> {
    path.map(|path| {
        let file = File::create(path).with_context(|| format!("creating {}", path.display()))?;
        Ok(TraceWriter::new(BufWriter::new(file), p)?)
    })
    .transpose()
}

fn constant<D: Dynamics>(sc: &Scenario, dynamics: D, out: Option<&Path>) -> Result<()> {
    let p = &sc.system;
    let mut writer = trace_writer(out, p)?;
    let mut progress = LazyProgress::new("simulating");
    let mut io_error = None;
    let (mut e0, mut e_last, mut worst) = (None, 0.0, 0.0_f64);
    let mut state = sc.initial.clone();
    let outcome = run_open_loop(p, dynamics, &mut state, &sc.inputs, &[], &sc.run, |s| {
        e0.get_or_insert(s.energy);
        e_last = s.energy;
        worst = worst.max(s.constraint_err);
        write_sample(&mut writer, &mut io_error, p, s);
        progress.set(s.t / sc.run.duration.max(1e-9));
    });
    finish_trace(writer, io_error)?;
    match outcome {
        RunOutcome::Completed { steps } => println!(
            "{}: {steps} steps of {} s in {:.3} s wall; energy {:.9} -> {:.9} J; max constraint error {:.2e}",
            sc.name,
            sc.run.dt,
            progress.elapsed(),
            e0.unwrap_or(0.0),
            e_last,
            worst
        ),
        RunOutcome::Diverged { t } => bail!("{}: the simulation diverged at t = {t} s (try a smaller --dt)", sc.name),
    }
    if let Some(path) = out {
        println!("trace written to {}", path.display());
    }
    Ok(())
}

fn write_sample(
    writer: &mut Option<TraceWriter<BufWriter<File>>>,
    error: &mut Option<std::io::Error>,
    p: &SystemParams,
    s: &Sample,
) {
    if let (Some(w), None) = (writer.as_mut(), &error) {
        if let Err(e) = w.write(p, s) {
            *error = Some(e);
        }
    }
}

fn finish_trace(writer: Option<TraceWriter<BufWriter<File>>>, error: Option<std::io::Error>) -> Result<()> {
    if let Some(e) = error {
        return Err(e).context("writing the trace");
    }
    if let Some(w) = writer {
        w.finish().context("flushing the trace")?;
    }
    Ok(())
}

fn gcd(a: usize, b: usize) -> usize {
    if b == 0 { a.max(1) } else { gcd(b, a % b) }
}

fn kind(c: ControllerArg) -> ControllerKind {
    match c {
        ControllerArg::Lqr => ControllerKind::Lqr,
        ControllerArg::Ff => ControllerKind::Ff,
        ControllerArg::OpenLoop | ControllerArg::Constant => ControllerKind::OpenLoop,
    }
}

fn closed_loop(sc: &Scenario, controllers: &[ControllerArg], args: &SimArgs) -> Result<()> {
    let snapshots: Vec<f64> = SNAPSHOT_FRACTIONS.iter().map(|f| f * sc.run.duration).collect();
    let mut records: Vec<FlightRecord> = Vec::new();
    let mut summaries = Vec::new();
    let choice = if sc.control.noise_aware {
        let choice = skyhose::scenario::floor::noise_aware_weights(sc, &EkfConfig::default())?;
        print_noise_aware_choice(&choice);
        Some(choice)
    } else {
        None
    };
    for (k, &c) in controllers.iter().enumerate() {
        let mut design = LazyProgress::new("solving the Riccati equation");
        let mut controller = build_controller_with(sc, kind(c), choice.as_ref(), |f| design.set(f))?;
        let design_time = design.elapsed();
        drop(design);
        let p = &sc.plant;
        let mut writer = if k == 0 { trace_writer(args.out.as_deref(), p)? } else { None };
        let mut io_error = None;
        let mut progress = LazyProgress::new("flying");
        // Sample at the gcd of the trace and record intervals; the trace takes every k-th.
        let every = gcd(sc.run.sample_every, RECORD_EVERY);
        let trace_stride = sc.run.sample_every / every;
        let mut calls = 0usize;
        let kind = match args.estimator {
            EstimatorArg::Truth => EstimatorKind::Truth,
            EstimatorArg::Ekf => EstimatorKind::Ekf,
            EstimatorArg::QuasiStatic => EstimatorKind::QuasiStatic,
        };
        let mut source = StateSource::new(sc, kind, EkfConfig::default());
        let record = fly(sc, controller.as_mut(), &mut source, every, &snapshots, |s| {
            if calls % trace_stride == 0 {
                write_sample(&mut writer, &mut io_error, p, s);
            }
            calls += 1;
            progress.set(s.t / sc.run.duration.max(1e-9));
        })?;
        finish_trace(writer, io_error)?;
        let mut summary = summarize(&record);
        summary.wall_time = Some(progress.elapsed());
        summary.design_time = Some(design_time);
        if kind == EstimatorKind::Ekf {
            match skyhose::scenario::floor::floor_at(sc, &*controller, &EkfConfig::default(), sc.run.duration) {
                Some(Ok(f)) => {
                    summary.floor_x0_rms = Some(f.x0_rms);
                    println!(
                        "closed-loop floor (plant + filter + gain, linear, for these sensors): |x0 - x0d| RMS {:.3e} m, filter |x0^ - x0| {:.3e} m, links {:.3} deg; command RMS thrust {:.3e} N, moment {:.3e} N m; spectral radius {:.5}",
                        f.x0_rms,
                        f.x0_estimate_rms,
                        f.link_estimate_rms_deg,
                        f.thrust_rms,
                        f.moment_rms,
                        f.spectral_radius
                    );
                }
                Some(Err(e)) => println!("closed-loop floor: none ({e})"),
                None => {}
            }
        }
        println!(
            "{} / {}: {}; final |x0 - x0d| = {:.3e} m, max Psi_q = {:.3e}, max Psi_R = {:.3e}; late swing max Psi_q = {:.3e}; last 2 s max |x0 - x0d| = {:.3e} m, last 5 s RMS = {:.3e} m; design {:.3} s, flight {:.3} s",
            summary.scenario,
            summary.controller,
            summary.outcome,
            summary.final_x0_error,
            summary.final_psi_q,
            summary.final_psi_R,
            summary.late_psi_q,
            summary.late_x0_error,
            summary.late_x0_rms,
            design_time,
            progress.elapsed()
        );
        summaries.push(summary);
        records.push(record);
    }
    if let Some(path) = &args.plot {
        let refs: Vec<&FlightRecord> = records.iter().collect();
        let title = format!(
            "{}: {}",
            sc.name,
            controllers.iter().map(|c| format!("{c:?}").to_lowercase()).collect::<Vec<_>>().join(" vs ")
        );
        skyhose::plot::errors_figure(&refs, path, &title)
            .map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))?;
        let snap =
            path.with_file_name(format!("{}-snapshots.svg", path.file_stem().unwrap_or_default().to_string_lossy()));
        let quads: Vec<usize> = sc.system.quads().iter().map(|q| q.index).collect();
        let title = format!("{} ({}): hose snapshots, desired in red", sc.name, records[0].controller);
        skyhose::plot::snapshots_figure(&records[0], &quads, &snap, &title)
            .map_err(|e| anyhow::anyhow!("writing {}: {e}", snap.display()))?;
        println!("figures written to {} and {}", path.display(), snap.display());
    }
    if let Some(path) = &args.summary {
        let mut f = BufWriter::new(File::create(path).with_context(|| format!("creating {}", path.display()))?);
        serde_json::to_writer_pretty(&mut f, &summaries)?;
        f.flush()?;
    }
    Ok(())
}

/// `[control.lqr] noise_aware`: every candidate δx_0 weight with its floor and command noise.
fn print_noise_aware_choice(choice: &NoiseAwareChoice) {
    println!(
        "noise-aware δx0 weight (floor about the desired state at the end; admissible: 3 σ of command noise within the limits):"
    );
    for (w, f, ok, limit) in &choice.candidates {
        match f {
            Ok(f) => println!(
                "  {w:>9.3}: floor |x0 - x0d| RMS {:.3e} m, thrust RMS {:.3e} N, moment axis RMS {:.3e} N m, engage radius {:.3} m{}",
                f.x0_rms,
                f.thrust_rms,
                f.moment_axis_rms,
                limit,
                if *ok { "" } else { "  (inadmissible)" }
            ),
            Err(e) => println!("  {w:>9.3}: none ({e})"),
        }
    }
    println!(
        "  chosen: {:.3} (flown inside {:.3} m of position error at the least, the configured gain outside)",
        choice.x0_weight, choice.engage_radius
    );
}
