//! One control tick of the service, free of sockets and clocks: telemetry in (model frame),
//! the hose filter's estimate, the cascaded thrust-vector LQR, one SET_ATTITUDE_TARGET per
//! vehicle out. `skyhose bench latency` times it; `serve` drives it over UDP.

use mavlink::dialects::common::MavMessage;
use nalgebra::Vector3;

use crate::config::Scenario;
use crate::control::DEFAULT_THRUST_FACTOR;
use crate::control::RiccatiStatus;
use crate::control::cascade::{ThrustCommand, ThrustVectorLqr};
use crate::estimate::{EkfConfig, HoseFilter};
use crate::link::codec::{AttitudeSetpoint, Telemetry, attitude_target, measurements};
use crate::model::Inputs;

/// Why the core could not be built or could not command.
#[derive(Debug, thiserror::Error)]
pub enum CoreError {
    /// The scenario has no trajectory to hold.
    #[error("scenario {0:?} has no [trajectory] or formation to hold")]
    NoTrajectory(String),
    /// The desired trajectory cannot be sampled.
    #[error("no desired state at t = {0} s (trajectory singular or ended)")]
    Desired(f64),
    /// The estimate or the commands are not finite: nothing is sent, so the vehicles'
    /// offboard-loss failsafe (hold, then land) takes over if it persists.
    #[error("non-finite command at t = {0} s (estimate diverged); no setpoint sent")]
    NonFinite(f64),
    /// The cascaded LQR could not be designed.
    #[error("cascade design failed: {0:?}")]
    Design(RiccatiStatus),
}

/// Estimator + cascaded controller for one fleet.
pub struct ControlCore {
    filter: HoseFilter,
    ctrl: ThrustVectorLqr,
    inputs: Inputs,
    max_thrust: Vec<f64>,
    /// Per vehicle: ground time − vehicle time, the smallest seen (the fastest delivery).
    clock_offset: Vec<Option<f64>>,
}

impl ControlCore {
    /// Builds the core for a scenario's formation (cascade weights R = 5, as tested).
    pub fn new(sc: &Scenario) -> Result<Self, CoreError> {
        let p = &sc.system;
        let traj = sc.trajectory.clone().ok_or_else(|| CoreError::NoTrajectory(sc.name.clone()))?;
        let ctrl = ThrustVectorLqr::new(p, &traj, &ThrustVectorLqr::paper_weights(p), 5.0, 0.01, 25.0)
            .map_err(CoreError::Design)?;
        let nominal = traj.sample(p, 0.0).map_err(|_| CoreError::Desired(0.0))?;
        Ok(Self {
            filter: HoseFilter::new(p, EkfConfig::default(), 0.0, nominal.state()),
            ctrl,
            inputs: Inputs::zeros(p.n_q()),
            max_thrust: p.quads().iter().map(|q| DEFAULT_THRUST_FACTOR * q.mass * p.g()).collect(),
            clock_offset: vec![None; p.n_q()],
        })
    }

    /// Feeds one telemetry message of vehicle `j` that arrived at ground time `arrival`.
    /// Its vehicle stamp is mapped to the ground clock by the smallest offset seen so far.
    pub fn ingest(&mut self, j: usize, telemetry: &Telemetry, arrival: f64) {
        let Some(ts) = telemetry.stamp() else { return };
        let Some(slot) = self.clock_offset.get_mut(j) else { return };
        let offset = slot.map_or(arrival - ts, |o: f64| o.min(arrival - ts));
        *slot = Some(offset);
        for m in measurements(telemetry, j, ts + offset) {
            let _ = self.filter.push(m);
        }
    }

    /// The setpoints at ground time `t` (one SET_ATTITUDE_TARGET per vehicle, sysid
    /// `first_sysid + j`).
    pub fn tick(&mut self, t: f64, first_sysid: u8) -> Result<Vec<MavMessage>, CoreError> {
        // Feedback on the estimate from the first tick: no trust gate. (A gate that fed
        // the desired state until the filter was confident made it worse: 3.9 m drift.)
        let x = self.filter.estimate(t).clone();
        let cmds = self.ctrl.commands(t, &x).ok_or(CoreError::Desired(t))?;
        if !cmds.iter().all(ThrustCommand::is_finite) {
            return Err(CoreError::NonFinite(t));
        }
        let mut out = Vec::with_capacity(cmds.len());
        for (j, c) in cmds.iter().enumerate() {
            let sp = AttitudeSetpoint { R: c.R, Omega: None, thrust: c.f / self.max_thrust[j] };
            out.push(attitude_target(&sp, first_sysid.wrapping_add(j as u8), (t * 1e3) as u32));
            // The estimator's input model: thrust along the body axis; the moments are
            // tracked onboard and unknown here, taken as zero.
            self.inputs.f[j] = c.f;
            self.inputs.M[j] = Vector3::zeros();
        }
        self.filter.set_inputs(t, &self.inputs);
        Ok(out)
    }

    /// The current hose-state estimate's filter.
    pub fn filter(&self) -> &HoseFilter {
        &self.filter
    }
}
