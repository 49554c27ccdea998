//! What the service publishes of itself at every tick: the fleet's links and modes, the hose
//! estimate, the estimator's health. Plain data (serialised as the API's status document);
//! model frames (ENU, FLU), SI units.
#![allow(non_snake_case)]

use serde::Serialize;

use super::flight::{Breach, FlightManager, MissionRecord, TeamMode};
use crate::linearize::error::{psi_R, psi_q};
use crate::link::health::HealthReport;

/// One vehicle as the ground station sees it.
#[derive(Debug, Clone, Serialize, PartialEq, utoipa::ToSchema)]
pub struct VehicleStatus {
    /// MAVLink system id.
    pub sysid: u8,
    /// The hose point it carries (0..n).
    pub index: usize,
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
    /// Frames its link refused so far (unexpected sysid, unsigned, badly signed, invalid).
    pub refused: crate::link::health::RefusedFrames,
    /// Estimated position \[m\].
    pub position: [f64; 3],
    /// Estimated attitude quaternion (w, x, y, z), R_ENU←FLU.
    pub attitude: [f64; 4],
    /// Battery fraction left, as reported (None before a SYS_STATUS).
    pub battery: Option<f64>,
    /// The thrust it applies (reported) or is commanded \[N\].
    pub thrust: f64,
    /// Its thrust at full throttle, as learnt (its configured maximum × its thrust
    /// effectiveness) \[N\].
    pub max_thrust: f64,
    /// The thrust it produces per unit the model expects, learnt from its accelerometer
    /// (1: as configured; 0.8: 20 % weaker).
    pub thrust_effectiveness: f64,
    /// The thrust the safety monitor allows before it calls saturation (the margin kept
    /// below full throttle) \[N\].
    pub thrust_ceiling: f64,
    /// The external force estimated on it (wind, a gust, a heavier hose's pull; model
    /// frame, z up;
    /// zeros without `[control] offset_free`) \[N\].
    pub disturbance: [f64; 3],
    /// Its safety settings: reading, safe, unsafe (which and why) or unanswered.
    pub settings: super::session::Settings,
    /// The parameters read from it.
    pub parameters: std::collections::BTreeMap<String, f64>,
    /// Its attitude loop as identified before the first mission (`[control] identify`;
    /// None before, or without identification).
    pub attitude_loop: Option<crate::estimate::identify::VehicleFit>,
    /// Its attitude lag in the cascade's model \[s\] (0.08 until identified).
    pub modelled_lag: f64,
    /// The smallest delay margin of its channels in the cascade designed on the
    /// identification, coarse and fine gains \[s\] (None before).
    pub delay_margin: Option<f64>,
}

/// Control-tick latency over the last [`TICK_WINDOW`] ticks \[ms\]: the work of a tick (from
/// its wake-up to its setpoints handed to the sockets), and how late it woke after its due
/// time (the timer's resolution, and the machine's load).
#[derive(Debug, Clone, Copy, Default, Serialize, PartialEq, utoipa::ToSchema)]
pub struct TickLatency {
    /// Median work.
    pub p50_ms: f64,
    /// 99th percentile of the work.
    pub p99_ms: f64,
    /// Largest work.
    pub max_ms: f64,
    /// 99th percentile of the wake-up's lateness.
    pub late_p99_ms: f64,
    /// Largest lateness of a wake-up (the thread not running when its tick was due).
    pub late_max_ms: f64,
    /// Ticks in the window.
    pub ticks: usize,
}

/// Ticks the latency figures cover.
pub const TICK_WINDOW: usize = 1000;

fn quantiles(mut v: Vec<f64>, q: &[f64]) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    q.iter().map(|q| v[((q * (v.len() - 1) as f64).round() as usize).min(v.len() - 1)] * 1e3).collect()
}

