//! Scenario configuration: the TOML schema ([`schema`]) validated into model types.
//!
//! Opens no sockets and spawns no tasks; [`Scenario::load`] reads one file, everything else
//! works on strings. Every error names the field and the value.
#![allow(non_snake_case)]

mod control;
pub mod environment;
pub mod schema;
pub mod service;
mod trajectory;
pub mod vehicles;

pub use control::ControlSettings;

use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Vector3};
use thiserror::Error;

use crate::flatness::{Equilibrium, EquilibriumError, FlatTrajectory};
use crate::math::so3;
use crate::model::{Inputs, ModelError, QuadrotorSpec, State, SystemParams, SystemSpec};
use crate::sim::{Accuracy, RunSettings, perturb_cable};
use schema::{ExplicitStateFile, HoseFile, InertiaFile, InitialKind, PerturbKind, ScenarioFile};

/// A configuration that cannot be used.
#[derive(Debug, Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        error: std::io::Error,
    },
    /// Not valid TOML, an unknown key, or a value of the wrong type.
    #[error("{0}")]
    Parse(#[from] toml::de::Error),
    /// A field with an unusable value.
    #[error("{field} = {value}: {reason}")]
    Invalid {
        /// The field, e.g. `sim.dt`.
        field: String,
        /// The value given.
        value: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The system description is invalid.
    #[error("{0}")]
    Model(#[from] ModelError),
    /// The formation has no hanging equilibrium.
    #[error("initial: {0}")]
    Equilibrium(#[from] EquilibriumError),
}

fn invalid(field: impl Into<String>, value: impl std::fmt::Debug, reason: impl Into<String>) -> ConfigError {
    ConfigError::Invalid { field: field.into(), value: format!("{value:?}"), reason: reason.into() }
}

/// A validated scenario: the system, its initial state and the open-loop run settings.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Short name.
    pub name: String,
    /// Free text.
    pub description: String,
    /// The system.
    pub system: SystemParams,
    /// The formation's equilibrium (before any perturbation), when the initial state was
    /// built from one.
    pub equilibrium: Option<Equilibrium>,
    /// The initial state.
    pub initial: State,
    /// The desired flat-output trajectory (none for an explicit initial state without
    /// `[trajectory]`).
    pub trajectory: Option<FlatTrajectory>,
    /// Constant open-loop inputs.
    pub inputs: Inputs,
    /// Run settings.
    pub run: RunSettings,
    /// The controller of closed-loop runs.
    pub control: ControlSettings,
    /// The simulated plant (the system itself unless `[plant]` says otherwise).
    pub plant: SystemParams,
    /// Simulated telemetry for runs on an estimate.
    pub telemetry: crate::estimate::telemetry::TelemetryConfig,
    /// The air and the unmodelled physics of the simulated plant (`[wind]`, `[plant]`).
    pub environment: crate::sim::Environment,
}

impl Scenario {
    /// Reads and validates a scenario file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|error| ConfigError::Io { path: path.to_owned(), error })?;
        Self::from_toml(&text)
    }

    /// Parses and validates scenario TOML.
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        let file: ScenarioFile = toml::from_str(text)?;
        Self::from_file(file)
    }

    /// Validates a parsed scenario.
    pub fn from_file(file: ScenarioFile) -> Result<Self, ConfigError> {
        let mut order: Vec<usize> = (0..file.quadrotors.len()).collect();
        order.sort_by_key(|&j| file.quadrotors[j].index);
        let spec = system_spec(&file)?;
        let system = SystemParams::new(spec.clone())?;
        let yaws: Vec<f64> = order.iter().map(|&j| file.quadrotors[j].yaw).collect();
        let (mut equilibrium, mut initial) = initial_state(&file, &system, &order, &yaws)?;
        let traj = match (&file.trajectory, &equilibrium) {
            (Some(t), _) => Some(trajectory::build(t, &system, equilibrium.as_ref(), &order, &yaws)?),
            (None, Some(eq)) => Some(FlatTrajectory::hold(&system, eq)),
            (None, None) => None,
        };
        if file.initial.kind == InitialKind::Trajectory {
            let t =
                traj.as_ref().ok_or_else(|| invalid("initial.kind", "trajectory", "needs a [trajectory] section"))?;
            let start = t.sample(&system, 0.0).map_err(|e| invalid("trajectory", "t = 0", e.to_string()))?;
            initial = start.state();
            equilibrium = Some(static_equilibrium(&system, t)?);
        }
        if let Some(t) = &traj {
            trajectory::check_regular(t, &system, file.sim.duration)?;
        }
        match file.initial.perturb {
            PerturbKind::None => {}
            PerturbKind::Cable => {
                let m = file.initial.perturb_magnitude.unwrap_or(schema::DEFAULT_PERTURB_MAGNITUDE);
                if !m.is_finite() {
                    return Err(invalid("initial.perturb_magnitude", m, "must be finite"));
                }
                perturb_cable(&mut initial, m);
            }
        }
        let inputs = open_loop_inputs(&file, &system, &order, equilibrium.as_ref())?;
        let run = run_settings(&file)?;
        let control = control::settings(&file.control, &system, run.dt)?;
        let plant = control::plant(&spec, &file.plant)?;
        let telemetry = control::telemetry(&file.sensors)?;
        let environment = environment::build(file.wind.as_ref(), &file.plant)?;
        Ok(Self {
            name: file.name,
            description: file.description,
            system,
            equilibrium,
            initial,
            trajectory: traj,
            inputs,
            run,
            control,
            plant,
            telemetry,
            environment,
        })
    }
}

