//! A mission compiled to one flat trajectory in mission time τ (τ = 0 when the LQR takes the
//! team, after any take-off): x_0(τ) = x_start + Σ moves + Σ faded tracks, with the tensions
//! and yaws of the scenario's formation held throughout. Every move is a polynomial
//! transition of smoothness [`reference_order`] (exact flatness's order, or the long-hose
//! planner's); every track is the user's signal minus its
//! value at the step's start, times an envelope that rises and falls by the same
//! transitions, so x_0 has every derivative the flatness map needs, everywhere.

use nalgebra::Vector3;

use super::spec::{Formation, Mission, Step, TrackTrajectory};
use crate::flatness::{Equilibrium, FlatTrajectory, Signal, TransitionShape, VectorSignal, reference_order};
use crate::model::SystemParams;

/// The longest mission accepted \[s\].
pub const MAX_DURATION: f64 = 3600.0;

/// The most steps a mission may have (each adds a term to the trajectory every check and
/// every control tick evaluates).
pub const MAX_STEPS: usize = 200;

/// How far a hold's formation may be from where the previous step ends \[m\].
pub const HOLD_TOLERANCE: f64 = 0.01;

/// A mission that cannot be flown: which step, which field, its value, and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error, serde::Serialize)]
#[error("{}{field} = {value}: {reason}", step_prefix(*.step, kind))]
pub struct MissionError {
    /// The step's index (None: the mission as a whole).
    pub step: Option<usize>,
    /// The step's kind.
    pub kind: &'static str,
    /// The field at fault.
    pub field: String,
    /// Its value.
    pub value: String,
    /// Why it cannot be flown.
    pub reason: String,
}

fn step_prefix(step: Option<usize>, kind: &str) -> String {
    match step {
        Some(i) => format!("step {i} ({kind}): "),
        None => "mission: ".into(),
    }
}

impl MissionError {
    /// An error of step `step`.
    pub fn at(step: usize, kind: &'static str, field: &str, value: impl std::fmt::Display, reason: &str) -> Self {
        Self { step: Some(step), kind, field: field.into(), value: value.to_string(), reason: reason.into() }
    }
}

/// One flown step's window in mission time.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Segment {
    /// Its index in the mission.
    pub step: usize,
    /// Its kind.
    pub kind: &'static str,
    /// Start τ \[s\].
    pub start: f64,
    /// End τ \[s\].
    pub end: f64,
    /// x_0 at its end \[m\].
    pub end_x0: [f64; 3],
    /// A track's ramp in and out \[s\] (0 for other steps).
    pub ramp: f64,
    /// A track's fastest sine \[Hz\] (0 for other steps).
    pub max_frequency: f64,
}

/// A compiled mission.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Take-off first, to this height above the ground \[m\].
    pub takeoff: Option<f64>,
    /// Land last.
    pub land: bool,
    /// The desired flat outputs in mission time.
    pub trajectory: FlatTrajectory,
    /// The flown steps (not take-off or land).
    pub segments: Vec<Segment>,
    /// τ at the end of the last flown step \[s\].
    pub duration: f64,
    /// x_0 at τ = 0 \[m\].
    pub start: Vector3<f64>,
}

