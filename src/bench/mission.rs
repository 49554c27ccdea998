//! What validating a mission costs: the check's wall time against the mission's length, to
//! show it is bounded ([`crate::mission::MAX_SAMPLES`]) whatever the mission asks for.

use std::time::{Duration, Instant};

use nalgebra::Vector3;

use crate::flatness::Equilibrium;
use crate::mission::{Formation, Mission, Sine, Step, TrackTrajectory, compile, formation_x0, sample_times, validate};
use crate::safety::Limits;

/// One mission's validation.
#[derive(Debug, Clone)]
pub struct ValidationRow {
    /// What the mission is.
    pub name: &'static str,
    /// Its flown duration \[s\].
    pub duration: f64,
    /// States checked.
    pub samples: usize,
    /// Compile + validate, the best of three.
    pub wall: Duration,
    /// What validation said (ok, or the error's field).
    pub outcome: String,
}

fn hold(d: f64) -> Step {
    Step::Hold { formation: None, duration: d }
}

fn sines(f: f64, d: f64) -> Step {
    let axes = [vec![Sine { amplitude: 0.001, frequency: f, phase: 0.0 }], vec![], vec![]];
    Step::Track { trajectory: TrackTrajectory::Sines { axes }, duration: d, ramp: Some(3.0) }
}

/// The missions: an hour's hold (as the API's contract test sends), the same with an endless
/// battery (so the trajectory is checked), 200 steps, and the longest fast track accepted.
pub fn validation_table() -> Vec<ValidationRow> {
    let (p, _, _) = super::two_quad_system(10, 1.0, 0.1);
    let eq = Equilibrium::from_positions(&p, &[Vector3::zeros(), Vector3::new(0.6, 0.0, 0.0)], &[0.0, 0.0])
        .expect("benchmark formation is reachable");
    let start = formation_x0(&p, &eq, [0.0, 0.0], 2.5);
    let max_thrust: Vec<f64> = p.quads().iter().map(|q| 2.0 * q.mass * p.g()).collect();
    let endless = Limits { endurance: 1e6, ..Limits::default() };
    let moves: Vec<Step> = (0..200)
        .map(|k| Step::Move {
            formation: Formation { x0: None, offset: Some([if k % 2 == 0 { 0.2 } else { -0.2 }, 0.0, 0.0]) },
            duration: 4.0,
        })
        .collect();
    let cases: Vec<(&'static str, Vec<Step>, Limits)> = vec![
        ("hold 3600 s (battery refuses)", vec![hold(3600.0)], Limits::default()),
        ("hold 3600 s, endless battery", vec![hold(3600.0)], endless.clone()),
        ("200 moves of 4 s", moves, endless.clone()),
        ("track 0.1 Hz, 600 s", vec![sines(0.1, 600.0)], endless.clone()),
        ("track 1 Hz, 999 s (near the bound)", vec![sines(1.0, 999.0)], endless.clone()),
        ("track 5 Hz, 3600 s (refused)", vec![sines(5.0, 3600.0)], endless),
    ];
    cases
        .into_iter()
        .map(|(name, steps, limits)| {
            let mission = Mission { name: None, steps };
            let mut best = Duration::MAX;
            let (mut outcome, mut samples, mut duration) = (String::new(), 0, 0.0);
            for _ in 0..3 {
                let t = Instant::now();
                let r = compile(&p, &eq, start, &mission).and_then(|plan| {
                    samples = sample_times(&plan).map_or(0, |s| s.len());
                    duration = plan.duration;
                    validate(&p, &plan, &limits, &max_thrust, None)
                });
                best = best.min(t.elapsed());
                outcome = match r {
                    Ok(_) => "ok".into(),
                    Err(e) => format!("refused: {}", e.field),
                };
            }
            ValidationRow { name, duration, samples, wall: best, outcome }
        })
        .collect()
}

/// The table as Markdown.
pub fn validation_report(rows: &[ValidationRow]) -> String {
    let mut out = String::from(
        "| mission | flown [s] | samples | compile + validate [ms] | outcome |\n| --- | ---: | ---: | ---: | --- |\n",
    );
    for r in rows {
        out += &format!(
            "| {} | {:.0} | {} | {:.1} | {} |\n",
            r.name,
            r.duration,
            r.samples,
            r.wall.as_secs_f64() * 1e3,
            r.outcome
        );
    }
    out
}
