//! The `skyhose` command line: `sim`, `equilibrium`, `plan`, `linearize` and `bench`.

mod cli;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "skyhose", version, about = "Ground control for a team of quadrotors carrying one flexible hose")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate a scenario (closed loop with a controller, or with constant inputs) and write
    /// a trace, figures and a summary.
    Sim(cli::sim::SimArgs),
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
    /// Export the linearised dynamics A, B, C (full and reduced) at a time, as JSON.
    Linearize {
        /// Scenario TOML file.
        #[arg(long)]
        scenario: PathBuf,
        /// Time along the scenario's trajectory [s].
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        t: f64,
        /// Output JSON file (format in README.md).
        #[arg(long)]
        out: PathBuf,
    },
    /// Which directions of the hose state a sensor set can see (observability Gramian).
    Observability {
        /// Scenario TOML file.
        #[arg(long)]
        scenario: PathBuf,
        /// Horizon of the Gramian [s].
        #[arg(long, default_value_t = 2.0)]
        horizon: f64,
    },
    /// Run the scenario's fleet as emulated PX4-like MAVLink vehicles on UDP (no service).
    Emulate {
        #[command(flatten)]
        fleet: FleetArgs,
    },
    /// Fly the scenario's formation: listen for each vehicle's telemetry on UDP, estimate the
    /// hose, stream cascaded-LQR attitude + thrust setpoints, switch the vehicles to OFFBOARD.
    Serve(cli::serve::ServeArgs),
    /// Rehearse a mission before it flies: the service's flight manager flies it in virtual
    /// time against the emulated fleet, once per seed, under the conditions of the day; a
    /// report with go/no-go (`rehearse merge` combines shards).
    Rehearse(cli::rehearse::RehearseArgs),
    /// Identify the vehicles' attitude loops in one rehearsal flight and print the margins
    /// of the cascade designed on them, per vehicle channel.
    Margins(cli::margins::MarginsArgs),
    /// Serve a recorded run's journal to the API (and the dashboard) as if live.
    Replay(cli::replay::ReplayArgs),
    /// Print benchmark figures.
    Bench {
        #[command(subcommand)]
        which: BenchCommand,
    },
}

/// The fleet on UDP, as `emulate` and `serve` both address it.
#[derive(clap::Args)]
struct FleetArgs {
    /// Scenario TOML file (system, formation, trajectory and plant step).
    #[arg(long, alias = "config")]
    scenario: PathBuf,
    /// Stop after this many seconds (default: until Ctrl-C).
    #[arg(long)]
    duration: Option<f64>,
    /// Vehicle j's link is 127.0.0.1:(this + j), the ground side, PX4 SITL style.
    #[arg(long, default_value_t = skyhose::emulator::udp::DEFAULT_GCS_PORT_BASE)]
    gcs_port_base: u16,
    /// System id of vehicle 0 (vehicle j is this + j).
    #[arg(long, default_value_t = 1)]
    sysid_base: u8,
    /// Where the vehicles start: air (armed, holding) or ground (disarmed, the hose lying
    /// under them at z = 0).
    #[arg(long, default_value = "air")]
    start: String,
    /// The autopilot the vehicles speak: px4 or ardupilot.
    #[arg(long, default_value = "px4")]
    profile: skyhose::link::profile::Profile,
    /// A parameter the vehicles start with, NAME=VALUE (repeatable).
    #[arg(long = "param", value_name = "NAME=VALUE")]
    params: Vec<String>,
    /// The loops the vehicles fly: geometric (the service's own model) or native (their
    /// autopilot's own attitude and rate loops, mixer and motors).
    #[arg(long, default_value = "geometric")]
    loops: String,
}

