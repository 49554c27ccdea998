//! Benchmarks behind `skyhose bench`: wall-clock figures of the core, measured in one run.
//!
//! An edge module: it reads the clock. Nothing in the core depends on it.

pub mod control;
pub mod flatness;
pub mod link;
pub mod mission;
pub mod scale;

use std::hint::black_box;
use std::time::{Duration, Instant};

use nalgebra::{Matrix3, Vector3};

use crate::flatness::Equilibrium;
use crate::model::{
    Accelerations, ChainDynamics, DenseDynamics, Dynamics, QuadrotorSpec, State, SystemParams, SystemSpec, energy,
    point_forces,
};
use crate::sim::{Accuracy, RunSettings, perturb_cable, run_open_loop, stable_step};

/// Minimum wall time per timed batch.
const BATCH_TIME: Duration = Duration::from_millis(60);
/// Batches per measurement (the median is reported).
const BATCHES: usize = 5;
/// A formulation whose projected 10 s run exceeds this is not run, only projected.
const SIM_BUDGET: Duration = Duration::from_secs(20);

/// Hose of fixed total length and mass split into `n` links, two paper quadrotors at the
/// ends 0.6 m apart, hanging at rest with the perturb-cable error.
pub fn two_quad_system(n: usize, hose_length: f64, hose_mass: f64) -> (SystemParams, State, crate::model::Inputs) {
    let quad = |index| QuadrotorSpec {
        index,
        mass: 0.85,
        inertia: Matrix3::from_diagonal(&Vector3::new(0.0557, 0.0557, 0.1050)),
    };
    let spec = SystemSpec {
        lengths: vec![hose_length / n as f64; n],
        masses: vec![hose_mass / (n + 1) as f64; n + 1],
        quadrotors: vec![quad(0), quad(n)],
        gravity: 9.81,
        tether: None,
    };
    let p = SystemParams::new(spec).expect("benchmark system is valid");
    let span = 0.6 * hose_length;
    let eq = Equilibrium::from_positions(&p, &[Vector3::zeros(), Vector3::new(span, 0.0, 0.0)], &[0.0, 0.0])
        .expect("benchmark formation is reachable");
    let mut s = eq.state(&p);
    perturb_cable(&mut s, 0.5);
    (p, s, eq.inputs())
}

/// Median wall time of one call of `f`.
pub fn time_per_call(mut f: impl FnMut()) -> Duration {
    let mut reps = 1u32;
    loop {
        let t = Instant::now();
        for _ in 0..reps {
            f();
        }
        if t.elapsed() >= BATCH_TIME / 4 || reps > 1 << 24 {
            break;
        }
        reps *= 2;
    }
    let reps = reps * 4;
    let mut batches: Vec<Duration> = (0..BATCHES)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..reps {
                f();
            }
            t.elapsed() / reps
        })
        .collect();
    batches.sort();
    batches[BATCHES / 2]
}

/// One row of the dynamics benchmark.
#[derive(Debug, Clone)]
pub struct DynamicsRow {
    /// Links.
    pub n: usize,
    /// One evaluation, formulation (b).
    pub chain_eval: Duration,
    /// One evaluation, formulation (a).
    pub dense_eval: Duration,
    /// The step used: the requested one, or smaller where the hose needs it
    /// ([`crate::sim::stable_step`]).
    pub dt: f64,
    /// 10 s simulated with (b) at `dt`.
    pub chain_sim: Duration,
    /// 10 s simulated with (a): `Ok` measured, `Err` projected from the evaluation cost.
    pub dense_sim: Result<Duration, Duration>,
    /// Relative energy drift of the (b) run (stability check of the step).
    pub chain_energy_drift: f64,
}

fn eval_time<D: Dynamics>(p: &SystemParams, s: &State, inputs: &crate::model::Inputs, mut d: D) -> Duration {
    let mut u = vec![Vector3::zeros(); p.n() + 1];
    let mut acc = Accelerations::zeros(p);
    time_per_call(|| {
        point_forces(p, s, inputs, &[], &mut u);
        let _ = d.accelerations(p, black_box(s), &u, &inputs.M, &mut acc);
        black_box(&acc);
    })
}

fn sim_time<D: Dynamics>(p: &SystemParams, s: &State, inputs: &crate::model::Inputs, d: D, dt: f64) -> (Duration, f64) {
    let settings = RunSettings { duration: 10.0, dt, sample_every: usize::MAX, accuracy: Accuracy::Default };
    let mut state = s.clone();
    let e0 = energy::total(p, s);
    let t = Instant::now();
    let _ = run_open_loop(p, d, &mut state, inputs, &[], &settings, |_| {});
    let elapsed = t.elapsed();
    // The constant thrusts do work; their potential is part of the conserved energy.
    let forces = thrust_forces(p, s, inputs);
    let drift = (energy::total(p, &state) + energy::constant_force_potential(p, &state, &forces)
        - e0
        - energy::constant_force_potential(p, s, &forces))
    .abs()
        / energy::energy_scale(p);
    (elapsed, drift)
}

