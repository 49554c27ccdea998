//! `[trajectory]` validated into a [`FlatTrajectory`].

use nalgebra::Vector3;

use super::schema::{self, ShapeKind, SignalFile, TermFile, TrajectoryFile, TrajectoryKind};
use super::{ConfigError, invalid};
use crate::flatness::{Equilibrium, FlatTrajectory, Piece, Signal, TransitionShape, VectorSignal, reference_order};
use crate::model::SystemParams;

/// Samples per second at which a loaded trajectory is checked for singular points.
const CHECK_RATE: f64 = 10.0;

fn signal(s: &SignalFile) -> Signal {
    let term = |t: &TermFile| match t {
        TermFile::Constant(c) => Signal::Constant(*c),
        TermFile::Sine(s) => Signal::Sine { amplitude: s.amplitude, frequency: s.frequency, phase: s.phase },
        TermFile::Pieces(p) => Signal::Piecewise(
            p.iter().map(|p| Piece { start: p.start, coefficients: p.coefficients.clone() }).collect(),
        ),
    };
    match s {
        SignalFile::Number(c) => Signal::Constant(*c),
        SignalFile::Term(t) => term(t),
        SignalFile::Terms(ts) => Signal::Sum(ts.iter().map(term).collect()),
    }
}

fn vector_signal(s: &[SignalFile; 3]) -> VectorSignal {
    VectorSignal([signal(&s[0]), signal(&s[1]), signal(&s[2])])
}

fn finite3(field: &str, v: [f64; 3]) -> Result<Vector3<f64>, ConfigError> {
    if v.iter().all(|c| c.is_finite()) { Ok(Vector3::from(v)) } else { Err(invalid(field, v, "must be finite")) }
}

/// Builds the trajectory. `eq` is the initial equilibrium (needed by "hold" and
/// "transition"); `order` maps model quadrotor order to file order; `yaws` in model order.
pub(super) fn build(
    file: &TrajectoryFile,
    p: &SystemParams,
    eq: Option<&Equilibrium>,
    order: &[usize],
    yaws: &[f64],
) -> Result<FlatTrajectory, ConfigError> {
    let need_eq = || {
        eq.ok_or_else(|| {
            invalid(
                "trajectory.kind",
                file.kind,
                "needs an initial equilibrium (initial.kind = \"equilibrium\" or \"flat-static\")",
            )
        })
    };
    let traj = match file.kind {
        TrajectoryKind::Hold => FlatTrajectory::hold(p, need_eq()?),
        TrajectoryKind::Paper => {
            if p.n_q() != 2 || p.quad_at(0).is_none() || p.quad_at(p.n()).is_none() {
                return Err(invalid("trajectory.kind", "paper", "needs exactly two quadrotors, at points 0 and n"));
            }
            let a = finite3("trajectory.a", file.a.unwrap_or(schema::PAPER_AMPLITUDES))?;
            let f = finite3("trajectory.f", file.f.unwrap_or(schema::PAPER_FREQUENCIES))?;
            let t = finite3("trajectory.tension", file.tension.unwrap_or(schema::PAPER_TENSION))?;
            FlatTrajectory::paper(a.into(), f.into(), t)
        }
        TrajectoryKind::Transition => {
            let from = need_eq()?;
            let to = file
                .to
                .as_ref()
                .ok_or_else(|| invalid("trajectory.to", "missing", "needed by kind = \"transition\""))?;
            if to.len() != p.n_q() {
                return Err(invalid("trajectory.to", to.len(), format!("expected {} positions", p.n_q())));
            }
            let positions: Vec<Vector3<f64>> = order.iter().map(|&j| Vector3::from(to[j])).collect();
            let to_yaws: Vec<f64> = match &file.to_yaw {
                Some(y) if y.len() == p.n_q() => order.iter().map(|&j| y[j]).collect(),
                Some(y) => return Err(invalid("trajectory.to_yaw", y.len(), format!("expected {} yaws", p.n_q()))),
                None => yaws.to_vec(),
            };
            let target = Equilibrium::from_positions(p, &positions, &to_yaws)
                .map_err(|e| invalid("trajectory.to", to, e.to_string()))?;
            let duration = file.duration.unwrap_or(schema::DEFAULT_TRANSITION_DURATION);
            let shape = match file.shape {
                ShapeKind::Gevrey => TransitionShape::Gevrey,
                ShapeKind::Polynomial => {
                    TransitionShape::Polynomial { smoothness: file.smoothness.unwrap_or(reference_order(p)) }
                }
            };
            FlatTrajectory::transition(p, from, &target, file.start, duration, shape)
        }
        TrajectoryKind::Custom => {
            let x0 = file.x0.as_ref().map(vector_signal).unwrap_or_else(|| VectorSignal::constant(Vector3::zeros()));
            let tensions = file.tensions.as_ref().map(|t| t.iter().map(vector_signal).collect()).unwrap_or_default();
            let yaws = match &file.yaw {
                Some(y) => y.iter().map(signal).collect(),
                None => vec![Signal::Constant(0.0); p.n_q()],
            };
            FlatTrajectory { x0, tensions, yaws }
        }
    };
    traj.validate(p).map_err(|e| invalid("trajectory", file.kind, e.to_string()))?;
    Ok(traj)
}

/// Samples the trajectory over [0, duration] and reports the first singular point.
pub(super) fn check_regular(traj: &FlatTrajectory, p: &SystemParams, duration: f64) -> Result<(), ConfigError> {
    let samples = (duration * CHECK_RATE).ceil() as usize;
    for i in 0..=samples {
        let t = duration * i as f64 / samples.max(1) as f64;
        traj.sample(p, t).map_err(|e| invalid("trajectory", format!("t = {t}"), e.to_string()))?;
    }
    Ok(())
}
