//! The team's safety envelope: what missions are validated against before they start and
//! what the monitor watches while flying. Model frame (ENU, z up), SI units.

use serde::{Deserialize, Serialize};

/// The limits (the service file's `[safety]` section; every field has a default).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Limits {
    /// Geofence: lowest corner of the box every hose point and vehicle stays in \[m\].
    pub geofence_min: [f64; 3],
    /// Geofence: highest corner \[m\].
    pub geofence_max: [f64; 3],
    /// The ground's height \[m\].
    pub ground: f64,
    /// In flight (between take-off and landing) the hose's lowest point stays this far
    /// above the ground \[m\].
    pub ground_clearance: f64,
    /// Largest tilt of any vehicle (angle of its thrust axis from vertical) \[deg\].
    pub max_tilt_deg: f64,
    /// Smallest distance between two vehicles \[m\].
    pub min_separation: f64,
    /// Thrust headroom kept: commanded thrust stays below (1 − this) × the vehicle's maximum.
    pub thrust_margin: f64,
    /// A vehicle's flight time on a full battery \[s\].
    pub endurance: f64,
    /// Battery fraction to land with.
    pub battery_reserve: f64,
    /// After a link loss the team holds; it lands if the link is not back within this \[s\].
    pub land_after_link_loss: f64,
    /// While flying, an estimate this far outside the geofence, or tilted this much beyond
    /// the limit, ends the mission in a team hold (a margin for estimate noise) \[m, deg\].
    pub monitor_slack: [f64; 2],
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            geofence_min: [-10.0, -10.0, 0.0],
            geofence_max: [10.0, 10.0, 8.0],
            ground: 0.0,
            ground_clearance: 0.2,
            max_tilt_deg: 35.0,
            min_separation: 0.3,
            thrust_margin: 0.1,
            endurance: 900.0,
            battery_reserve: 0.2,
            land_after_link_loss: 5.0,
            monitor_slack: [0.5, 10.0],
        }
    }
}

impl Limits {
    /// The defaults without a site: a geofence of ±1 km and the ground 1 km down (a run from
    /// flags only, where the scenario's frame says nothing of the ground).
    pub fn unbounded() -> Self {
        Self { geofence_min: [-1e3; 3], geofence_max: [1e3; 3], ground: -1e3, min_separation: 0.1, ..Self::default() }
    }

    /// Whether the limits themselves make sense; the error names the field and its value.
    pub fn check(&self) -> Result<(), (String, String, &'static str)> {
        let bad = |f: &str, v: String, why| Err((format!("safety.{f}"), v, why));
        for k in 0..3 {
            let (lo, hi) = (self.geofence_min[k], self.geofence_max[k]);
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return bad(
                    "geofence_min",
                    format!("{:?} .. {:?}", self.geofence_min, self.geofence_max),
                    "each min must be finite and below its max",
                );
            }
        }
        let positive = [
            ("ground_clearance", self.ground_clearance, true),
            ("max_tilt_deg", self.max_tilt_deg, self.max_tilt_deg < 90.0),
            ("min_separation", self.min_separation, true),
            ("endurance", self.endurance, true),
            ("land_after_link_loss", self.land_after_link_loss, true),
        ];
        for (f, v, extra) in positive {
            if !(v.is_finite() && v >= 0.0 && extra) {
                return bad(f, v.to_string(), "must be finite, >= 0 (tilt below 90)");
            }
        }
        for (f, v) in [("thrust_margin", self.thrust_margin), ("battery_reserve", self.battery_reserve)] {
            if !(v.is_finite() && (0.0..1.0).contains(&v)) {
                return bad(f, v.to_string(), "must be within [0, 1)");
            }
        }
        if !self.ground.is_finite() || self.monitor_slack.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
            return bad(
                "ground",
                format!("{} / slack {:?}", self.ground, self.monitor_slack),
                "must be finite (slack >= 0)",
            );
        }
        Ok(())
    }

    /// Whether point `x` is inside the geofence, widened by `slack` \[m\].
    pub fn inside(&self, x: &nalgebra::Vector3<f64>, slack: f64) -> bool {
        (0..3).all(|k| x[k] >= self.geofence_min[k] - slack && x[k] <= self.geofence_max[k] + slack)
    }
}
