//! Fixed-step simulation runs, observed sample by sample.
#![allow(non_snake_case)]

use nalgebra::Vector3;

use super::Rkmk4;
use super::environment::{Environment, Filling};
use super::integrator::InputLaw;
use crate::model::{Dynamics, Inputs, Solve, State, SystemParams, energy};

/// Substeps per step in [`Accuracy::Reference`]: the error of a 4th-order method falls by
/// 16⁴ ≈ 6.6e4.
pub const REFERENCE_SUBSTEPS: usize = 16;

/// How finely to integrate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Accuracy {
    /// One RKMK4 step per `dt`.
    Default,
    /// [`REFERENCE_SUBSTEPS`] RKMK4 steps per `dt`: the high-accuracy reference for tests.
    Reference,
}

/// Run length and resolution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunSettings {
    /// Simulated time \[s\].
    pub duration: f64,
    /// Integration step \[s\].
    pub dt: f64,
    /// Emit a sample every this many steps (1 = every step).
    pub sample_every: usize,
    /// Step refinement.
    pub accuracy: Accuracy,
}

/// One observed instant.
#[derive(Debug, Clone, Copy)]
pub struct Sample<'a> {
    /// Time \[s\].
    pub t: f64,
    /// The state.
    pub state: &'a State,
    /// Mechanical energy 𝒯 + 𝒰 \[J\].
    pub energy: f64,
    /// Largest constraint residual (|q|−1, q·ω, ‖RᵀR−I‖).
    pub constraint_err: f64,
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum RunOutcome {
    /// Reached the requested duration.
    Completed {
        /// Steps taken.
        steps: usize,
    },
    /// The dynamics became singular or the state non-finite in the step starting at `t`
    /// (the step is too large for the motion, or the inputs are not finite).
    Diverged {
        /// Time of the failure \[s\].
        t: f64,
    },
}

/// Simulates `state` open loop under constant `inputs` (and optional constant per-point
/// `external` forces), calling `observe` at t = 0, every `sample_every` steps and at the end.
pub fn run_open_loop<D: Dynamics>(
    p: &SystemParams,
    dynamics: D,
    state: &mut State,
    inputs: &Inputs,
    external: &[Vector3<f64>],
    settings: &RunSettings,
    observe: impl FnMut(&Sample),
) -> RunOutcome {
    let mut hold = |_: f64, _: &State, out: &mut Inputs| out.clone_from(inputs);
    run(p, dynamics, state, &mut hold, external, settings, observe)
}

/// Simulates `state` from t = 0 with inputs from `law`, evaluated at every integrator stage
/// (a continuous-time law or a time-varying feed-forward); observed as [`run_open_loop`].
pub fn run<D: Dynamics>(
    p: &SystemParams,
    dynamics: D,
    state: &mut State,
    law: &mut dyn InputLaw,
    external: &[Vector3<f64>],
    settings: &RunSettings,
    observe: impl FnMut(&Sample),
) -> RunOutcome {
    run_sampled(p, dynamics, state, law, Sampling::Continuous, external, settings, observe)
}

/// When a law is evaluated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sampling {
    /// At every integrator stage (continuous time).
    Continuous,
    /// At the start of every `every`-th step, held in between (a sampled controller with a
    /// zero-order hold, as on a vehicle).
    Hold {
        /// Steps per control period (≥ 1).
        every: usize,
    },
}

/// [`run`] with a choice of [`Sampling`].
pub fn run_sampled<D: Dynamics>(
    p: &SystemParams,
    dynamics: D,
    state: &mut State,
    law: &mut dyn InputLaw,
    sampling: Sampling,
    external: &[Vector3<f64>],
    settings: &RunSettings,
    observe: impl FnMut(&Sample),
) -> RunOutcome {
    let mut fixed = |_: f64, _: &SystemParams, _: &State, out: &mut Vec<Vector3<f64>>| out.extend_from_slice(external);
    run_core(p, None, dynamics, state, law, sampling, &mut fixed, settings, observe)
}

/// [`run_sampled`] in an [`Environment`]: its drag and bending forces at the start of each
/// step, held over it, and a filling hose's masses rescaled at every step (`p` is the dry
/// plant).
#[allow(clippy::too_many_arguments)]
pub fn run_in<D: Dynamics>(
    p: &SystemParams,
    environment: &Environment,
    dynamics: D,
    state: &mut State,
    law: &mut dyn InputLaw,
    sampling: Sampling,
    settings: &RunSettings,
    observe: impl FnMut(&Sample),
) -> RunOutcome {
    let mut forces = |t: f64, plant: &SystemParams, s: &State, out: &mut Vec<Vector3<f64>>| {
        environment.add_forces(plant, s, t, out);
    };
    run_core(p, environment.filling, dynamics, state, law, sampling, &mut forces, settings, observe)
}

/// External forces on the points at (t, the plant of that step, state), appended to the vector.
type PointForces<'a> = dyn FnMut(f64, &SystemParams, &State, &mut Vec<Vector3<f64>>) + 'a;

#[allow(clippy::too_many_arguments)]
fn run_core<D: Dynamics>(
    dry: &SystemParams,
    filling: Option<Filling>,
    dynamics: D,
    state: &mut State,
    law: &mut dyn InputLaw,
    sampling: Sampling,
    forces: &mut PointForces<'_>,
    settings: &RunSettings,
    mut observe: impl FnMut(&Sample),
) -> RunOutcome {
    let mut wet = dry.clone();
    let p = dry;
    let mut integrator = Rkmk4::new(p, dynamics);
    let steps = (settings.duration / settings.dt).round() as usize;
    let sub = match settings.accuracy {
        Accuracy::Default => 1,
        Accuracy::Reference => REFERENCE_SUBSTEPS,
    };
    let h = settings.dt / sub as f64;
    let emit = |t: f64, s: &State, observe: &mut dyn FnMut(&Sample)| {
        observe(&Sample { t, state: s, energy: energy::total(p, s), constraint_err: s.residuals().max() });
    };
    emit(0.0, state, &mut observe);
    let mut held = Inputs::zeros(p.n_q());
    let mut external = Vec::with_capacity(p.n() + 1);
    for step in 1..=steps {
        let t0 = (step - 1) as f64 * settings.dt;
        if let Sampling::Hold { every } = sampling {
            if (step - 1) % every.max(1) == 0 {
                law.inputs(t0, state, &mut held);
            }
        }
        for i in 0..sub {
            let t = t0 + i as f64 * h;
            if let Some(f) = filling {
                wet = dry.scaled(f.scale_at(t), 1.0);
            }
            external.clear();
            forces(t, &wet, state, &mut external);
            let outcome = match sampling {
                Sampling::Continuous => integrator.step_with(&wet, state, t, h, law, &external),
                Sampling::Hold { .. } => integrator.step(&wet, state, &held, &external, h),
            };
            if outcome == Solve::Singular || !state.is_finite() {
                return RunOutcome::Diverged { t: t0 };
            }
        }
        if step % settings.sample_every.max(1) == 0 || step == steps {
            emit(step as f64 * settings.dt, state, &mut observe);
        }
    }
    RunOutcome::Completed { steps }
}
