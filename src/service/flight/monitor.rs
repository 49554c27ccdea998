//! The in-flight safety monitor: link loss, a stalled control loop, the estimate against the
//! geofence, tilt and separation limits, thrust saturation, and estimator divergence, each
//! turned into the team's defined response (see the module above).

use nalgebra::Vector3;
use serde::Serialize;

use super::state::TeamState;
use super::{FlightManager, TeamMode};
use crate::link::health::HealthReport;

/// Commanded thrust above (1 − margin/2) of the maximum for this long is a saturation \[s\].
pub const SATURATION_TIME: f64 = 0.5;
/// Filter resets in the first seconds after the LQR takes the team are its settling, not a
/// divergence \[s\].
pub const DIVERGENCE_GRACE: f64 = 2.0;

/// This many divergences within [`DIVERGENCE_WINDOW`] end the LQR hold in a team hold (the
/// vehicles' own position hold): the estimate cannot be flown on.
pub const DIVERGENCE_LIMIT: usize = 3;
/// See [`DIVERGENCE_LIMIT`] \[s\].
pub const DIVERGENCE_WINDOW: f64 = 10.0;

/// A control tick whose work (from its wake-up to its setpoints sent) took longer than this
/// holds the team \[s\]: for that long no setpoint went out, no telemetry was read and no
/// limit was watched. Under [`crate::link::health::SILENT_AFTER`] (0.3 s), so a loop that
/// stalls is named as such before the unread telemetry looks like a lost link (the 50 m
/// hose's dense take-off filter made ticks of 111 and 257 ms live, and the link-loss failsafe
/// held the team for a silence that was the loop's own). The 30 m hose's live take-off, whose
/// longest ticks were 100 ms, is inside it.
pub const LOOP_STALL: f64 = 0.25;

/// A safety limit crossed.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct Breach {
    /// Ground time \[s\].
    pub t: f64,
    /// `link_lost`, `loop_stall`, `disarmed`, `geofence`, `tilt`, `separation`,
    /// `disturbance`, `thrust`, `divergence`.
    pub kind: &'static str,
    /// The vehicle concerned, if one.
    pub vehicle: Option<usize>,
    /// What was seen, against which limit.
    pub detail: String,
}

impl FlightManager {
    pub(super) fn watch_links(&mut self, t: f64, health: &[HealthReport]) {
        for (j, h) in health.iter().enumerate().take(self.vehicles.len()) {
            let lost = h.silent && h.since_heard.is_finite();
            if lost && !self.vehicles[j].lost {
                let detail = format!("nothing heard for {:.2} s", h.since_heard);
                self.event(t, Some(j), "link_lost", detail.clone());
                self.breach = Some(Breach { t, kind: "link_lost", vehicle: Some(j), detail });
                let why = format!("link lost: vehicle {j}");
                match self.state.mode() {
                    TeamMode::Flying | TeamMode::TakingOff => self.team_hold(t, &why),
                    TeamMode::Holding => {
                        self.mode_since = t;
                        self.reason = why;
                    }
                    _ => {}
                }
                // The land timer starts now.
                if let TeamState::Holding { lands_at } = &mut self.state {
                    *lands_at = Some(t + self.limits.land_after_link_loss);
                }
            } else if !lost && self.vehicles[j].lost {
                self.event(t, Some(j), "link_back", format!("heard again after {:.2} s", h.since_heard));
            }
            self.vehicles[j].lost = lost;
        }
    }

