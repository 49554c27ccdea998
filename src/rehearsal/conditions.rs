//! The conditions of the day (a TOML file): each a fixed number or a distribution, drawn per
//! seed, and the thresholds a rehearsal's report is judged against. Every field is
//! optional; what is left out keeps the scenario's own value. Errors name the field and
//! the value.
//!
//! ```toml
//! [sensors]
//! noise_scale = { uniform = [0.5, 2.0] }   # × the scenario's [sensors] noise
//! latency = { uniform = [0.01, 0.05] }     # each way [s]
//! jitter = 0.005                            # extra latency, uniform in [0, jitter] [s]
//! loss = { uniform = [0.0, 0.1] }           # probability a message is lost
//! [plant]
//! hose_mass_scale = { normal = [1.0, 0.05] }  # mean, standard deviation
//! link_length_scale = 1.0
//! thrust_effectiveness = { uniform = [0.9, 1.0] }  # per vehicle, each drawn; or a list by vehicle
//! motor_lag = { uniform = [0.01, 0.02] }    # [s]
//! hose_diameter = 0.038                      # cross-flow drag of the hose [m] (hose_cd: 1.2)
//! rotor_drag = 0.15                          # per vehicle, rotor plane [N s/m]
//! body_drag_area = 0.02                      # per vehicle C_d A [m²]
//! bending_stiffness = 0.2                    # per joint [N m]; bending_damping [N m s]
//! filling = { tau = 2.0, duration = 10.0, wet_scale = 1.5 }  # water, from mission time tau
//! [wind]
//! speed = { uniform = [0.0, 8.0] }          # steady wind [m/s], all flight long
//! heading = 90.0                             # where it blows to, degrees from east towards north (default: uniform)
//! turbulence = 1.0                           # Dryden σ_u [m/s] about it; altitude = 5.0 [m]
//! [gusts]
//! count = 1                                  # gusts per flight, at uniform times in the mission
//! peak = { uniform = [0.0, 1.0] }           # horizontal, in a uniform direction [m/s²]
//! duration = { uniform = [1.0, 3.0] }       # [s]
//! tau = 4.0                                  # start in mission time [s] (default: uniform)
//! heading = 90.0                             # degrees from east towards north (default: uniform)
//! [thresholds]
//! min_completion = 0.95
//! max_p95_error = 0.10                      # p95 of the flights' worst true |x0 - x0d| [m]
//! max_worst_error = 0.30                    # [m]
//! ```

use serde::{Deserialize, Serialize};

use super::RehearsalError;
pub use super::dist::Dist;
use super::vehicles::draw_vehicles;
pub use super::vehicles::{AutopilotKind, DrawnVehicle, VehicleConditions};
use crate::math::rng::Rng;

/// One value for every vehicle (each drawn on its own), or one per vehicle.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(untagged)]
pub enum PerVehicle {
    /// Every vehicle draws from this.
    Each(Dist),
    /// Vehicle j draws from entry j (vehicles beyond the list: 1).
    List(Vec<Dist>),
}

/// `[sensors]`.
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SensorConditions {
    /// × the scenario's sensor noise.
    pub noise_scale: Option<Dist>,
    /// Latency each way \[s\].
    pub latency: Option<Dist>,
    /// Extra latency, uniform in \[0, jitter\] \[s\].
    pub jitter: Option<Dist>,
    /// Probability that a message is lost.
    pub loss: Option<Dist>,
}

/// `[plant]`: the real system against the configured one.
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PlantConditions {
    /// The hose's point masses × this.
    pub hose_mass_scale: Option<Dist>,
    /// The hose's link lengths × this.
    pub link_length_scale: Option<Dist>,
    /// Thrust produced per unit asked, per vehicle (each drawn), or a list by vehicle.
    pub thrust_effectiveness: Option<PerVehicle>,
    /// The motors' first-order time constant \[s\].
    pub motor_lag: Option<Dist>,
    /// Hose diameter for cross-flow drag \[m\].
    pub hose_diameter: Option<Dist>,
    /// The hose's drag coefficient.
    pub hose_cd: Option<Dist>,
    /// Rotor drag per vehicle \[N s/m\].
    pub rotor_drag: Option<Dist>,
    /// Body drag area per vehicle \[m²\].
    pub body_drag_area: Option<Dist>,
    /// Bending stiffness per joint \[N m\].
    pub bending_stiffness: Option<Dist>,
    /// Bending damping per joint \[N m s\].
    pub bending_damping: Option<Dist>,
    /// Water filling the hose during the mission.
    pub filling: Option<FillingConditions>,
}

