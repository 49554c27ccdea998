//! Cost of the LQR design and of one control step, and the paper's simulation-time study.

use std::time::{Duration, Instant};

use super::{time_per_call, two_quad_system};
use crate::control::{Baseline, BaselineGains, Controller, Limits, Lqr, LqrWeights};
use crate::flatness::{Equilibrium, FlatTrajectory};
use crate::linearize::Layout;
use crate::model::{ChainDynamics, Inputs, State};
use crate::sim::{Accuracy, RunSettings, Sampling, run_sampled, stable_step};

/// Figures of the control benchmark.
#[derive(Debug, Clone)]
pub struct ControlFigures {
    /// n_x of the system.
    pub nx: usize,
    /// Riccati sweep over the 25 s horizon (median of 3).
    pub riccati: Duration,
    /// One LQR control step (form δx, look up K(t), compute u).
    pub control_step: Duration,
}

/// The paper's setpoint-2quad system (n = 10, 0.1 m links, 0.0909 kg points, 0.6 m apart).
fn setpoint_2quad() -> (crate::model::SystemParams, FlatTrajectory) {
    let (p, _, _) = two_quad_system(10, 1.0, 0.0909 * 11.0);
    let ends = [nalgebra::Vector3::zeros(), nalgebra::Vector3::new(0.6, 0.0, 0.0)];
    let eq = Equilibrium::from_positions(&p, &ends, &[0.0, 0.0]).expect("reachable");
    let traj = FlatTrajectory::hold(&p, &eq);
    (p, traj)
}

/// Measures the LQR design and one control step on setpoint-2quad.
pub fn control_figures() -> ControlFigures {
    let (p, traj) = setpoint_2quad();
    let layout = Layout::of(&p);
    let weights = LqrWeights::paper(&layout);
    let mut times: Vec<Duration> = (0..3)
        .map(|_| {
            let t = Instant::now();
            let _ = Lqr::new(&p, &traj, &weights, Limits::default_for(&p), |_| {});
            t.elapsed()
        })
        .collect();
    times.sort();
    let mut lqr = Lqr::new(&p, &traj, &weights, Limits::default_for(&p), |_| {}).expect("designable");
    let mut state = traj.sample(&p, 0.0).expect("regular").state();
    crate::sim::perturb_cable(&mut state, 0.5);
    let mut u = Inputs::zeros(p.n_q());
    let mut t = 0.0;
    let control_step = time_per_call(|| {
        t += 1e-3;
        lqr.control(std::hint::black_box(t % 10.0), &state, &mut u);
        std::hint::black_box(&u);
    });
    ControlFigures { nx: layout.nx(), riccati: times[1], control_step }
}

/// One row of the simulation-time study.
#[derive(Debug, Clone)]
pub struct SimtimeRow {
    /// Links.
    pub n: usize,
    /// Step used \[s\].
    pub dt: f64,
    /// Wall time of 10 s under ff.
    pub wall: Duration,
}

/// Simulates 10 s under the ff baseline for each n (1 m, 1 kg hose, perturb-cable start).
pub fn simtime_table(ns: &[usize], mut progress: impl FnMut(usize)) -> Vec<SimtimeRow> {
    ns.iter()
        .map(|&n| {
            progress(n);
            let (p, s, inputs) = two_quad_system(n, 1.0, 1.0);
            let eq = Equilibrium::from_positions(
                &p,
                &[nalgebra::Vector3::zeros(), nalgebra::Vector3::new(0.6, 0.0, 0.0)],
                &[0.0, 0.0],
            )
            .expect("reachable");
            let traj = FlatTrajectory::hold(&p, &eq);
            let dt = stable_step(&p, &s, &inputs, 1e-3);
            let mut ff = Baseline::new(&p, &traj, BaselineGains::default(), Limits::default_for(&p));
            let mut law = |t: f64, x: &State, out: &mut Inputs| ff.control(t, x, out);
            let settings = RunSettings { duration: 10.0, dt, sample_every: usize::MAX, accuracy: Accuracy::Default };
            let mut state = s.clone();
            let start = Instant::now();
            let _ = run_sampled(
                &p,
                ChainDynamics::new(),
                &mut state,
                &mut law,
                Sampling::Hold { every: 1 },
                &[],
                &settings,
                |_| {},
            );
            SimtimeRow { n, dt, wall: start.elapsed() }
        })
        .collect()
}

/// Cost of one EKF cycle on setpoint-2quad (n = 10, n_Q = 2): propagate 20 ms, then update
/// with one message of every kind from both vehicles (10 measurements).
pub fn estimator_cycle(n: usize) -> Duration {
    use crate::estimate::ekf::{Belief, EkfConfig, propagate, update};
    use crate::estimate::{Measurement, Observation};
    let (p, s, inputs) = two_quad_system(n, 1.0, 1.0);
    let cfg = EkfConfig::default();
    let b0 = Belief::new(&p, &cfg, 0.0, s.clone());
    // Measurements consistent with the state 20 ms on (what the vehicles would report).
    let mut later = s.clone();
    let mut integrator = crate::sim::Rkmk4::new(&p, crate::model::ChainDynamics::new());
    for _ in 0..20 {
        let _ = integrator.step(&p, &mut later, &inputs, &[], 1e-3);
    }
    let op = crate::linearize::operating_point(&p, 0.02, &later, &inputs).expect("regular");
    let batch: Vec<Measurement> = (0..2)
        .flat_map(|j| {
            let k = p.quads()[j].index;
            let rot = later.R[j];
            [
                Observation::Position(op.x[k]),
                Observation::Velocity(op.v[k]),
                Observation::Attitude(rot),
                Observation::BodyRates(later.Omega[j]),
                Observation::SpecificForce(rot.transpose() * (op.a[k] + nalgebra::Vector3::z() * p.g())),
            ]
            .map(|observation| Measurement { t: 0.02, quad: j, observation })
        })
        .collect();
    let mut integrator = crate::sim::Rkmk4::new(&p, crate::model::ChainDynamics::new());
    // Steady state: the belief carries the linearisation of its previous update.
    let mut warm = b0.clone();
    propagate(&p, &cfg, &mut warm, 0.02, &|_, _| inputs.clone(), &mut integrator);
    let _ = update(&p, &cfg, &mut warm, &batch, &inputs, cfg.gate);
    let b0 = Belief { t: 0.0, x: s.clone(), ..warm };
    time_per_call(|| {
        let mut b = b0.clone();
        propagate(&p, &cfg, &mut b, 0.02, &|_, _| inputs.clone(), &mut integrator);
        let r = update(&p, &cfg, &mut b, &batch, &inputs, cfg.gate);
        std::hint::black_box(r);
    })
}