impl TickLatency {
    /// The figures of `window`: per tick (work, lateness) in seconds, any order.
    pub fn of(window: &[(f64, f64)]) -> Self {
        if window.is_empty() {
            return Self::default();
        }
        let work = quantiles(window.iter().map(|w| w.0).collect(), &[0.5, 0.99, 1.0]);
        let late = quantiles(window.iter().map(|w| w.1).collect(), &[0.99, 1.0]);
        Self {
            p50_ms: work[0],
            p99_ms: work[1],
            max_ms: work[2],
            late_p99_ms: late[0],
            late_max_ms: late[1],
            ticks: window.len(),
        }
    }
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
    /// Ψ_q per link, i = 1..n.
    pub psi_q_links: Vec<f64>,
    /// Ψ_R per vehicle.
    pub psi_R_vehicles: Vec<f64>,
    /// The cascade's fine gain (dual mode): its weight on δx_0, chosen by the measured
    /// round trip (null: the coarse gain alone, as until every vehicle answers TIMESYNC).
    pub fine_gain_weight: Option<f64>,
    /// Its share in the law now, 0..1 (it blends in near the goal, out far from it).
    pub fine_gain_share: f64,
}

/// The hose estimate and the estimator's health.
#[derive(Debug, Clone, Serialize, PartialEq, utoipa::ToSchema)]
pub struct EstimateStatus {
    /// Estimated hose points x_0..x_n \[m\] (on the ground: laid between the vehicles).
    pub points: Vec<[f64; 3]>,
    /// Every vehicle stands disarmed: the hose lies on the ground, its shape between them
    /// not estimated (the filter runs in flight; `service::lying`).
    pub on_ground: bool,
    /// Estimated ‖x_0 − x_0d‖ \[m\].
    pub x0_error: f64,
    /// Filter resets so far.
    pub resets: usize,
    /// Measurements refused so far.
    pub rejected: usize,
    /// Mean NIS per degree of freedom over the recent updates.
    pub mean_nis: f64,
    /// The filter's standard deviation of x_0, √(tr P_x0 / 3) \[m\].
    pub sigma_x0: f64,
    /// The largest over the links of the standard deviation of the link direction,
    /// √(tr P_ζi / 2) \[rad\].
    pub sigma_q: f64,
}

/// Something that happened (a failsafe, a mode change, a command's outcome), for a person.
#[derive(Debug, Clone, Serialize, PartialEq, utoipa::ToSchema)]
pub struct EventStatus {
    /// Ground time \[s\].
    pub t: f64,
    /// The vehicle concerned (index), if one.
    pub vehicle: Option<usize>,
    /// What: `safety`, `team_mode`, `mission`, `link_lost`, `filter_reset`, `command`, ...
    pub event: String,
    /// Details.
    pub detail: String,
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
    /// The misses by cause, and the latest ones.
    pub deadline_miss_causes: super::deadline::DeadlineMisses,
    /// The control thread's SCHED_FIFO priority as the kernel has it (0: the normal
    /// scheduler, as when `[control] realtime_priority` was refused or is 0).
    pub realtime_priority: u8,
    /// How long the recent control ticks took, from their due time to their setpoints sent.
    pub tick_latency: TickLatency,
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
    /// The latest events, oldest first (at most [`RECENT_EVENTS`]; left out of the journal's
    /// snapshots, which has the events themselves).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub events: Vec<EventStatus>,
    /// The API's readers: live streams and the cap, refusals, stalled connections.
    pub readers: Option<super::readers::ReadersStatus>,
    /// Forwarding to observers (`[[forward]]`), per endpoint.
    pub forwarding: Vec<crate::link::forward::ForwardStatus>,
}

/// How many events the status carries.
pub const RECENT_EVENTS: usize = 32;

