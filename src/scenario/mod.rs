//! Closed-loop flights of a scenario (the paper's simulations): build the configured
//! controller, fly the plant, record the paper's error measures, summarise.
//!
//! Pure orchestration of `config`, `control`, `sim` and `flatness`: no I/O, no clock.
#![allow(non_snake_case)]

use nalgebra::Vector3;
use thiserror::Error;

use crate::config::Scenario;
use crate::config::schema::ControllerKind;
use crate::control::{Baseline, Controller, Lqr, OpenLoop, RiccatiStatus};
use crate::flatness::FlatTrajectory;
use crate::model::{ChainDynamics, Inputs, State};
use crate::sim::{RunOutcome, Sample, Sampling, run_in};

mod estimation;
pub mod floor;
pub mod sensors;
mod summary;

pub use estimation::{EstimatorKind, StateSource, link_sigma_deg as estimation_sigma};

pub use summary::{Summary, summarize};

/// Why a flight could not be flown.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum FlightError {
    /// Nothing to track.
    #[error("the scenario has no trajectory to track (explicit initial state without [trajectory])")]
    NoTrajectory,
    /// The LQR could not be designed.
    #[error("the LQR design failed: {0:?}")]
    Riccati(RiccatiStatus),
    /// `[control.lqr] noise_aware`: no candidate weight gave a loop within the limits.
    #[error("[control.lqr] noise_aware: {0}")]
    NoiseAware(String),
}

/// The hose's points at one time, flown and desired.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    /// Time \[s\].
    pub t: f64,
    /// Flown points x_0..x_n.
    pub x: Vec<Vector3<f64>>,
    /// Desired points.
    pub x_desired: Vec<Vector3<f64>>,
}

/// Time series of one flight (sampled every `sample_every` plant steps).
#[derive(Debug, Clone, PartialEq)]
pub struct FlightRecord {
    /// Scenario name.
    pub scenario: String,
    /// Controller name.
    pub controller: &'static str,
    /// Sample times \[s\].
    pub t: Vec<f64>,
    /// ‖x_0 − x_0d‖ \[m\].
    pub x0_error: Vec<f64>,
    /// ‖x_j − x_jd‖ per quadrotor \[m\] (`[j][k]`).
    pub quad_error: Vec<Vec<f64>>,
    /// Ψ_q = 1 − q_idᵀ q_i per link (`[i − 1][k]`).
    pub psi_q: Vec<Vec<f64>>,
    /// Ψ_R = ½ tr(I − R_jdᵀ R_j) per quadrotor.
    pub psi_R: Vec<Vec<f64>>,
    /// Commanded thrust per quadrotor \[N\].
    pub thrust: Vec<Vec<f64>>,
    /// f_max per quadrotor \[N\].
    pub max_thrust: Vec<f64>,
    /// Hose snapshots.
    pub snapshots: Vec<Snapshot>,
    /// What the controller was fed.
    pub estimator: EstimatorKind,
    /// RMS over links of the angle between true and estimated q_i \[deg\].
    pub estimate_link_rms: Vec<f64>,
    /// Largest such angle \[deg\].
    pub estimate_link_max: Vec<f64>,
    /// ‖x̂_0 − x_0‖ \[m\].
    pub estimate_x0_error: Vec<f64>,
    /// How the run ended.
    pub outcome: RunOutcome,
}

/// Builds the configured controller (or `kind`, overriding it) for the scenario's model.
pub fn build_controller(
    sc: &Scenario,
    kind: ControllerKind,
    progress: impl FnMut(f64),
) -> Result<Box<dyn Controller>, FlightError> {
    let choice = match (kind, sc.control.noise_aware) {
        (ControllerKind::Lqr, true) => Some(floor::noise_aware_weights(sc, &crate::estimate::EkfConfig::default())?),
        _ => None,
    };
    build_controller_with(sc, kind, choice.as_ref(), progress)
}

/// [`build_controller`] with the noise-aware choice already made (`[control.lqr]
/// noise_aware`; None flies the configured weights alone), so a caller that reports the
/// choice computes it once.
pub fn build_controller_with(
    sc: &Scenario,
    kind: ControllerKind,
    choice: Option<&floor::NoiseAwareChoice>,
    progress: impl FnMut(f64),
) -> Result<Box<dyn Controller>, FlightError> {
    let traj = sc.trajectory.as_ref().ok_or(FlightError::NoTrajectory)?;
    let (p, c) = (&sc.system, &sc.control);
    Ok(match kind {
        ControllerKind::Lqr => {
            if let Some(choice) = choice {
                let mut progress = progress;
                let fine = Lqr::new(p, traj, &choice.weights, c.limits.clone(), |f| progress(0.5 * f))
                    .map_err(FlightError::Riccati)?;
                let coarse = Lqr::new(p, traj, &c.lqr, c.limits.clone(), |f| progress(0.5 + 0.5 * f))
                    .map_err(FlightError::Riccati)?;
                Box::new(coarse.with_fine_gain(fine.schedule().clone(), choice.engage.clone()))
            } else {
                Box::new(Lqr::new(p, traj, &c.lqr, c.limits.clone(), progress).map_err(FlightError::Riccati)?)
            }
        }
        ControllerKind::Ff => Box::new(Baseline::new(p, traj, c.ff, c.limits.clone())),
        ControllerKind::OpenLoop => Box::new(OpenLoop::new(p, traj, c.limits.clone())),
    })
}