/// World-frame thrust force on each point (constant while R is).
pub fn thrust_forces(p: &SystemParams, s: &State, inputs: &crate::model::Inputs) -> Vec<Vector3<f64>> {
    let mut f = vec![Vector3::zeros(); p.n() + 1];
    for (j, q) in p.quads().iter().enumerate() {
        f[q.index] = s.R[j].column(2) * inputs.f[j];
    }
    f
}

/// Measures both formulations for each n at step `dt`.
pub fn dynamics_table(ns: &[usize], max_dt: f64, mut progress: impl FnMut(usize)) -> Vec<DynamicsRow> {
    ns.iter()
        .map(|&n| {
            progress(n);
            let (p, s, inputs) = two_quad_system(n, 1.0, 1.0);
            let dt = stable_step(&p, &s, &inputs, max_dt);
            let steps_10s = (10.0 / dt).round();
            let chain_eval = eval_time(&p, &s, &inputs, ChainDynamics::new());
            let dense_eval = if n <= 200 {
                eval_time(&p, &s, &inputs, DenseDynamics::new())
            } else {
                let d = &mut DenseDynamics::new();
                let t = Instant::now();
                let mut u = vec![Vector3::zeros(); n + 1];
                point_forces(&p, &s, &inputs, &[], &mut u);
                let _ = d.accelerations(&p, &s, &u, &inputs.M, &mut Accelerations::zeros(&p));
                t.elapsed()
            };
            let (chain_sim, chain_energy_drift) = sim_time(&p, &s, &inputs, ChainDynamics::new(), dt);
            let projected = dense_eval.mul_f64(4.0 * steps_10s);
            let dense_sim = if projected < SIM_BUDGET {
                Ok(sim_time(&p, &s, &inputs, DenseDynamics::new(), dt).0)
            } else {
                Err(projected)
            };
            DynamicsRow { n, chain_eval, dense_eval, dt, chain_sim, dense_sim, chain_energy_drift }
        })
        .collect()
}

/// The dynamics table as printed by `skyhose bench dynamics`.
pub fn dynamics_report(rows: &[DynamicsRow], max_dt: f64) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    let _ =
        writeln!(out, "dynamics cost, hose 1 m / 1 kg, quadrotors at both ends 0.6 m apart, perturb-cable, one core");
    let _ = writeln!(out, "step: {max_dt} s, or smaller where the hose's stiffest mode needs it (h w_max <= 1)");
    let _ = writeln!(
        out,
        "{:>6} {:>12} {:>14} {:>10} {:>12} {:>18} {:>10} {:>10} {:>10}",
        "n", "eval (b) us", "eval (a) us", "dt ms", "10 s (b) ms", "10 s (a) ms", "step b us", "RT factor", "drift (b)"
    );
    for r in rows {
        let dense = match r.dense_sim {
            Ok(d) => format!("{:.1}", d.as_secs_f64() * 1e3),
            Err(d) => format!("~{:.0} (proj.)", d.as_secs_f64() * 1e3),
        };
        let steps = (10.0 / r.dt).round();
        let _ = writeln!(
            out,
            "{:>6} {:>12.3} {:>14.3} {:>10.4} {:>12.1} {:>18} {:>10.2} {:>10.1} {:>10.2e}",
            r.n,
            r.chain_eval.as_secs_f64() * 1e6,
            r.dense_eval.as_secs_f64() * 1e6,
            r.dt * 1e3,
            r.chain_sim.as_secs_f64() * 1e3,
            dense,
            r.chain_sim.as_secs_f64() * 1e6 / steps,
            10.0 / r.chain_sim.as_secs_f64(),
            r.chain_energy_drift
        );
    }
    let find = |n| rows.iter().find(|r| r.n == n);
    if let (Some(a), Some(b)) = (find(100), find(1000)) {
        let _ = writeln!(
            out,
            "linearity of (b): eval(1000)/eval(100) = {:.2}, step(1000)/step(100) = {:.2}",
            b.chain_eval.as_secs_f64() / a.chain_eval.as_secs_f64(),
            (b.chain_sim.as_secs_f64() * b.dt) / (a.chain_sim.as_secs_f64() * a.dt)
        );
    }
    out
}