impl Default for Status {
    fn default() -> Self {
        Self {
            t: 0.0,
            ticks: 0,
            withheld: 0,
            deadline_misses: 0,
            deadline_miss_causes: Default::default(),
            realtime_priority: 0,
            tick_latency: TickLatency::default(),
            vehicles: Vec::new(),
            estimate: None,
            team: TeamStatus { mode: TeamMode::Idle, since: 0.0, reason: "starting".into() },
            mission: None,
            breach: None,
            desired: None,
            tracking: None,
            events: Vec::new(),
            forwarding: Vec::new(),
            readers: None,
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
        let on_ground = fm.sessions().all(|s| s.armed() == Some(false));
        let mut points = x.positions(p);
        if on_ground {
            let measured: Vec<_> = core.measured_positions().iter().map(|m| m.map(|(_, x)| x)).collect();
            points = super::lying::lying_points(p, &measured, &points);
        }
        let vehicles = fm
            .sessions()
            .zip(links)
            .enumerate()
            .map(|(j, (s, (sysid, h)))| {
                let q = nalgebra::UnitQuaternion::from_matrix(&x.R[j]);
                VehicleStatus {
                    sysid: *sysid,
                    index: p.quads()[j].index,
                    mode: s.mode_name(),
                    armed: s.armed(),
                    offboard: s.offboard_at().is_some(),
                    since_heard: if h.since_heard.is_finite() { h.since_heard } else { -1.0 },
                    rate: h.rate,
                    loss: h.loss,
                    silent: h.silent,
                    refused: h.refused,
                    position: v3(&points[p.quads()[j].index]),
                    attitude: [q.w, q.i, q.j, q.k],
                    battery: fm.vehicles().get(j).and_then(|v| v.battery),
                    thrust: core.inputs().f[j],
                    max_thrust: core.max_thrust()[j] * core.thrust_effectiveness(j),
                    thrust_effectiveness: core.thrust_effectiveness(j),
                    thrust_ceiling: core.thrust_ceiling(j, fm.limits().thrust_margin),
                    disturbance: core.disturbance(j).into(),
                    settings: s.settings(t),
                    parameters: s.parameters().clone(),
                    attitude_loop: fm.identified().and_then(|f| f.get(j).copied().flatten()),
                    modelled_lag: core.modelled_lags().get(j).copied().unwrap_or(f64::NAN),
                    delay_margin: fm.margins().map(|(c, f)| {
                        c.iter()
                            .chain(f)
                            .filter(|m| m.vehicle == j)
                            .map(|m| m.delay_margin)
                            .fold(f64::INFINITY, f64::min)
                    }),
                }
            })
            .collect();
        let health = core.filter().health(t);
        let x0_error = desired.map_or(f64::NAN, |d| (x.x0 - d.x[0]).norm());
        let estimate = EstimateStatus {
            points: points.iter().map(v3).collect(),
            on_ground,
            x0_error,
            resets: health.resets,
            rejected: health.rejected,
            mean_nis: health.mean_nis,
            sigma_x0: uncertainty(p, &core.filter().belief().P).0,
            sigma_q: uncertainty(p, &core.filter().belief().P).1,
        };
        let tracking = desired.map(|d| {
            let psi_q_links: Vec<f64> = d.q.iter().zip(&x.q).map(|(qd, q)| psi_q(qd, q)).collect();
            let psi_R_vehicles: Vec<f64> = d.quads.iter().zip(&x.R).map(|(qd, r)| psi_R(&qd.R, r)).collect();
            TrackingStatus {
                x0: x0_error,
                psi_q: psi_q_links.iter().copied().fold(0.0, f64::max),
                psi_R: psi_R_vehicles.iter().copied().fold(0.0, f64::max),
                psi_q_links,
                psi_R_vehicles,
                fine_gain_weight: core.fine_gain().map(|(w, _)| w),
                fine_gain_share: core.fine_gain().map_or(0.0, |(_, s)| s),
            }
        });
        let (mode, since, reason) = fm.mode();
        Status {
            t,
            ticks,
            withheld: fm.withheld(),
            deadline_misses: 0,
            deadline_miss_causes: Default::default(),
            realtime_priority: 0,
            tick_latency: TickLatency::default(),
            vehicles,
            estimate: Some(estimate),
            team: TeamStatus { mode, since, reason: reason.to_string() },
            mission: fm.active_mission().cloned(),
            breach: fm.breach().cloned(),
            // On the ground nothing is desired of the hose: no ghost hanging below the ground.
            desired: desired.filter(|_| !on_ground).map(|d| d.x.iter().map(v3).collect()),
            tracking: tracking.filter(|k| k.x0.is_finite()),
            events: Vec::new(),
            forwarding: Vec::new(),
            readers: None,
        }
    }
}

/// (σ of x_0 \[m\], largest σ of a link direction \[rad\]) from the filter's error-state
/// covariance (NaN where the layout has no base).
fn uncertainty(p: &crate::model::SystemParams, P: &nalgebra::DMatrix<f64>) -> (f64, f64) {
    let z = crate::linearize::ZLayout::of(&crate::linearize::Layout::of(p));
    let block = |at: usize, len: usize| (at..at + len).map(|k| P[(k, k)]).sum::<f64>() / len as f64;
    let x0 = if z.has_base() { block(z.dx0(), 3).max(0.0).sqrt() } else { f64::NAN };
    let q = (1..=p.n()).map(|i| block(z.zeta(i), 2).max(0.0).sqrt()).fold(0.0, f64::max);
    (x0, q)
}