/// `[plant].filling`: from dry (the configured hose) to `wet_scale` × its mass.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FillingConditions {
    /// Start, in mission time \[s\].
    pub tau: Dist,
    /// \[s\].
    pub duration: Dist,
    /// Full over dry mass.
    pub wet_scale: Dist,
}

/// `[wind]`: steady wind and Dryden turbulence, all flight long.
#[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct WindConditions {
    /// Steady speed \[m/s\].
    pub speed: Option<Dist>,
    /// Where it blows to, degrees from east towards north (default: uniform).
    pub heading: Option<Dist>,
    /// Dryden σ_u \[m/s\].
    pub turbulence: Option<Dist>,
    /// For the Dryden length scales \[m\].
    pub altitude: Option<Dist>,
}

/// `[gusts]`: ½(1 − cos) gusts on every point of hose and team.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct GustConditions {
    /// How many per flight (0..=16).
    pub count: usize,
    /// Peak horizontal acceleration \[m/s²\].
    pub peak: Dist,
    /// How long each lasts \[s\].
    pub duration: Dist,
    /// When each starts, in mission time \[s\] (default: uniform over the mission).
    pub tau: Option<Dist>,
    /// Where each blows to, in degrees from east towards north (default: uniform).
    pub heading: Option<Dist>,
}

/// `[thresholds]`: what a go needs.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Thresholds {
    /// Completed flights over all flights.
    pub min_completion: f64,
    /// p95 of the flights' worst true ‖x₀ − x₀d‖ \[m\].
    pub max_p95_error: f64,
    /// The worst flight's worst true ‖x₀ − x₀d‖ \[m\].
    pub max_worst_error: f64,
    /// p95 of the flights' worst distance of any hose point from its desired place \[m\].
    pub max_p95_point_error: f64,
    /// The lowest hose point of any flight above the ground, less the configured clearance
    /// \[m\] (0: the clearance kept).
    pub min_clearance_margin: f64,
}

impl Default for Thresholds {
    fn default() -> Self {
        Self {
            min_completion: 0.95,
            max_p95_error: 0.10,
            max_worst_error: 0.30,
            max_p95_point_error: 0.30,
            min_clearance_margin: 0.0,
        }
    }
}

/// The conditions file.
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Conditions {
    /// `[sensors]`.
    #[serde(default)]
    pub sensors: SensorConditions,
    /// `[plant]`.
    #[serde(default)]
    pub plant: PlantConditions,
    /// `[gusts]`.
    pub gusts: Option<GustConditions>,
    /// `[wind]`.
    pub wind: Option<WindConditions>,
    /// `[thresholds]`.
    #[serde(default)]
    pub thresholds: Thresholds,
    /// `[autopilot]`: every emulated vehicle's autopilot, parameters and airframe.
    pub autopilot: Option<VehicleConditions>,
    /// `[[vehicle]]`: vehicle j's, over `[autopilot]`.
    #[serde(default)]
    pub vehicle: Vec<VehicleConditions>,
}

/// Ranges each field's draws are kept within.
const NOISE: (f64, f64) = (0.0, 100.0);
const LATENCY: (f64, f64) = (0.0, 1.0);
const JITTER: (f64, f64) = (0.0, 0.5);
const LOSS: (f64, f64) = (0.0, 0.95);
const SCALE: (f64, f64) = (0.1, 10.0);
const EFFECTIVENESS: (f64, f64) = (0.1, 2.0);
const MOTOR_LAG: (f64, f64) = (0.0, 0.5);
const PEAK: (f64, f64) = (0.0, 50.0);
const DURATION: (f64, f64) = (0.05, 60.0);
const DIAMETER: (f64, f64) = (0.0, 0.5);
const CD: (f64, f64) = (0.0, 5.0);
const DRAG: (f64, f64) = (0.0, 10.0);
const AREA: (f64, f64) = (0.0, 2.0);
const STIFFNESS: (f64, f64) = (0.0, 100.0);
const BENDING_DAMPING: (f64, f64) = (0.0, 10.0);
const WET: (f64, f64) = (0.1, 10.0);
const WIND: (f64, f64) = (0.0, 30.0);
const TURBULENCE: (f64, f64) = (0.0, 10.0);
const ALTITUDE: (f64, f64) = (0.0, 300.0);
/// Gusts per flight at most.
pub const MAX_GUSTS: usize = 16;

