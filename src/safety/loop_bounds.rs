//! What a team can fly: the bounds an identified vehicle's attitude loop, and the cascade
//! designed on it, must keep before a mission starts (issue 19; the identification is
//! `service::identification`, the margins `control::margins`). Pure.

use crate::control::margins::ChannelMargin;
use crate::estimate::identify::VehicleFit;

/// What a team can fly: the bounds an identified loop must keep.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize, utoipa::ToSchema)]
#[serde(default, deny_unknown_fields)]
pub struct LoopBounds {
    /// Longest time to 63 % of a tilt step (delay + time constant) \[s\].
    pub max_lag: f64,
    /// Steady gain within [1 − this, 1 + this].
    pub max_gain_error: f64,
    /// Largest relative misfit of the first order plus dead time.
    pub max_misfit: f64,
    /// Smallest delay margin of any vehicle channel of the cascade designed on the fits
    /// (the coarse gain's and the highest fine gain's) \[s\].
    pub min_delay_margin: f64,
    /// Smallest gain margin of any channel.
    pub min_gain_margin: f64,
}

impl Default for LoopBounds {
    /// 0.4 s (five times the geometric loop's 0.08 s; the cascade's margins are what decide
    /// within it), a gain within 25 %, a misfit of at most 0.8 (the model explains the
    /// response; with the default sensors' noise a good fit reads about 0.5). Margins of at
    /// least 50 ms of extra delay and a gain factor of 1.5 on every channel, on the damped
    /// hose: the identified teams of docs/autopilot-profiles.md have 114–124 ms and 2.6 at
    /// their worst (the highest fine gain), so the floor refuses a vehicle with half their room.
    fn default() -> Self {
        Self { max_lag: 0.4, max_gain_error: 0.25, max_misfit: 0.8, min_delay_margin: 0.05, min_gain_margin: 1.5 }
    }
}

impl LoopBounds {
    /// The first bound that is not a bound: (field, value, why).
    pub fn check(&self) -> Result<(), (String, String, &'static str)> {
        let fields = [
            ("max_lag", self.max_lag),
            ("max_gain_error", self.max_gain_error),
            ("max_misfit", self.max_misfit),
            ("min_delay_margin", self.min_delay_margin),
            ("min_gain_margin", self.min_gain_margin),
        ];
        match fields.iter().find(|(_, v)| !(v.is_finite() && *v >= 0.0)) {
            Some((name, v)) => {
                Err((format!("control.identify_bounds.{name}"), v.to_string(), "must be finite and >= 0"))
            }
            None => Ok(()),
        }
    }

    /// Why `fit` cannot be flown, if it cannot.
    pub fn refuse(&self, fit: &VehicleFit) -> Option<String> {
        for (axis, f) in [("x", &fit.x), ("y", &fit.y)] {
            if !f.t63().is_finite() || f.t63() > self.max_lag {
                return Some(format!(
                    "tilt {axis}: delay {:.0} ms + time constant {:.0} ms = {:.0} ms > {:.0} ms",
                    f.delay * 1e3,
                    f.tau * 1e3,
                    f.t63() * 1e3,
                    self.max_lag * 1e3
                ));
            }
            if f.gain.is_nan() || (f.gain - 1.0).abs() > self.max_gain_error {
                return Some(format!("tilt {axis}: gain {:.2}, not within 1 ± {}", f.gain, self.max_gain_error));
            }
            if f.misfit.is_nan() || f.misfit > self.max_misfit {
                return Some(format!(
                    "tilt {axis}: misfit {:.2} > {} (not a first order with delay)",
                    f.misfit, self.max_misfit
                ));
            }
        }
        None
    }

    /// The margins of the designed cascade below these bounds, if any: the first such, for
    /// people.
    pub fn refuse_margins(&self, margins: &[ChannelMargin]) -> Option<String> {
        let axis = ["x", "y", "z"];
        margins.iter().find_map(|m| {
            if m.delay_margin.is_nan() || m.delay_margin < self.min_delay_margin {
                Some(format!(
                    "vehicle {} channel {}: delay margin {:.0} ms < {:.0} ms (phase margin {:.0}° at {:.1} rad/s)",
                    m.vehicle,
                    axis[m.axis.min(2)],
                    m.delay_margin * 1e3,
                    self.min_delay_margin * 1e3,
                    m.phase_margin,
                    m.crossover
                ))
            } else if m.gain_margin.is_nan() || m.gain_margin < self.min_gain_margin {
                Some(format!(
                    "vehicle {} channel {}: gain margin {:.2} < {}",
                    m.vehicle,
                    axis[m.axis.min(2)],
                    m.gain_margin,
                    self.min_gain_margin
                ))
            } else {
                None
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn channel(vehicle: usize, axis: usize, delay_margin: f64, gain_margin: f64) -> ChannelMargin {
        ChannelMargin { vehicle, axis, phase_margin: 40.0, crossover: 5.0, delay_margin, gain_margin }
    }

    #[test]
    fn margins_below_the_floor_are_refused_with_the_channel() {
        let b = LoopBounds::default();
        let ok = [channel(0, 0, f64::INFINITY, 3.9), channel(1, 2, 0.114, 2.6)];
        assert_eq!(b.refuse_margins(&ok), None, "the identified teams' worst channels pass");
        let late = b.refuse_margins(&[channel(0, 0, 0.2, 3.0), channel(1, 1, 0.03, 3.0)]).unwrap();
        assert!(late.contains("vehicle 1 channel y: delay margin 30 ms < 50 ms"), "{late}");
        let weak = b.refuse_margins(&[channel(0, 2, 0.2, 1.2)]).unwrap();
        assert!(weak.contains("vehicle 0 channel z: gain margin 1.20 < 1.5"), "{weak}");
        assert!(b.refuse_margins(&[channel(0, 0, f64::NAN, 3.0)]).is_some(), "NaN is no margin");
    }
}