fn per_element(
    field: &str,
    n: Option<usize>,
    each: Option<f64>,
    list: &Option<Vec<f64>>,
    extra: usize,
) -> Result<Vec<f64>, ConfigError> {
    match (each, list) {
        (Some(_), Some(_)) => Err(invalid(
            format!("hose.{field}"),
            "both forms",
            format!("give either hose.{field} or hose.{field}s, not both"),
        )),
        (Some(v), None) => {
            let n = n.ok_or_else(|| invalid("hose.links", "missing", format!("needed with hose.{field}")))?;
            Ok(vec![v; n + extra])
        }
        (None, Some(v)) => Ok(v.clone()),
        (None, None) => Err(invalid(format!("hose.{field}"), "missing", format!("give hose.{field} or hose.{field}s"))),
    }
}

/// The most links a hose file may ask for (the benchmarks go to 1000; beyond this a file is
/// a mistake, and its vectors would not fit in memory).
pub const MAX_LINKS: usize = 100_000;

fn system_spec(file: &ScenarioFile) -> Result<SystemSpec, ConfigError> {
    let h: &HoseFile = &file.hose;
    if let Some(n) = h.links.filter(|n| *n > MAX_LINKS) {
        return Err(invalid("hose.links", n, format!("at most {MAX_LINKS}")));
    }
    let lengths = per_element("length", h.links, h.length, &h.lengths, 0)?;
    let n = h.links.unwrap_or(lengths.len());
    if lengths.len() != n {
        return Err(invalid(
            "hose.lengths",
            lengths.len(),
            format!("has {} entries but hose.links = {n}", lengths.len()),
        ));
    }
    let masses = per_element("mass", Some(n), h.mass, &h.masses, 1)?;
    let quadrotors = file
        .quadrotors
        .iter()
        .map(|q| QuadrotorSpec {
            index: q.index,
            mass: q.mass,
            inertia: match q.inertia {
                InertiaFile::Diagonal(d) => Matrix3::from_diagonal(&Vector3::from(d)),
                InertiaFile::Full(m) => Matrix3::from_fn(|r, c| m[r][c]),
            },
        })
        .collect();
    Ok(SystemSpec { lengths, masses, quadrotors, gravity: file.gravity, tether: h.tether.map(Vector3::from) })
}

fn initial_state(
    file: &ScenarioFile,
    p: &SystemParams,
    order: &[usize],
    yaws: &[f64],
) -> Result<(Option<Equilibrium>, State), ConfigError> {
    let init = &file.initial;
    match init.kind {
        InitialKind::Equilibrium => {
            let mut positions = Vec::with_capacity(order.len());
            for &j in order {
                let x = file.quadrotors[j].position.ok_or_else(|| {
                    invalid(format!("quadrotors[{j}].position"), "missing", "needed by initial.kind = \"equilibrium\"")
                })?;
                positions.push(Vector3::from(x));
            }
            let eq = Equilibrium::from_positions(p, &positions, yaws)?;
            let s = eq.state(p);
            Ok((Some(eq), s))
        }
        InitialKind::FlatStatic => {
            let x0 =
                init.x0.ok_or_else(|| invalid("initial.x0", "missing", "needed by initial.kind = \"flat-static\""))?;
            let t = init
                .tensions
                .as_ref()
                .ok_or_else(|| invalid("initial.tensions", "missing", "needed by initial.kind = \"flat-static\""))?;
            let t: Vec<Vector3<f64>> = t.iter().map(|v| Vector3::from(*v)).collect();
            let eq = Equilibrium::from_flat_outputs(p, &Vector3::from(x0), &t, yaws)?;
            let s = eq.state(p);
            Ok((Some(eq), s))
        }
        InitialKind::Trajectory => Ok((None, State::hanging_straight(p, Vector3::zeros()))),
        InitialKind::Explicit => {
            let e = init
                .state
                .as_ref()
                .ok_or_else(|| invalid("initial.state", "missing", "needed by initial.kind = \"explicit\""))?;
            Ok((None, explicit_state(e, p)?))
        }
    }
}