/// One flight's conditions, as drawn.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Drawn {
    /// × the scenario's sensor noise.
    pub noise_scale: f64,
    /// Latency each way \[s\].
    pub latency: f64,
    /// Jitter \[s\].
    pub jitter: f64,
    /// Loss probability.
    pub loss: f64,
    /// × the hose's masses.
    pub hose_mass_scale: f64,
    /// × the link lengths.
    pub link_length_scale: f64,
    /// Per vehicle.
    pub thrust_effectiveness: Vec<f64>,
    /// Motor time constant \[s\].
    pub motor_lag: f64,
    /// Gusts: when in mission time (τ), how long, peak acceleration (model frame).
    pub gusts: Vec<DrawnGust>,
    /// The air and the hose's unmodelled physics (absent in records of older versions).
    #[serde(default)]
    pub environment: DrawnEnvironment,
    /// Per vehicle: its autopilot, parameters and airframe (empty: today's vehicles).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub vehicles: Vec<DrawnVehicle>,
}

/// Wind, drag, bending and filling as drawn (all zero: none).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct DrawnEnvironment {
    /// Steady wind (model frame) \[m/s\].
    pub wind: [f64; 3],
    /// Dryden σ_u \[m/s\].
    pub turbulence: f64,
    /// \[m\].
    pub altitude: f64,
    /// \[m\].
    pub hose_diameter: f64,
    /// Drag coefficient.
    pub hose_cd: f64,
    /// \[N s/m\].
    pub rotor_drag: f64,
    /// \[m²\].
    pub body_drag_area: f64,
    /// \[N m\].
    pub bending_stiffness: f64,
    /// \[N m s\].
    pub bending_damping: f64,
    /// Filling: (start in mission time, duration, wet scale).
    pub filling: Option<[f64; 3]>,
}

impl DrawnEnvironment {
    /// The plant's environment, the mission's clock starting at plant time `origin` (None:
    /// not yet; the filling waits for it) and the turbulence drawn from `seed`.
    pub fn environment(&self, origin: Option<f64>, seed: u64) -> crate::sim::Environment {
        use crate::sim::{Aero, Bending, Environment, Filling, Turbulence, Wind};
        let steady = nalgebra::Vector3::from(self.wind);
        let turbulence =
            (self.turbulence > 0.0).then(|| Turbulence::new(self.turbulence, self.altitude, &steady, seed));
        let bending = (self.bending_stiffness > 0.0 || self.bending_damping > 0.0)
            .then_some(Bending { stiffness: self.bending_stiffness, damping: self.bending_damping });
        let filling = match (self.filling, origin) {
            (Some([tau, duration, wet_scale]), Some(o)) => Some(Filling { start: o + tau, duration, wet_scale }),
            _ => None,
        };
        Environment {
            wind: Wind { steady, turbulence, gusts: Vec::new() },
            aero: Aero {
                air_density: Aero::default().air_density,
                hose_diameter: self.hose_diameter,
                hose_cd: self.hose_cd,
                rotor_drag: self.rotor_drag,
                body_drag_area: self.body_drag_area,
            },
            bending,
            filling,
        }
    }
}

/// A gust as drawn.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DrawnGust {
    /// Start, in mission time \[s\].
    pub tau: f64,
    /// \[s\].
    pub duration: f64,
    /// \[m/s²\].
    pub peak: [f64; 3],
}

impl Conditions {
    /// Parses and checks a conditions file's text.
    pub fn from_toml(text: &str) -> Result<Self, RehearsalError> {
        let c: Self = toml::from_str(text).map_err(|e| RehearsalError::Parse(format!("conditions: {e}")))?;
        c.check()?;
        Ok(c)
    }