#[derive(Subcommand)]
enum BenchCommand {
    /// Every figure below in one run, as one table (about a minute).
    All,
    /// The service under API load during a mission: control-tick latency idle and loaded,
    /// API throughput, live streams, memory (`--seconds 1800`: the soak).
    Load(cli::bench_load::LoadArgs),
    /// Cost of one dynamics evaluation and of 10 s of simulation versus n, both formulations.
    Dynamics {
        /// Numbers of links to measure.
        #[arg(long, value_delimiter = ',', default_values_t = [5usize, 10, 20, 50, 100, 200, 500, 1000])]
        n: Vec<usize>,
        /// Integration step in seconds.
        #[arg(long, default_value_t = 1e-3)]
        dt: f64,
    },
    /// Cost of one flatness sample and the dynamics residual of flat trajectories versus n.
    Flatness {
        /// Numbers of links to measure.
        #[arg(long, value_delimiter = ',', default_values_t = [2usize, 5, 10, 20, 50])]
        n: Vec<usize>,
    },
    /// Riccati solve and control-step cost on the paper's setpoint-2quad system.
    Control,
    /// The service's control tick, start-up design, planning and memory for long hoses
    /// under big teams (n links of 0.5 m charged fire hose, v heavy-lift vehicles).
    Scale {
        /// Numbers of links.
        #[arg(long, value_delimiter = ',', default_values_t = [10usize, 20, 50, 100])]
        n: Vec<usize>,
        /// Team sizes.
        #[arg(long, value_delimiter = ',', default_values_t = [2usize, 4, 6, 8])]
        vehicles: Vec<usize>,
        /// Steady ticks timed per cell (after the first).
        #[arg(long, default_value_t = 200)]
        ticks: usize,
    },
    /// The paper's cost study: 10 s under ff for n links of a 1 m, 1 kg hose.
    Simtime {
        /// Numbers of links to measure.
        #[arg(long, value_delimiter = ',', default_values_t = [2usize, 4, 6, 8, 10, 20, 50, 100, 200])]
        n: Vec<usize>,
    },
    /// Mission validation's wall time against the mission's length (bounded by its samples).
    Validation,
    /// Rehearsal speed: the README demo mission flown in virtual time on one thread.
    Rehearsal {
        /// Flights to time.
        #[arg(long, default_value_t = 4)]
        seeds: u64,
    },
    /// Telemetry-in to setpoint-out latency of the 100 Hz tick: 3 emulated vehicles, n = 10, EKF on.
    Latency {
        /// Seconds of flight to measure.
        #[arg(long, default_value_t = 10.0)]
        seconds: f64,
        /// With the disturbance states and their cancellation (`[control] offset_free`).
        #[arg(long)]
        offset_free: bool,
    },
}

fn main() -> ExitCode {
    // Events (link loss, failsafes, resets) to stderr; results stay on stdout.
    use std::io::IsTerminal;
    let cli = Cli::parse();
    // A rehearsal flies hundreds of flights: their team events would drown the report.
    let quiet = matches!(
        cli.command,
        Command::Rehearse(_) | Command::Margins(_) | Command::Bench { which: BenchCommand::Rehearsal { .. } }
    );
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_target(false)
        .with_ansi(std::io::stderr().is_terminal())
        .with_max_level(if quiet { tracing::Level::ERROR } else { tracing::Level::INFO })
        .init();
    let result = match cli.command {
        Command::Sim(args) => cli::sim::run(args),
        Command::Equilibrium { scenario } => cli::inspect::equilibrium(&scenario),
        Command::Plan { scenario, times, out } => cli::inspect::plan(&scenario, times.as_deref(), &out),
        Command::Linearize { scenario, t, out } => cli::inspect::linearize(&scenario, t, &out),
        Command::Observability { scenario, horizon } => cli::inspect::observability(&scenario, horizon),
        Command::Emulate { fleet: f } => cli::inspect::emulate(&cli::inspect::EmulateArgs {
            scenario: f.scenario,
            duration: f.duration,
            gcs_port_base: f.gcs_port_base,
            sysid_base: f.sysid_base,
            start: f.start,
            profile: f.profile,
            params: f.params,
            loops: f.loops,
        }),
        Command::Serve(args) => cli::serve::run(args),
        Command::Replay(args) => cli::replay::run(args),
        Command::Rehearse(args) => cli::rehearse::run(args),
        Command::Margins(args) => cli::margins::run(args),
        Command::Bench { which } => match which {
            BenchCommand::All => cli::bench_all::run(),
            BenchCommand::Load(args) => cli::bench_load::run(args),
            BenchCommand::Dynamics { n, dt } => cli::inspect::bench_dynamics(&n, dt),
            BenchCommand::Flatness { n } => {
                print!("{}", skyhose::bench::flatness::flatness_report(&skyhose::bench::flatness::flatness_table(&n)));
                Ok(())
            }
            BenchCommand::Control => cli::inspect::bench_control(),
            BenchCommand::Scale { n, vehicles, ticks } => cli::inspect::bench_scale(&n, &vehicles, ticks),
            BenchCommand::Simtime { n } => cli::inspect::bench_simtime(&n),
            BenchCommand::Latency { seconds, offset_free } => cli::inspect::bench_latency(seconds, offset_free),
            BenchCommand::Rehearsal { seeds } => cli::rehearse::bench(seeds),
            BenchCommand::Validation => {
                print!("{}", skyhose::bench::mission::validation_report(&skyhose::bench::mission::validation_table()));
                Ok(())
            }
        },
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