/// The offset-free action of a simulated flight (`[control] offset_free`): each vehicle's
/// estimated disturbance d̂_j cancelled, ΔF_j = −d̂_j (module `control::offset`). The
/// disturbance states are random walks, so the filter's estimate is itself the integral of
/// what the model does not explain; integral action on x̂_0 beside it was measured to add
/// nothing vertically and to destabilise the paper's LQR horizontally (docs/robustness.md).
fn cancel_disturbances(filter: Option<&crate::estimate::HoseFilter>, offsets: &mut [Vector3<f64>]) {
    let d = filter.map(|f| f.belief().d.as_slice()).unwrap_or(&[]);
    for (j, o) in offsets.iter_mut().enumerate() {
        *o = -d.get(j).copied().unwrap_or_else(Vector3::zeros);
    }
}

/// Records the paper's errors of `s` against `traj` at time `t`.
struct Recorder<'a> {
    sc: &'a Scenario,
    traj: &'a FlatTrajectory,
    record: FlightRecord,
    snapshot_times: Vec<f64>,
}

impl Recorder<'_> {
    fn observe(&mut self, t: f64, s: &State, u: &Inputs, estimate: &State) {
        let (p, plant) = (&self.sc.system, &self.sc.plant);
        let Ok(d) = self.traj.sample(p, t) else { return };
        let x = s.positions(plant);
        let r = &mut self.record;
        r.t.push(t);
        r.x0_error.push((s.x0 - d.x[0]).norm());
        for (j, q) in p.quads().iter().enumerate() {
            r.quad_error[j].push((x[q.index] - d.x[q.index]).norm());
            r.psi_R[j].push(crate::linearize::psi_R(&d.quads[j].R, &s.R[j]));
            r.thrust[j].push(u.f[j]);
        }
        for i in 0..p.n() {
            r.psi_q[i].push(crate::linearize::psi_q(&d.q[i], &s.q[i]));
        }
        let angles: Vec<f64> =
            s.q.iter().zip(&estimate.q).map(|(a, b)| a.dot(b).clamp(-1.0, 1.0).acos().to_degrees()).collect();
        r.estimate_link_rms.push((angles.iter().map(|a| a * a).sum::<f64>() / angles.len() as f64).sqrt());
        r.estimate_link_max.push(angles.iter().copied().fold(0.0, f64::max));
        r.estimate_x0_error.push((estimate.x0 - s.x0).norm());
        if let Some(&next) = self.snapshot_times.first() {
            if t + 1e-9 >= next {
                self.snapshot_times.remove(0);
                r.snapshots.push(Snapshot { t, x, x_desired: d.x.clone() });
            }
        }
    }
}

/// Flies `controller` on the scenario's plant from its initial state for its duration,
/// sampling every `sample_every` plant steps (each sample also goes to `on_sample`) and
/// snapshotting the hose at `snapshot_times`. The controller runs at the configured rate
/// (rounded to a whole number of plant steps), its command held in between.
pub fn fly(
    sc: &Scenario,
    controller: &mut dyn Controller,
    source: &mut StateSource,
    sample_every: usize,
    snapshot_times: &[f64],
    mut on_sample: impl FnMut(&Sample),
) -> Result<FlightRecord, FlightError> {
    let traj = sc.trajectory.as_ref().ok_or(FlightError::NoTrajectory)?;
    let (nq, n) = (sc.system.n_q(), sc.system.n());
    let record = FlightRecord {
        scenario: sc.name.clone(),
        controller: controller.name(),
        t: vec![],
        x0_error: vec![],
        quad_error: vec![vec![]; nq],
        psi_q: vec![vec![]; n],
        psi_R: vec![vec![]; nq],
        thrust: vec![vec![]; nq],
        max_thrust: sc.control.limits.max_thrust.clone(),
        snapshots: vec![],
        estimator: source.kind(),
        estimate_link_rms: vec![],
        estimate_link_max: vec![],
        estimate_x0_error: vec![],
        outcome: RunOutcome::Completed { steps: 0 },
    };
    let mut rec = Recorder { sc, traj, record, snapshot_times: snapshot_times.to_vec() };
    let mut last = Inputs::zeros(nq);
    controller.control(0.0, &sc.initial, &mut last);
    let mut state = sc.initial.clone();
    let mut settings = sc.run;
    settings.sample_every = sample_every.max(1);
    let command = std::cell::RefCell::new(last);
    let source = std::cell::RefCell::new(source);
    // Until the estimate can be trusted, every vehicle holds its position with the hose's
    // desired force fed forward (the paper's ff baseline, which needs only the vehicles' own,
    // directly measured, states).
    let mut warmup = Baseline::new(&sc.system, traj, sc.control.ff, sc.control.limits.clone());
    let mut offsets = sc.control.offset_free.then(|| vec![Vector3::zeros(); sc.system.n_q()]);
    let mut law = |t: f64, s: &State, out: &mut Inputs| {
        let mut src = source.borrow_mut();
        let estimate = src.observe(sc, t, s).clone();
        if src.trusted(t) {
            if let Some(o) = offsets.as_mut() {
                cancel_disturbances(src.filter(), o);
                controller.set_force_offsets(o);
            }
            controller.control(t, &estimate, out);
        } else {
            warmup.control(t, &estimate, out);
        }
        src.command(sc, t, s, out);
        command.borrow_mut().clone_from(out);
    };
    let every = ((1.0 / (sc.control.rate * sc.run.dt)).round() as usize).max(1);
    let outcome = run_in(
        &sc.plant,
        &sc.environment,
        ChainDynamics::new(),
        &mut state,
        &mut law,
        Sampling::Hold { every },
        &settings,
        |s| {
            rec.observe(s.t, s.state, &command.borrow(), source.borrow().last());
            on_sample(s);
        },
    );
    rec.record.outcome = outcome;
    Ok(rec.record)
}