    fn check(&self) -> Result<(), RehearsalError> {
        let s = &self.sensors;
        let w = self.wind.unwrap_or_default();
        let p = &self.plant;
        let fields = [
            ("sensors.noise_scale", s.noise_scale, NOISE),
            ("sensors.latency", s.latency, LATENCY),
            ("sensors.jitter", s.jitter, JITTER),
            ("sensors.loss", s.loss, LOSS),
            ("plant.hose_mass_scale", p.hose_mass_scale, SCALE),
            ("plant.link_length_scale", p.link_length_scale, SCALE),
            ("plant.motor_lag", p.motor_lag, MOTOR_LAG),
            ("plant.hose_diameter", p.hose_diameter, DIAMETER),
            ("plant.hose_cd", p.hose_cd, CD),
            ("plant.rotor_drag", p.rotor_drag, DRAG),
            ("plant.body_drag_area", p.body_drag_area, AREA),
            ("plant.bending_stiffness", p.bending_stiffness, STIFFNESS),
            ("plant.bending_damping", p.bending_damping, BENDING_DAMPING),
            ("plant.filling.tau", p.filling.map(|f| f.tau), (0.0, 3600.0)),
            ("plant.filling.duration", p.filling.map(|f| f.duration), (0.0, 3600.0)),
            ("plant.filling.wet_scale", p.filling.map(|f| f.wet_scale), WET),
            ("wind.speed", w.speed, WIND),
            ("wind.heading", w.heading, (-360.0, 360.0)),
            ("wind.turbulence", w.turbulence, TURBULENCE),
            ("wind.altitude", w.altitude, ALTITUDE),
        ];
        for (field, d, range) in fields {
            if let Some(d) = d {
                d.check(field, range)?;
            }
        }
        match &p.thrust_effectiveness {
            Some(PerVehicle::Each(d)) => d.check("plant.thrust_effectiveness", EFFECTIVENESS)?,
            Some(PerVehicle::List(l)) => {
                for (j, d) in l.iter().enumerate() {
                    d.check(&format!("plant.thrust_effectiveness[{j}]"), EFFECTIVENESS)?;
                }
            }
            None => {}
        }
        if let Some(a) = &self.autopilot {
            a.check("autopilot")?;
        }
        for (j, v) in self.vehicle.iter().enumerate() {
            v.check(&format!("vehicle[{j}]"))?;
        }
        if let Some(g) = &self.gusts {
            if g.count > MAX_GUSTS {
                return Err(RehearsalError::Conditions {
                    field: "gusts.count".into(),
                    value: g.count.to_string(),
                    reason: format!("at most {MAX_GUSTS}"),
                });
            }
            g.peak.check("gusts.peak", PEAK)?;
            g.duration.check("gusts.duration", DURATION)?;
            if let Some(t) = g.tau {
                t.check("gusts.tau", (0.0, 3600.0))?;
            }
            if let Some(h) = g.heading {
                h.check("gusts.heading", (-360.0, 360.0))?;
            }
        }
        let t = &self.thresholds;
        let ok = |v: f64| v.is_finite() && v >= 0.0;
        let checks = [
            ("thresholds.min_completion", t.min_completion, ok(t.min_completion) && t.min_completion <= 1.0),
            ("thresholds.max_p95_error", t.max_p95_error, ok(t.max_p95_error)),
            ("thresholds.max_worst_error", t.max_worst_error, ok(t.max_worst_error)),
            ("thresholds.max_p95_point_error", t.max_p95_point_error, ok(t.max_p95_point_error)),
            ("thresholds.min_clearance_margin", t.min_clearance_margin, t.min_clearance_margin.is_finite()),
        ];
        for (field, v, good) in checks {
            if !good {
                return Err(RehearsalError::Conditions {
                    field: field.into(),
                    value: v.to_string(),
                    reason: "must be finite (and a fraction within [0, 1] for min_completion, >= 0 for the errors)"
                        .into(),
                });
            }
        }
        Ok(())
    }

