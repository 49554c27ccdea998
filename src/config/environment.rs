//! `[wind]` and the environment keys of `[plant]`: the air and the hose's unmodelled physics
//! that the simulated plant has and the controller does not (all off by default).
//!
//! ```toml
//! [wind]
//! steady = [5.0, 0.0, 0.0]     # model frame (east, north, up) [m/s]
//! turbulence = 1.0             # Dryden σ_u [m/s] (MIL-F-8785C low altitude)
//! altitude = 5.0               # for the Dryden length scales [m], default 5
//! seed = 1                     # the turbulence's draw, default 1
//! [[wind.gusts]]               # ½(1 − cos) gusts of wind velocity
//! start = 4.0                  # [s]
//! duration = 2.0               # [s]
//! peak = [0.0, 3.0, 0.0]       # [m/s]
//! [plant]
//! hose_diameter = 0.038        # [m]; cross-flow drag C_d = hose_cd (default 1.2)
//! rotor_drag = 0.15            # per vehicle, in the rotor plane [N s/m]
//! body_drag_area = 0.02        # per vehicle, C_d A [m²]
//! air_density = 1.225          # [kg/m³]
//! bending_stiffness = 0.2      # per joint [N m]
//! bending_damping = 0.01       # per joint [N m s]
//! filling = { start = 2.0, duration = 10.0, wet_scale = 1.5 }
//! ```

use nalgebra::Vector3;

use super::schema::{PlantFile, WindFile};
use super::{ConfigError, invalid};
use crate::sim::{Aero, Bending, Environment, Filling, Turbulence, Wind, WindGust};

fn within(field: &str, v: Option<f64>, default: f64, range: (f64, f64)) -> Result<f64, ConfigError> {
    let v = v.unwrap_or(default);
    if v.is_finite() && v >= range.0 && v <= range.1 {
        Ok(v)
    } else {
        Err(invalid(field, v, format!("must be within [{}, {}]", range.0, range.1)))
    }
}

fn vector(field: &str, v: [f64; 3], max: f64) -> Result<Vector3<f64>, ConfigError> {
    let w = Vector3::from(v);
    if w.iter().all(|c| c.is_finite()) && w.norm() <= max {
        Ok(w)
    } else {
        Err(invalid(field, v, format!("must be finite, at most {max} m/s")))
    }
}

/// Validates `[wind]` and `[plant]`'s environment keys.
pub(super) fn build(wind: Option<&WindFile>, plant: &PlantFile) -> Result<Environment, ConfigError> {
    let d = Aero::default();
    let aero = Aero {
        air_density: within("plant.air_density", plant.air_density, d.air_density, (0.0, 2.0))?,
        hose_diameter: within("plant.hose_diameter", plant.hose_diameter, 0.0, (0.0, 0.5))?,
        hose_cd: within("plant.hose_cd", plant.hose_cd, d.hose_cd, (0.0, 5.0))?,
        rotor_drag: within("plant.rotor_drag", plant.rotor_drag, 0.0, (0.0, 10.0))?,
        body_drag_area: within("plant.body_drag_area", plant.body_drag_area, 0.0, (0.0, 2.0))?,
    };
    let stiffness = within("plant.bending_stiffness", plant.bending_stiffness, 0.0, (0.0, 100.0))?;
    let damping = within("plant.bending_damping", plant.bending_damping, 0.0, (0.0, 10.0))?;
    let bending = (stiffness > 0.0 || damping > 0.0).then_some(Bending { stiffness, damping });
    let filling = match plant.filling {
        Some(f) => Some(Filling {
            start: within("plant.filling.start", Some(f.start), 0.0, (0.0, 1e6))?,
            duration: within("plant.filling.duration", Some(f.duration), 0.0, (0.0, 1e6))?,
            wet_scale: within("plant.filling.wet_scale", Some(f.wet_scale), 1.0, (0.1, 10.0))?,
        }),
        None => None,
    };
    let wind = match wind {
        None => Wind::default(),
        Some(w) => {
            let steady = vector("wind.steady", w.steady.unwrap_or([0.0; 3]), 30.0)?;
            let sigma = within("wind.turbulence", w.turbulence, 0.0, (0.0, 10.0))?;
            let altitude = within("wind.altitude", w.altitude, 5.0, (0.0, 300.0))?;
            let turbulence = (sigma > 0.0).then(|| Turbulence::new(sigma, altitude, &steady, w.seed.unwrap_or(1)));
            let mut gusts = Vec::with_capacity(w.gusts.len());
            for (k, g) in w.gusts.iter().enumerate() {
                gusts.push(WindGust {
                    start: within(&format!("wind.gusts[{k}].start"), Some(g.start), 0.0, (0.0, 1e6))?,
                    duration: within(&format!("wind.gusts[{k}].duration"), Some(g.duration), 1.0, (0.05, 60.0))?,
                    peak: vector(&format!("wind.gusts[{k}].peak"), g.peak, 30.0)?,
                });
            }
            Wind { steady, turbulence, gusts }
        }
    };
    Ok(Environment { wind, aero, bending, filling })
}

#[cfg(test)]
mod tests {
    use crate::config::Scenario;

    const BASE: &str = include_str!("../../configs/scenarios/setpoint-2quad.toml");

    #[test]
    fn wind_and_plant_parse_and_bad_values_name_their_field() {
        let text = format!(
            "{BASE}\n[wind]\nsteady = [5.0, 0.0, 0.0]\nturbulence = 1.0\n[[wind.gusts]]\nstart = 1.0\nduration = 2.0\npeak = [0.0, 2.0, 0.0]\n"
        );
        let sc = Scenario::from_toml(&text).unwrap();
        assert_eq!(sc.environment.wind.steady.x, 5.0);
        assert!(sc.environment.wind.turbulence.is_some() && sc.environment.wind.gusts.len() == 1);
        assert!(Scenario::from_toml(BASE).unwrap().environment == crate::sim::Environment::default());
        for (extra, field, value) in [
            ("[wind]\nsteady = [50.0, 0.0, 0.0]\n", "wind.steady", "50"),
            ("[wind]\nturbulence = -1.0\n", "wind.turbulence", "-1"),
            (
                "[wind]\n[[wind.gusts]]\nstart = 1.0\nduration = 0.0\npeak = [1.0, 0.0, 0.0]\n",
                "wind.gusts[0].duration",
                "0",
            ),
            ("[plant]\nhose_diameter = 2.0\n", "plant.hose_diameter", "2"),
            ("[plant]\nfilling = { start = 1.0, duration = 5.0, wet_scale = 0.0 }\n", "plant.filling.wet_scale", "0"),
        ] {
            let e = Scenario::from_toml(&format!("{BASE}\n{extra}")).unwrap_err().to_string();
            assert!(e.contains(field) && e.contains(value), "{extra}: {e}");
        }
    }
}
