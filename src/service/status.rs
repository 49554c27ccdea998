//! What the service publishes of itself at every tick: the fleet's links and modes, the hose
//! estimate, the estimator's health. Plain data (serialised as the API's status document);
//! model frames (ENU, FLU), SI units.
#![allow(non_snake_case)]

use serde::Serialize;

use super::flight::{Breach, FlightManager, MissionRecord, TeamMode};
use crate::link::health::HealthReport;

/// One vehicle as the ground station sees it.
#[derive(Debug, Clone, Serialize, PartialEq, utoipa::ToSchema)]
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
    /// Battery fraction left, as reported (None before a SYS_STATUS).
    pub battery: Option<f64>,
}

/// The team's mode.
#[derive(Debug, Clone, Serialize, PartialEq, utoipa::ToSchema)]
pub struct TeamStatus {
    /// idle, taking_off, flying, holding, landing, estopped.
    pub mode: TeamMode,
    /// Since when \[s\].
    pub since: f64,
    /// Why, for a person.
    pub reason: String,
}

/// Tracking errors against the desired state (the paper's measures).
#[derive(Debug, Clone, Serialize, PartialEq, utoipa::ToSchema)]
pub struct TrackingStatus {
    /// ‖x_0 − x_0d‖ \[m\].
    pub x0: f64,
    /// max_i Ψ_q = 1 − q_id · q_i over the links.
    pub psi_q: f64,
    /// max_j Ψ_R = ½ tr(I − R_jdᵀ R_j) over the vehicles.
    pub psi_R: f64,
}

/// The hose estimate and the estimator's health.
#[derive(Debug, Clone, Serialize, PartialEq, utoipa::ToSchema)]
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
#[derive(Debug, Clone, Serialize, PartialEq, utoipa::ToSchema)]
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
    /// The team's mode.
    pub team: TeamStatus,
    /// The running mission, if any.
    pub mission: Option<MissionRecord>,
    /// The last safety breach, if any.
    pub breach: Option<Breach>,
    /// The desired hose points x_0d..x_nd \[m\] (None when the reference cannot be sampled).
    pub desired: Option<Vec<[f64; 3]>>,
    /// Tracking errors of the estimate against the desired state.
    pub tracking: Option<TrackingStatus>,
}

impl Default for Status {
    fn default() -> Self {
        Self {
            t: 0.0,
            ticks: 0,
            withheld: 0,
            deadline_misses: 0,
            vehicles: Vec::new(),
            estimate: None,
            team: TeamStatus { mode: TeamMode::Idle, since: 0.0, reason: "starting".into() },
            mission: None,
            breach: None,
            desired: None,
            tracking: None,
        }
    }
}

fn v3(v: &nalgebra::Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

impl Status {
    /// The status at ground time `t`, from the flight manager, the links' health and the
    /// desired state at `t`.
    pub fn of(
        t: f64,
        ticks: usize,
        fm: &FlightManager,
        links: &[(u8, HealthReport)],
        desired: Option<&crate::flatness::FlatSample>,
    ) -> Self {
        let core = fm.core();
        let p = core.system();
        let x = &core.filter().belief().x;
        let points = x.positions(p);
        let vehicles = fm
            .sessions()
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
                    battery: fm.battery().get(j).copied().flatten(),
                }
            })
            .collect();
        let health = core.filter().health(t);
        let x0_error = desired.map_or(f64::NAN, |d| (x.x0 - d.x[0]).norm());
        let estimate = EstimateStatus {
            points: points.iter().map(v3).collect(),
            x0_error,
            resets: health.resets,
            rejected: health.rejected,
            mean_nis: health.mean_nis,
        };
        let tracking = desired.map(|d| TrackingStatus {
            x0: x0_error,
            psi_q: d.q.iter().zip(&x.q).map(|(qd, q)| 1.0 - qd.dot(q)).fold(0.0, f64::max),
            psi_R: d
                .quads
                .iter()
                .zip(&x.R)
                .map(|(qd, r)| 0.5 * (nalgebra::Matrix3::identity() - qd.R.transpose() * r).trace())
                .fold(0.0, f64::max),
        });
        let (mode, since, reason) = fm.mode();
        Status {
            t,
            ticks,
            withheld: fm.withheld(),
            deadline_misses: 0,
            vehicles,
            estimate: Some(estimate),
            team: TeamStatus { mode, since, reason: reason.to_string() },
            mission: fm.active_mission().cloned(),
            breach: fm.breach().cloned(),
            desired: desired.map(|d| d.x.iter().map(v3).collect()),
            tracking: tracking.filter(|k| k.x0.is_finite()),
        }
    }
}