/// The static hanging shape of a trajectory's flat outputs at t = 0.
fn static_equilibrium(p: &SystemParams, t: &FlatTrajectory) -> Result<Equilibrium, ConfigError> {
    let y = t.outputs(p, 0.0);
    let tensions: Vec<Vector3<f64>> = y.tensions.iter().map(|j| j.value()).collect();
    let yaws: Vec<f64> = y.yaws.iter().map(|j| j.value()).collect();
    Ok(Equilibrium::from_flat_outputs(p, &y.x0.value(), &tensions, &yaws)?)
}

fn vec3(field: String, v: [f64; 3]) -> Result<Vector3<f64>, ConfigError> {
    if v.iter().all(|c| c.is_finite()) { Ok(Vector3::from(v)) } else { Err(invalid(field, v, "must be finite")) }
}

fn explicit_state(e: &ExplicitStateFile, p: &SystemParams) -> Result<State, ConfigError> {
    let (n, nq) = (p.n(), p.n_q());
    let count = |field: &str, got: usize, want: usize, optional: bool| {
        if got == want || (optional && got == 0) {
            Ok(())
        } else {
            Err(invalid(format!("initial.state.{field}"), got, format!("expected {want} entries")))
        }
    };
    count("q", e.q.len(), n, false)?;
    count("omega", e.omega.len(), n, true)?;
    count("attitude", e.attitude.len(), nq, true)?;
    count("body_rates", e.body_rates.len(), nq, true)?;
    let mut s = State::hanging_straight(p, vec3("initial.state.x0".into(), e.x0)?);
    s.v0 = if p.is_tethered() { Vector3::zeros() } else { vec3("initial.state.v0".into(), e.v0)? };
    for (i, q) in e.q.iter().enumerate() {
        let q = vec3(format!("initial.state.q[{i}]"), *q)?;
        if q.norm() < 1e-9 {
            return Err(invalid(format!("initial.state.q[{i}]"), q.as_slice(), "must be a nonzero direction"));
        }
        s.q[i] = q.normalize();
    }
    for (i, w) in e.omega.iter().enumerate() {
        s.omega[i] = vec3(format!("initial.state.omega[{i}]"), *w)?;
    }
    for (j, a) in e.attitude.iter().enumerate() {
        s.R[j] = so3::rotation_from_wxyz(*a).ok_or_else(|| {
            invalid(format!("initial.state.attitude[{j}]"), a, "must be a finite nonzero quaternion (w, x, y, z)")
        })?;
    }
    for (j, w) in e.body_rates.iter().enumerate() {
        s.Omega[j] = vec3(format!("initial.state.body_rates[{j}]"), *w)?;
    }
    s.project_omega();
    Ok(s)
}

fn open_loop_inputs(
    file: &ScenarioFile,
    p: &SystemParams,
    order: &[usize],
    eq: Option<&Equilibrium>,
) -> Result<Inputs, ConfigError> {
    let Some(ol) = &file.open_loop else {
        return Ok(match eq {
            Some(eq) => eq.inputs(),
            None => Inputs {
                f: p.quads().iter().map(|q| p.m_bar()[q.index] * p.g()).collect(),
                M: vec![Vector3::zeros(); p.n_q()],
            },
        });
    };
    let nq = p.n_q();
    if ol.thrust.len() != nq {
        return Err(invalid("open_loop.thrust", ol.thrust.len(), format!("expected {nq} entries")));
    }
    if !(ol.moment.is_empty() || ol.moment.len() == nq) {
        return Err(invalid("open_loop.moment", ol.moment.len(), format!("expected {nq} entries")));
    }
    let mut inputs = Inputs::zeros(nq);
    for (slot, &j) in order.iter().enumerate() {
        let f = ol.thrust[j];
        if !f.is_finite() {
            return Err(invalid(format!("open_loop.thrust[{j}]"), f, "must be finite"));
        }
        inputs.f[slot] = f;
        if let Some(m) = ol.moment.get(j) {
            inputs.M[slot] = vec3(format!("open_loop.moment[{j}]"), *m)?;
        }
    }
    Ok(inputs)
}

fn run_settings(file: &ScenarioFile) -> Result<RunSettings, ConfigError> {
    let s = &file.sim;
    if !(s.dt.is_finite() && s.dt > 0.0) {
        return Err(invalid("sim.dt", s.dt, "must be finite and > 0"));
    }
    if !(s.duration.is_finite() && s.duration >= 0.0) {
        return Err(invalid("sim.duration", s.duration, "must be finite and >= 0"));
    }
    if s.sample_every == 0 {
        return Err(invalid("sim.sample_every", 0, "must be >= 1"));
    }
    Ok(RunSettings { duration: s.duration, dt: s.dt, sample_every: s.sample_every, accuracy: Accuracy::Default })
}