    /// The control loop's last tick at ground time `t` took `work` seconds: past the stall
    /// bound ([`LOOP_STALL`], or the one set by [`FlightManager::with_loop_stall`]) a team
    /// under the service (flying, or taking off) holds on the vehicles' own, the mission
    /// aborted; in any other mode the stall is an event. Returns whether it was a stall.
    pub fn watch_loop(&mut self, t: f64, work: f64) -> bool {
        if work.is_nan() || work <= self.loop_stall {
            return false;
        }
        let detail = format!(
            "a control tick took {:.0} ms of work (bound {:.0} ms): no setpoints, telemetry or limits for that long",
            work * 1e3,
            self.loop_stall * 1e3
        );
        tracing::warn!(t, work, "safety: loop stall: {detail}");
        self.event(t, None, "safety", format!("loop_stall: {detail}"));
        if matches!(self.state.mode(), TeamMode::Flying | TeamMode::TakingOff) {
            self.breach = Some(Breach { t, kind: "loop_stall", vehicle: None, detail: detail.clone() });
            self.team_hold(t, &format!("loop stall: {detail}"));
        }
        true
    }

    /// A vehicle that disarms in flight (a reboot, its own failsafe, someone's stick) no
    /// longer carries its share of the hose: the team lands.
    pub(super) fn watch_disarms(&mut self, t: f64) {
        for j in 0..self.vehicles.len() {
            let armed = self.vehicles[j].session.armed() == Some(true);
            let was = std::mem::replace(&mut self.vehicles[j].was_armed, armed);
            let airborne = self.state.airborne();
            if was && !armed && airborne && self.vehicles[j].session.armed().is_some() {
                let detail = "disarmed in flight".to_string();
                self.event(t, Some(j), "safety", format!("vehicle {j} {detail}: the team lands"));
                self.breach = Some(Breach { t, kind: "disarmed", vehicle: Some(j), detail });
                self.finish_mission(t, super::MissionState::Aborted, &format!("vehicle {j} disarmed in flight"));
                self.begin_landing(t, &format!("vehicle {j} disarmed in flight"));
            }
        }
    }

