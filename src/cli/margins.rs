//! `skyhose margins`: one rehearsal flight with identification on (virtual time, the flight
//! manager against the emulated fleet). It prints each vehicle's identified attitude loop
//! and the margins of the cascade designed on it, per vehicle channel.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use skyhose::config::Scenario;
use skyhose::config::service::ServiceConfig;
use skyhose::control::margins::ChannelMargin;
use skyhose::mission::Mission;
use skyhose::rehearsal::flight::Rehearsal;

/// `skyhose margins`.
#[derive(clap::Args)]
pub struct MarginsArgs {
    /// The service configuration (identification is switched on whatever it says).
    #[arg(long, default_value = "configs/bench-air-identify.toml")]
    config: PathBuf,
    /// The mission flown after the identification.
    #[arg(long, default_value = "configs/missions/faults.json")]
    mission: PathBuf,
    /// The conditions of the day: the vehicles' autopilots, parameters and airframes.
    #[arg(long)]
    conditions: Option<PathBuf>,
    /// The seed flown.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

/// Runs it.
pub fn run(a: MarginsArgs) -> Result<()> {
    let mut cfg = ServiceConfig::load(&a.config).with_context(|| format!("--config {}", a.config.display()))?;
    cfg.identify = true;
    let sc = Scenario::load(&cfg.scenario).with_context(|| format!("{}: scenario", a.config.display()))?;
    let text = std::fs::read_to_string(&a.mission).with_context(|| format!("--mission {}", a.mission.display()))?;
    let m: Mission = serde_json::from_str(&text).with_context(|| format!("--mission {}", a.mission.display()))?;
    let conditions = super::rehearse::load_conditions(a.conditions.as_deref())?;
    let r = Rehearsal::new(&cfg, sc, m, conditions)?.fly(a.seed);
    println!("seed {}: {:?}, {}", r.seed, r.outcome, r.reason.as_deref().unwrap_or(""));
    if r.identified.is_empty() {
        bail!("no identification took place (the flight ended before the mission's clock could start)");
    }
    println!("\n| vehicle | channel | τ [ms] | delay [ms] | gain | misfit |");
    println!("| ---: | --- | ---: | ---: | ---: | ---: |");
    for (j, f) in r.identified.iter().enumerate() {
        match f {
            Some(f) => {
                for (axis, l) in [("x", f.x), ("y", f.y)] {
                    println!(
                        "| {j} | tilt {axis} | {:.0} | {:.0} | {:.2} | {:.2} |",
                        l.tau * 1e3,
                        l.delay * 1e3,
                        l.gain,
                        l.misfit
                    );
                }
            }
            None => println!("| {j} | – | not identified | | | |"),
        }
    }
    let Some((coarse, fine)) = &r.margins else { bail!("no margins: the cascade was not redesigned") };
    println!("\nMargins of the cascade on the identified loops (loop broken at one thrust-vector");
    println!("component of one vehicle, the others closed; state feedback, the estimator not in it):\n");
    println!("| vehicle | channel | gain | phase margin [°] | crossover [rad/s] | delay margin [ms] | gain margin |");
    println!("| ---: | --- | --- | ---: | ---: | ---: | ---: |");
    let axis = ["x", "y", "z"];
    let row = |name: &str, m: &ChannelMargin| {
        println!(
            "| {} | {} | {name} | {:.0} | {:.1} | {:.0} | {:.2} |",
            m.vehicle,
            axis[m.axis.min(2)],
            m.phase_margin,
            m.crossover,
            m.delay_margin * 1e3,
            m.gain_margin
        );
    };
    coarse.iter().for_each(|m| row("coarse", m));
    fine.iter().for_each(|m| row("fine", m));
    Ok(())
}