    /// The conditions of flight `seed` for `n_q` vehicles over a mission of `duration`
    /// (mission time); `base` is the scenario's own (latency, loss).
    pub fn draw(&self, seed: u64, n_q: usize, duration: f64, base: (f64, f64)) -> Drawn {
        let mut rng = Rng::new(seed ^ 0x5EED_C0DE_0000_0001);
        let mut pick = |d: Option<Dist>, default: f64, range: (f64, f64)| {
            d.unwrap_or(Dist::Fixed(default)).draw(&mut rng, (range.0.min(default), range.1.max(default)))
        };
        let (s, p) = (&self.sensors, &self.plant);
        let noise_scale = pick(s.noise_scale, 1.0, NOISE);
        let latency = pick(s.latency, base.0, LATENCY);
        let jitter = pick(s.jitter, 0.0, JITTER);
        let loss = pick(s.loss, base.1, LOSS);
        let hose_mass_scale = pick(p.hose_mass_scale, 1.0, SCALE);
        let link_length_scale = pick(p.link_length_scale, 1.0, SCALE);
        let thrust_effectiveness = (0..n_q)
            .map(|j| {
                let d = match &p.thrust_effectiveness {
                    Some(PerVehicle::Each(d)) => Some(*d),
                    Some(PerVehicle::List(l)) => l.get(j).copied(),
                    None => None,
                };
                pick(d, 1.0, EFFECTIVENESS)
            })
            .collect();
        let motor_lag = pick(p.motor_lag, crate::emulator::autopilot::DEFAULT_MOTOR_TAU, MOTOR_LAG);
        let gusts = self.gusts.as_ref().map_or_else(Vec::new, |g| {
            (0..g.count)
                .map(|_| {
                    let over_mission = Dist::Uniform { uniform: [0.0, duration.max(0.0)] };
                    let tau = pick(Some(g.tau.unwrap_or(over_mission)), 0.0, (0.0, f64::MAX));
                    let any_way = Dist::Uniform { uniform: [0.0, 360.0] };
                    let heading = pick(Some(g.heading.unwrap_or(any_way)), 0.0, (-360.0, 360.0)).to_radians();
                    let peak = pick(Some(g.peak), 0.0, PEAK);
                    let duration = pick(Some(g.duration), 1.0, DURATION);
                    DrawnGust { tau, duration, peak: [peak * heading.cos(), peak * heading.sin(), 0.0] }
                })
                .collect()
        });
        // Drawn after everything above, so older files draw the same as before.
        let wind = self.wind.unwrap_or_default();
        let speed = pick(wind.speed, 0.0, WIND);
        let heading = pick(Some(wind.heading.unwrap_or(Dist::Uniform { uniform: [0.0, 360.0] })), 0.0, (-360.0, 360.0))
            .to_radians();
        let filling = p.filling.map(|f| {
            [
                pick(Some(f.tau), 0.0, (0.0, 3600.0)),
                pick(Some(f.duration), 0.0, (0.0, 3600.0)),
                pick(Some(f.wet_scale), 1.0, WET),
            ]
        });
        let environment = DrawnEnvironment {
            wind: [speed * heading.cos(), speed * heading.sin(), 0.0],
            turbulence: pick(wind.turbulence, 0.0, TURBULENCE),
            altitude: pick(wind.altitude, 5.0, ALTITUDE),
            hose_diameter: pick(p.hose_diameter, 0.0, DIAMETER),
            hose_cd: pick(p.hose_cd, 1.2, CD),
            rotor_drag: pick(p.rotor_drag, 0.0, DRAG),
            body_drag_area: pick(p.body_drag_area, 0.0, AREA),
            bending_stiffness: pick(p.bending_stiffness, 0.0, STIFFNESS),
            bending_damping: pick(p.bending_damping, 0.0, BENDING_DAMPING),
            filling,
        };
        Drawn {
            noise_scale,
            latency,
            jitter,
            loss,
            hose_mass_scale,
            link_length_scale,
            thrust_effectiveness,
            motor_lag,
            gusts,
            environment,
            vehicles: draw_vehicles(self.autopilot.as_ref(), &self.vehicle, seed, n_q),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_parses_draws_within_its_bounds_and_the_same_seed_draws_the_same() {
        let c = Conditions::from_toml(
            "[sensors]\nnoise_scale = { uniform = [0.5, 2.0] }\nloss = 0.1\n[plant]\nhose_mass_scale = { normal = [1.0, 0.05] }\n\
             thrust_effectiveness = { uniform = [0.9, 1.0] }\n[gusts]\ncount = 2\npeak = { uniform = [0.0, 1.0] }\nduration = 2.0\n",
        )
        .unwrap();
        let mut scales = Vec::new();
        for seed in 0..200 {
            let d = c.draw(seed, 3, 20.0, (0.02, 0.0));
            assert!((0.5..=2.0).contains(&d.noise_scale) && d.loss == 0.1 && d.latency == 0.02, "{d:?}");
            assert!(
                d.thrust_effectiveness.len() == 3 && d.thrust_effectiveness.iter().all(|k| (0.9..=1.0).contains(k))
            );
            assert_eq!(d.gusts.len(), 2);
            for g in &d.gusts {
                let peak = (g.peak[0].powi(2) + g.peak[1].powi(2)).sqrt();
                assert!(peak <= 1.0 + 1e-12 && (0.0..=20.0).contains(&g.tau) && g.duration == 2.0, "{g:?}");
            }
            assert_eq!(d, c.draw(seed, 3, 20.0, (0.02, 0.0)), "seed {seed} draws the same twice");
            scales.push(d.hose_mass_scale);
        }
        let mean = scales.iter().sum::<f64>() / 200.0;
        let sd = (scales.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / 199.0).sqrt();
        assert!((mean - 1.0).abs() < 0.01 && (sd - 0.05).abs() < 0.01, "normal(1, 0.05): mean {mean}, sd {sd}");
        assert_ne!(c.draw(1, 3, 20.0, (0.02, 0.0)), c.draw(2, 3, 20.0, (0.02, 0.0)));
    }

    #[test]
    fn an_empty_file_keeps_the_scenario_and_bad_values_are_named() {
        let d = Conditions::from_toml("").unwrap().draw(7, 2, 10.0, (0.03, 0.05));
        assert_eq!((d.noise_scale, d.latency, d.loss, d.hose_mass_scale, d.jitter), (1.0, 0.03, 0.05, 1.0, 0.0));
        assert!(d.gusts.is_empty() && d.thrust_effectiveness == vec![1.0, 1.0]);
        for (text, field, value) in [
            ("[sensors]\nloss = 1.5\n", "sensors.loss", "1.5"),
            ("[plant]\nmotor_lag = { uniform = [0.03, 0.01] }\n", "plant.motor_lag", "uniform [0.03, 0.01]"),
            ("[plant]\nhose_mass_scale = { normal = [1.0, -1.0] }\n", "plant.hose_mass_scale", "normal [1, -1]"),
            ("[gusts]\ncount = 99\npeak = 1.0\nduration = 1.0\n", "gusts.count", "99"),
            ("[thresholds]\nmin_completion = 2.0\n", "thresholds.min_completion", "2"),
            ("[wind]\nspeed = 50.0\n", "wind.speed", "50"),
            ("[plant]\nfilling = { tau = 1.0, duration = 5.0, wet_scale = 0.0 }\n", "plant.filling.wet_scale", "0"),
            ("[plant]\nthrust_effectiveness = [1.0, 5.0]\n", "plant.thrust_effectiveness[1]", "5"),
        ] {
            let e = Conditions::from_toml(text).unwrap_err().to_string();
            assert!(e.contains(field) && e.contains(value), "{text}: {e}");
        }
        // One vehicle weaker, a gust north at a set time.
        let c = Conditions::from_toml(
            "[plant]\nthrust_effectiveness = [1.0, 0.8]\n[gusts]\ncount = 1\npeak = 2.0\nduration = 2.0\ntau = 4.0\nheading = 90.0\n",
        )
        .unwrap();
        let d = c.draw(3, 3, 14.0, (0.02, 0.0));
        assert_eq!(d.thrust_effectiveness, vec![1.0, 0.8, 1.0]);
        let g = d.gusts[0];
        assert!(g.tau == 4.0 && g.peak[0].abs() < 1e-12 && (g.peak[1] - 2.0).abs() < 1e-12, "{g:?}");
        let e = Conditions::from_toml("[sensors]\nnoise = 2.0\n").unwrap_err().to_string();
        assert!(e.contains("noise"), "an unknown key is named: {e}");
    }
}