    /// Checks the estimate and the commands while flying.
    pub(super) fn monitor(&mut self, t: f64) {
        let health = self.core.filter().health(t);
        let fresh_resets = health.resets > self.resets_seen;
        self.resets_seen = health.resets;
        // The estimate is trusted once the filter is past its grace period and a while has
        // passed since it was last started over.
        let settled = self.core.filter().settled(t) && t - self.estimate_since > DIVERGENCE_GRACE;
        let was_settled = match &mut self.state {
            TeamState::Flying(f) => std::mem::replace(&mut f.estimate_settled, settled && !fresh_resets),
            _ => false,
        };
        let [fence_slack, tilt_slack] = self.limits.monitor_slack;
        let mut breach: Option<(&'static str, Option<usize>, String)> = None;
        if settled {
            let points = self.core.filter().belief().x.positions(self.core.system());
            if let Some((k, v)) = points.iter().enumerate().find(|(_, v)| !self.limits.inside(v, fence_slack)) {
                breach = Some((
                    "geofence",
                    None,
                    format!(
                        "point {k} estimated at [{:.2}, {:.2}, {:.2}] m, outside the geofence by more than {fence_slack} m",
                        v.x, v.y, v.z
                    ),
                ));
            }
        }
        // Tilt and separation from the vehicles' own measurements.
        for (j, r) in self.core.measured_attitudes().iter().enumerate() {
            let Some(r) = r else { continue };
            let tilt = (r * Vector3::z()).z.clamp(-1.0, 1.0).acos().to_degrees();
            if breach.is_none() && tilt > self.limits.max_tilt_deg + tilt_slack {
                breach =
                    Some(("tilt", Some(j), format!("tilt {tilt:.1}° > {} + {tilt_slack}°", self.limits.max_tilt_deg)));
            }
        }
        let quads: Vec<Option<Vector3<f64>>> =
            self.core.measured_positions().iter().map(|m| m.map(|(_, x)| x)).collect();
        for j in 0..quads.len() {
            for k in j + 1..quads.len() {
                let (Some(a), Some(b)) = (quads[j], quads[k]) else { continue };
                let d = (a - b).norm();
                if breach.is_none() && d < self.limits.min_separation {
                    breach = Some((
                        "separation",
                        Some(j),
                        format!("vehicles {j} and {k} {d:.2} m apart < {} m", self.limits.min_separation),
                    ));
                }
            }
        }
        // A disturbance the thrust margin cannot carry, seen before the thrust saturates: the
        // thrust vector that holds the desired state against it is above the ceiling, or the
        // estimate is at its bound.
        if settled && breach.is_none() {
            if let Some(d) = self.core.desired(t) {
                for (j, q) in d.quads.iter().enumerate() {
                    let force = self.core.disturbance(j);
                    let need = (q.thrust_vector - force).norm();
                    let ceiling = self.core.thrust_ceiling(j, self.limits.thrust_margin);
                    let bound = self.core.disturbance_at_bound(j);
                    if need > ceiling || bound {
                        let why = if bound { "the estimate at its bound" } else { "more than the margin allows" };
                        breach = Some((
                            "disturbance",
                            Some(j),
                            format!(
                                "estimated force [{:.2}, {:.2}, {:.2}] N on vehicle {j}: {why} (thrust needed {need:.1} N, ceiling {ceiling:.1} N)",
                                force.x, force.y, force.z
                            ),
                        ));
                        break;
                    }
                }
            }
        }
        let ceiling = 1.0 - self.limits.thrust_margin / 2.0;
        let saturated = self.last_setpoints.iter().position(|m| matches!(m, mavlink::dialects::common::MavMessage::SET_ATTITUDE_TARGET(s) if f64::from(s.thrust) > ceiling));
        match (saturated, self.saturated_since) {
            (Some(j), Some(since)) if t - since >= SATURATION_TIME && breach.is_none() => {
                breach = Some((
                    "thrust",
                    Some(j),
                    format!("thrust above {:.0} % of the maximum for {SATURATION_TIME} s", 100.0 * ceiling),
                ));
            }
            (Some(_), None) => self.saturated_since = Some(t),
            (None, _) => self.saturated_since = None,
            _ => {}
        }
        if let Some((kind, vehicle, detail)) = breach {
            tracing::warn!(t, kind, "safety: {detail}");
            self.event(t, vehicle, "safety", format!("{kind}: {detail}"));
            self.breach = Some(Breach { t, kind, vehicle, detail: detail.clone() });
            self.team_hold(t, &format!("{kind}: {detail}"));
            return;
        }
        // A reset of a settled filter is a divergence; so is every further one soon after.
        let recent = self.divergences.last().is_some_and(|&d| t - d < DIVERGENCE_WINDOW);
        if fresh_resets && (was_settled || recent) {
            self.divergence_hold(t, health.resets);
        }
    }

    /// The estimator diverged (it was settled, and reset itself onto the quasi-static
    /// estimate): the LQR holds the formation where the reference is, flying on the
    /// re-anchored estimate, the mission paused.
    pub(super) fn divergence_hold(&mut self, t: f64, resets: usize) {
        let detail = format!("filter reset ({resets} so far): holding on the quasi-static estimate");
        tracing::warn!(t, "safety: {detail}");
        self.event(t, None, "safety", format!("divergence: {detail}"));
        self.breach = Some(Breach { t, kind: "divergence", vehicle: None, detail });
        self.estimate_since = t;
        self.divergences.retain(|&d| t - d < DIVERGENCE_WINDOW);
        self.divergences.push(t);
        if self.divergences.len() >= DIVERGENCE_LIMIT {
            self.team_hold(
                t,
                &format!("divergence: the filter diverged {DIVERGENCE_LIMIT} times within {DIVERGENCE_WINDOW} s"),
            );
            return;
        }
        // Hold where the reference is (a jump to the re-anchored estimate's x_0 would be a
        // step the LQR answers with a transient of its own).
        if !self.pause_active(t, Some("estimator diverged")) {
            self.freeze(t);
        }
    }
}