fn v3(a: [f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

fn fmt3(a: [f64; 3]) -> String {
    format!("[{}, {}, {}]", a[0], a[1], a[2])
}

fn finite3(a: [f64; 3]) -> bool {
    a.iter().all(|v| v.is_finite())
}

/// Per axis: a constant and sine terms (amplitude, frequency, phase) in the step's own time.
type AxisTerms = (f64, Vec<(f64, f64, f64)>);

fn track_terms(i: usize, kind: &'static str, tr: &TrackTrajectory) -> Result<[AxisTerms; 3], MissionError> {
    match tr {
        TrackTrajectory::Paper { scale, speed } => {
            for (field, v) in [("trajectory.scale", scale), ("trajectory.speed", speed)] {
                if !(v.is_finite() && *v > 0.0 && *v <= 10.0) {
                    return Err(MissionError::at(i, kind, field, v, "must be within (0, 10]"));
                }
            }
            let h = std::f64::consts::FRAC_PI_2;
            let (a, f) = ([2.0 * scale, 2.5 * scale, 1.5 * scale], [0.25 * speed, 0.2 * speed, speed / 7.0]);
            Ok([(a[0], vec![(-a[0], f[0], h)]), (0.0, vec![(a[1], f[1], 0.0)]), (0.0, vec![(a[2], f[2], h)])])
        }
        TrackTrajectory::Sines { axes } => {
            let mut out: [AxisTerms; 3] = Default::default();
            for (k, terms) in axes.iter().enumerate() {
                for (m, s) in terms.iter().enumerate() {
                    let field = format!("trajectory.axes[{k}][{m}]");
                    let ok = s.amplitude.is_finite()
                        && s.amplitude.abs() <= 100.0
                        && s.frequency.is_finite()
                        && (0.0..=5.0).contains(&s.frequency)
                        && s.phase.is_finite();
                    if !ok {
                        let value =
                            format!("{{amplitude: {}, frequency: {}, phase: {}}}", s.amplitude, s.frequency, s.phase);
                        return Err(MissionError::at(
                            i,
                            kind,
                            &field,
                            value,
                            "needs |amplitude| <= 100 m, frequency in [0, 5] Hz, finite phase",
                        ));
                    }
                    out[k].1.push((s.amplitude, s.frequency, s.phase));
                }
            }
            Ok(out)
        }
    }
}

/// Where a formation puts x_0, given where the previous step ended.
fn place(i: usize, kind: &'static str, f: &Formation, from: Vector3<f64>) -> Result<Vector3<f64>, MissionError> {
    match (f.x0, f.offset) {
        (Some(x), None) if finite3(x) => Ok(v3(x)),
        (None, Some(o)) if finite3(o) => Ok(from + v3(o)),
        (Some(x), None) => Err(MissionError::at(i, kind, "formation.x0", fmt3(x), "must be finite")),
        (None, Some(o)) => Err(MissionError::at(i, kind, "formation.offset", fmt3(o), "must be finite")),
        _ => Err(MissionError::at(i, kind, "formation", "{..}", "give exactly one of x0 and offset")),
    }
}

fn duration_ok(i: usize, kind: &'static str, d: f64) -> Result<f64, MissionError> {
    if d.is_finite() && d > 0.0 && d <= MAX_DURATION {
        Ok(d)
    } else {
        Err(MissionError::at(i, kind, "duration", d, "must be within (0, 3600] s"))
    }
}

/// Compiles `mission` for system `p` flying the shape of `formation`, the flown part
/// starting with x_0 at `start`.
pub fn compile(
    p: &SystemParams,
    formation: &Equilibrium,
    start: Vector3<f64>,
    mission: &Mission,
) -> Result<Plan, MissionError> {
    let steps = &mission.steps;
    if steps.len() > MAX_STEPS {
        return Err(MissionError {
            step: None,
            kind: "mission",
            field: "steps".into(),
            value: format!("{} steps", steps.len()),
            reason: format!("a mission has at most {MAX_STEPS} steps"),
        });
    }
    if steps.is_empty() {
        return Err(MissionError {
            step: None,
            kind: "mission",
            field: "steps".into(),
            value: "[]".into(),
            reason: "a mission needs at least one step".into(),
        });
    }
    let shape = TransitionShape::Polynomial { smoothness: reference_order(p) };
    let transition =
        |from: f64, to: f64, start: f64, duration: f64| Signal::Transition { from, to, start, duration, shape };
    let mut axes: [Vec<Signal>; 3] =
        [vec![Signal::Constant(start.x)], vec![Signal::Constant(start.y)], vec![Signal::Constant(start.z)]];
    let (mut tau, mut here) = (0.0, start);
    let mut plan = Plan {
        takeoff: None,
        land: false,
        trajectory: FlatTrajectory::hold(p, formation),
        segments: Vec::new(),
        duration: 0.0,
        start,
    };
    for (i, step) in steps.iter().enumerate() {
        let kind = step.kind();
        let begin = tau;
        let (mut ramp_of, mut max_frequency) = (0.0, 0.0);
        match step {
            Step::Takeoff { height } => {
                if i != 0 {
                    return Err(MissionError::at(i, kind, "kind", "takeoff", "take-off can only be the first step"));
                }
                if !(height.is_finite() && *height > 0.0 && *height <= 100.0) {
                    return Err(MissionError::at(i, kind, "height", height, "must be within (0, 100] m"));
                }
                plan.takeoff = Some(*height);
                continue;
            }
            Step::Land => {
                if i + 1 != steps.len() {
                    return Err(MissionError::at(i, kind, "kind", "land", "landing can only be the last step"));
                }
                plan.land = true;
                continue;
            }
            Step::Hold { formation, duration } => {
                let d = duration_ok(i, kind, *duration)?;
                if let Some(f) = formation {
                    let at = place(i, kind, f, here)?;
                    if (at - here).norm() > HOLD_TOLERANCE {
                        let value = fmt3([at.x, at.y, at.z]);
                        let reason = format!(
                            "is {:.3} m from where the previous step ends ([{:.3}, {:.3}, {:.3}]): move there first",
                            (at - here).norm(),
                            here.x,
                            here.y,
                            here.z
                        );
                        return Err(MissionError::at(i, kind, "formation", value, &reason));
                    }
                }
                tau += d;
            }
            Step::Move { formation, duration } => {
                let d = duration_ok(i, kind, *duration)?;
                let to = place(i, kind, formation, here)?;
                for k in 0..3 {
                    if to[k] != here[k] {
                        axes[k].push(transition(0.0, to[k] - here[k], tau, d));
                    }
                }
                here = to;
                tau += d;
            }
            Step::Track { trajectory, duration, ramp } => {
                let d = duration_ok(i, kind, *duration)?;
                let r = ramp.unwrap_or((d / 4.0).min(3.0));
                if !(r.is_finite() && r > 0.0 && 2.0 * r <= d) {
                    return Err(MissionError::at(i, kind, "ramp", r, "must be > 0 and at most half the duration"));
                }
                let terms = track_terms(i, kind, trajectory)?;
                ramp_of = r;
                max_frequency = terms.iter().flat_map(|(_, s)| s.iter().map(|t| t.1)).fold(0.0, f64::max);
                let envelope = Signal::Sum(vec![transition(0.0, 1.0, tau, r), transition(0.0, -1.0, tau + d - r, r)]);
                for (k, (_, sines)) in terms.iter().enumerate() {
                    if sines.is_empty() {
                        continue;
                    }
                    let w = 2.0 * std::f64::consts::PI;
                    // Σ a sin(2πf(τ − τ_s) + φ) − Σ a sin φ: zero at the step's start.
                    let mut rel: Vec<Signal> = sines
                        .iter()
                        .map(|&(amplitude, frequency, phase)| Signal::Sine {
                            amplitude,
                            frequency,
                            phase: phase - w * frequency * tau,
                        })
                        .collect();
                    rel.push(Signal::Constant(-sines.iter().map(|&(a, _, phase)| a * phase.sin()).sum::<f64>()));
                    axes[k].push(Signal::Product(vec![envelope.clone(), Signal::Sum(rel)]));
                }
                tau += d;
            }
        }
        if tau > MAX_DURATION {
            return Err(MissionError::at(i, kind, "duration", tau, "the mission would last longer than 3600 s"));
        }
        let end_x0 = [here.x, here.y, here.z];
        plan.segments.push(Segment { step: i, kind, start: begin, end: tau, end_x0, ramp: ramp_of, max_frequency });
    }
    let [x, y, z] = axes.map(Signal::Sum);
    plan.trajectory.x0 = VectorSignal([x, y, z]);
    plan.duration = tau;
    Ok(plan)
}

impl Plan {
    /// The segment flown at mission time τ (the last after the end).
    pub fn segment_at(&self, tau: f64) -> Option<&Segment> {
        self.segments.iter().find(|s| tau < s.end).or(self.segments.last())
    }
}
