//! What the controller sees in a simulated flight: the true state, or an estimate from
//! simulated telemetry (the EKF, or the quasi-static shape of the measured formation).
#![allow(non_snake_case)]

use nalgebra::{Matrix3, Vector3};

use super::sensors::Telemetry;
use crate::config::Scenario;
use crate::estimate::{EkfConfig, HoseFilter, Observation, quasi_static};
use crate::model::{Inputs, State};

/// The EKF's estimate is handed to the LQR once every link's σ is below this \[deg\];
/// until then the team flies the ff baseline.
pub const TRUSTED_LINK_SIGMA_DEG: f64 = 2.0;

/// How long the EKF must stay confident before the LQR uses it \[s\].
pub const TRUST_AFTER: f64 = 0.5;

/// The largest angular standard deviation of any link in the filter's covariance \[deg\].
pub fn link_sigma_deg(f: &HoseFilter) -> f64 {
    let b = f.belief();
    let n = b.x.q.len();
    let z = crate::linearize::ZLayout::of(&crate::linearize::Layout { n, n_q: b.x.R.len(), base: true });
    (1..=n)
        .map(|i| {
            let k = z.zeta(i);
            let block = b.P.fixed_view::<2, 2>(k, k).into_owned();
            block.symmetric_eigenvalues().max().max(0.0).sqrt().to_degrees()
        })
        .fold(0.0, f64::max)
}

/// Which state the controller is fed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EstimatorKind {
    /// The simulator's true state.
    Truth,
    /// The EKF on simulated telemetry.
    Ekf,
    /// The hanging shape of the latest measured quadrotor positions and attitudes, at rest.
    QuasiStatic,
}

/// The source of the controller's state during a flight.
pub struct StateSource {
    kind: EstimatorKind,
    telemetry: Telemetry,
    filter: Option<HoseFilter>,
    positions: Vec<Vector3<f64>>,
    attitudes: Vec<Matrix3<f64>>,
    last: State,
    /// Since when the EKF's covariance has been below the trust threshold.
    confident_since: Option<f64>,
}

impl StateSource {
    /// Starts from the scenario's nominal (desired) state at t = 0: the ground station knows
    /// the commanded formation, not the hose's actual initial error.
    /// With `[control] offset_free`, the EKF estimates the disturbance forces too.
    pub fn new(sc: &Scenario, kind: EstimatorKind, mut ekf: EkfConfig) -> Self {
        if sc.control.offset_free && ekf.disturbance.is_none() {
            // Its vehicles' thrust is what they are commanded: a vertical force is the
            // disturbance's to carry (a heavier hose). What the plant hides is there from
            // t = 0, so the disturbances are learnt while the filter converges.
            ekf.disturbance = Some(crate::estimate::DisturbanceModel {
                vertical: true,
                hold_while_converging: false,
                ..Default::default()
            });
        }
        let nominal = sc
            .trajectory
            .as_ref()
            .and_then(|t| t.sample(&sc.system, 0.0).ok())
            .map_or_else(|| sc.initial.clone(), |d| d.state());
        let p = &sc.system;
        let x = nominal.positions(p);
        Self {
            kind,
            telemetry: Telemetry::new(&sc.plant, sc.telemetry.clone()),
            filter: (kind == EstimatorKind::Ekf).then(|| HoseFilter::new(p, ekf, 0.0, nominal.clone())),
            positions: p.quads().iter().map(|q| x[q.index]).collect(),
            attitudes: nominal.R.clone(),
            last: nominal,
            confident_since: None,
        }
    }

    /// The state the controller gets at `t` (the truth, or the estimate from the telemetry
    /// delivered by then).
    pub fn observe(&mut self, sc: &Scenario, t: f64, truth: &State) -> &State {
        if self.kind == EstimatorKind::Truth {
            self.last.clone_from(truth);
            return &self.last;
        }
        for m in self.telemetry.deliver(t) {
            match &m.observation {
                Observation::Position(x) => self.positions[m.quad] = *x,
                Observation::Attitude(R) => self.attitudes[m.quad] = *R,
                _ => {}
            }
            if let Some(f) = self.filter.as_mut() {
                let _ = f.push(m);
            }
        }
        match self.filter.as_mut() {
            Some(f) => self.last.clone_from(f.estimate(t)),
            None => {
                if let Ok(s) = quasi_static(&sc.system, &self.positions, &self.attitudes) {
                    self.last = s;
                }
            }
        }
        &self.last
    }

    /// Tells the estimator which command applies from `t` on, and lets the vehicles sample
    /// their sensors at `t` (the accelerometer sees the acceleration under that command).
    pub fn command(&mut self, sc: &Scenario, t: f64, truth: &State, u: &Inputs) {
        if self.kind == EstimatorKind::Truth {
            return;
        }
        if let Some(f) = self.filter.as_mut() {
            f.set_inputs(t, u);
        }
        let mut felt = Vec::new();
        sc.environment.add_forces(&sc.plant, truth, t, &mut felt);
        self.telemetry.sample(&sc.plant, t, truth, u, &felt);
    }

    /// Which estimator.
    pub fn kind(&self) -> EstimatorKind {
        self.kind
    }

    /// The last state handed to the controller.
    pub fn last(&self) -> &State {
        &self.last
    }

    /// Whether the controller may trust the estimate at `t`: always for the truth and the
    /// quasi-static shape; for the EKF once it is past its grace period and every link's
    /// angular standard deviation has stayed below [`TRUSTED_LINK_SIGMA_DEG`] for
    /// [`TRUST_AFTER`] (the covariance alone is optimistic during the first, strongly
    /// nonlinear, fraction of a second).
    pub fn trusted(&mut self, t: f64) -> bool {
        let Some(f) = self.filter.as_ref() else { return true };
        if !(f.settled(t) && link_sigma_deg(f) < TRUSTED_LINK_SIGMA_DEG) {
            self.confident_since = None;
            return false;
        }
        let since = *self.confident_since.get_or_insert(t);
        t - since >= TRUST_AFTER
    }

    /// The filter, when there is one.
    pub fn filter(&self) -> Option<&HoseFilter> {
        self.filter.as_ref()
    }
}
