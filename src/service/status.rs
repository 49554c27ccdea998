//! What the service publishes of itself at every tick: the fleet's links and modes, the hose
//! estimate, the estimator's health. Plain data (serialised as the API's status document);
//! model frames (ENU, FLU), SI units.
#![allow(non_snake_case)]

use serde::Serialize;

use super::core::ControlCore;
use super::session::Session;
use crate::link::health::HealthReport;

/// One vehicle as the ground station sees it.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct VehicleStatus {
    /// MAVLink system id.
    pub sysid: u8,
    /// Mode, per its last heartbeat (None before one).
    pub mode: Option<String>,
    /// Armed, per its last heartbeat.
    pub armed: Option<bool>,
    /// In the setpoint-taking mode.
    pub offboard: bool,
    /// Seconds since anything was heard from it.
    pub since_heard: f64,
    /// Messages per second over the last second.
    pub rate: f64,
    /// Fraction of frames lost (sequence gaps).
    pub loss: f64,
    /// Not heard for longer than the link-loss threshold.
    pub silent: bool,
    /// Estimated position \[m\].
    pub position: [f64; 3],
    /// Estimated attitude quaternion (w, x, y, z), R_ENU←FLU.
    pub attitude: [f64; 4],
}

/// The hose estimate and the estimator's health.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct EstimateStatus {
    /// Estimated hose points x_0..x_n \[m\].
    pub points: Vec<[f64; 3]>,
    /// Estimated ‖x_0 − x_0d‖ \[m\].
    pub x0_error: f64,
    /// Filter resets so far.
    pub resets: usize,
    /// Measurements refused so far.
    pub rejected: usize,
    /// Mean NIS per degree of freedom over the recent updates.
    pub mean_nis: f64,
}

/// The whole status document.
#[derive(Debug, Clone, Serialize, PartialEq, Default)]
pub struct Status {
    /// Ground time \[s\].
    pub t: f64,
    /// Control ticks run.
    pub ticks: usize,
    /// Ticks whose commands were withheld (not finite).
    pub withheld: usize,
    /// Control ticks that overran their period or were skipped.
    pub deadline_misses: usize,
    /// Per vehicle.
    pub vehicles: Vec<VehicleStatus>,
    /// The estimate (None before the first tick).
    pub estimate: Option<EstimateStatus>,
}

fn v3(v: &nalgebra::Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

impl Status {
    /// The status at ground time `t`, from the core, the sessions and the links' health.
    pub fn of(
        t: f64,
        ticks: usize,
        withheld: usize,
        core: &ControlCore,
        sessions: &[Session],
        links: &[(u8, HealthReport)],
    ) -> Self {
        let p = core.system();
        let x = &core.filter().belief().x;
        let points = x.positions(p);
        let vehicles = sessions
            .iter()
            .zip(links)
            .enumerate()
            .map(|(j, (s, (sysid, h)))| {
                let q = nalgebra::UnitQuaternion::from_matrix(&x.R[j]);
                VehicleStatus {
                    sysid: *sysid,
                    mode: s.mode_name(),
                    armed: s.armed(),
                    offboard: s.offboard_at().is_some(),
                    since_heard: if h.since_heard.is_finite() { h.since_heard } else { -1.0 },
                    rate: h.rate,
                    loss: h.loss,
                    silent: h.silent,
                    position: v3(&points[p.quads()[j].index]),
                    attitude: [q.w, q.i, q.j, q.k],
                }
            })
            .collect();
        let health = core.filter().health(t);
        let estimate = EstimateStatus {
            points: points.iter().map(v3).collect(),
            x0_error: core.desired_x0(t).map_or(f64::NAN, |d| (x.x0 - d).norm()),
            resets: health.resets,
            rejected: health.rejected,
            mean_nis: health.mean_nis,
        };
        Status { t, ticks, withheld, deadline_misses: 0, vehicles, estimate: Some(estimate) }
    }
}
