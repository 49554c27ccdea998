//! Synthetic telemetry from the simulated plant: per-vehicle sampling rate, latency, noise
//! and packet loss, seeded. What a real autopilot would send, in the model frame.
#![allow(non_snake_case)]

use std::collections::VecDeque;

use nalgebra::Vector3;

pub use crate::estimate::telemetry::{SensorSet, TelemetryConfig};
use crate::estimate::{Measurement, Observation};
use crate::math::{rng::Rng, so3};
use crate::model::{
    Accelerations, ChainDynamics, Dynamics, Inputs, State, SystemParams, point_accelerations, point_forces,
};

/// Generates measurements from the true state and holds them until their delivery time.
pub struct Telemetry {
    cfg: TelemetryConfig,
    rng: Rng,
    next_sample: Vec<f64>,
    in_flight: VecDeque<(f64, Measurement)>,
    silenced: Vec<Option<f64>>,
}

impl Telemetry {
    /// Vehicles sample at staggered phases so that they are not synchronised.
    pub fn new(p: &SystemParams, cfg: TelemetryConfig) -> Self {
        let period = 1.0 / cfg.rate;
        let next_sample = (0..p.n_q()).map(|j| period * j as f64 / p.n_q() as f64).collect();
        Self { rng: Rng::new(cfg.seed), cfg, next_sample, in_flight: VecDeque::new(), silenced: vec![None; p.n_q()] }
    }

    /// From time `t` on, vehicle `quad` sends nothing (a lost link).
    pub fn silence(&mut self, quad: usize, t: f64) {
        self.silenced[quad] = Some(t);
    }

    /// Samples the true `state` at time `t` (under the applied `inputs`) for every vehicle
    /// that is due.
    pub fn sample(&mut self, p: &SystemParams, t: f64, state: &State, inputs: &Inputs, external: &[Vector3<f64>]) {
        let due: Vec<usize> = (0..p.n_q()).filter(|&j| t + 1e-12 >= self.next_sample[j]).collect();
        if due.is_empty() {
            return;
        }
        let mut u = vec![Vector3::zeros(); p.n() + 1];
        point_forces(p, state, inputs, external, &mut u);
        let mut acc = Accelerations::zeros(p);
        let _ = ChainDynamics::new().accelerations(p, state, &u, &inputs.M, &mut acc);
        let a = point_accelerations(p, state, &acc);
        let (x, v) = (state.positions(p), state.velocities(p));
        for j in due {
            self.next_sample[j] += 1.0 / self.cfg.rate;
            if self.silenced[j].is_some_and(|s| t >= s) {
                continue;
            }
            let k = p.quads()[j].index;
            let n = self.cfg.noise;
            let s = self.cfg.sensors;
            let R = state.R[j];
            let mut obs = Vec::new();
            if s.position {
                obs.push(Observation::Position(x[k] + self.rng.normal3(n.position)));
            }
            if s.velocity {
                obs.push(Observation::Velocity(v[k] + self.rng.normal3(n.velocity)));
            }
            if s.attitude {
                obs.push(Observation::Attitude(R * so3::exp(&self.rng.normal3(n.attitude))));
            }
            if s.body_rates {
                obs.push(Observation::BodyRates(state.Omega[j] + self.rng.normal3(n.body_rates)));
            }
            if s.specific_force {
                let f = R.transpose() * (a[k] + Vector3::z() * p.g());
                obs.push(Observation::SpecificForce(f + self.rng.normal3(n.specific_force)));
            }
            for observation in obs {
                if self.rng.uniform() < self.cfg.loss {
                    continue;
                }
                self.in_flight.push_back((t + self.cfg.latency, Measurement { t, quad: j, observation }));
            }
        }
    }

    /// Measurements delivered by time `t`, in delivery order.
    pub fn deliver(&mut self, t: f64) -> Vec<Measurement> {
        let mut out = Vec::new();
        while self.in_flight.front().is_some_and(|(d, _)| *d <= t + 1e-12) {
            out.push(self.in_flight.pop_front().expect("checked").1);
        }
        out
    }
}
