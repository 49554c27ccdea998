//! The conditions file's vehicles: which autopilot each emulated vehicle runs, its
//! parameters and its airframe. `[autopilot]` sets every vehicle, and `[[vehicle]]` entry j
//! overrides it for vehicle j (in the scenario's order). Each field is optional; numbers
//! may be distributions.
//!
//! ```toml
//! [autopilot]
//! kind = "px4"                        # "geometric" (today's loop), "px4" or "ardupilot"
//! params = { MC_ROLL_P = 6.5 }        # set after the defaults (names checked per kind)
//! inertia = [0.01, 0.01, 0.018]       # diag(J) [kg m²] of the real vehicle
//! arm_length = 0.225                  # [m]
//! thrust_curve = 0.5                  # the motors' curve, THR_MDL_FAC's form (default: the
//!                                     # autopilot's own model, THR_MDL_FAC or MOT_THST_EXPO)
//! [[vehicle]]                         # vehicle 0: as [autopilot]
//! [[vehicle]]                         # vehicle 1: an ArduPilot 1.5 kg
//! kind = "ardupilot"
//! mass = 1.5
//! ```
//!
//! The geometric kind speaks the service's protocol profile. A vehicle's mass is the real
//! one; the service's model keeps the scenario's. Max thrust, unless given, stays the
//! scenario's factor × the real mass × g.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::RehearsalError;
use super::dist::Dist;
use crate::emulator::params::ParamTable;
pub use crate::emulator::vehicle_spec::{AutopilotKind, VehicleSpec};
use crate::link::profile::Profile;
use crate::math::rng::Rng;

/// One vehicle's entry (or `[autopilot]`, every vehicle's).
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleConditions {
    /// Its autopilot.
    pub kind: Option<AutopilotKind>,
    /// Parameters set after its defaults.
    #[serde(default)]
    pub params: BTreeMap<String, Dist>,
    /// Real mass \[kg\].
    pub mass: Option<Dist>,
    /// Real diag(J) \[kg m²\].
    pub inertia: Option<[f64; 3]>,
    /// Centre to rotor \[m\].
    pub arm_length: Option<Dist>,
    /// Thrust of all four rotors at full command \[N\].
    pub max_thrust: Option<Dist>,
    /// The motors' thrust curve (0 linear, 1 quadratic).
    pub thrust_curve: Option<Dist>,
}

/// One vehicle as drawn.
pub type DrawnVehicle = VehicleSpec;

use crate::emulator::vehicle_spec::{ARM, CURVE, MASS, PARAM, THRUST};

fn bad(field: String, value: String, reason: &str) -> RehearsalError {
    RehearsalError::Conditions { field, value, reason: reason.into() }
}

impl VehicleConditions {
    /// Checks the entry, its fields named under `at` (e.g. `vehicle[1]`).
    pub fn check(&self, at: &str) -> Result<(), RehearsalError> {
        let fields = [
            ("mass", self.mass, MASS),
            ("arm_length", self.arm_length, ARM),
            ("max_thrust", self.max_thrust, THRUST),
            ("thrust_curve", self.thrust_curve, CURVE),
        ];
        for (name, d, range) in fields {
            if let Some(d) = d {
                d.check(&format!("{at}.{name}"), range)?;
            }
        }
        if let Some(j) = self.inertia {
            if !j.iter().all(|v| v.is_finite() && *v > 0.0) {
                return Err(bad(format!("{at}.inertia"), format!("{j:?}"), "three positive moments [kg m²]"));
            }
        }
        // Names: those of its kind's table; of either when the kind is left to the service.
        let tables: Vec<ParamTable> = match self.kind {
            Some(AutopilotKind::Px4) => vec![ParamTable::defaults(Profile::Px4, 1)],
            Some(AutopilotKind::ArduPilot) => vec![ParamTable::defaults(Profile::ArduPilot, 1)],
            _ => vec![ParamTable::defaults(Profile::Px4, 1), ParamTable::defaults(Profile::ArduPilot, 1)],
        };
        for (name, d) in &self.params {
            if !tables.iter().any(|t| t.get(name).is_some()) {
                return Err(bad(format!("{at}.params.{name}"), name.clone(), "not a parameter of this autopilot"));
            }
            d.check(&format!("{at}.params.{name}"), PARAM)?;
        }
        Ok(())
    }

    /// This entry over `base` (`[autopilot]`): its fields where set, else the base's;
    /// parameters merged, this entry's winning.
    pub fn over(&self, base: &VehicleConditions) -> VehicleConditions {
        let mut params = base.params.clone();
        params.extend(self.params.iter().map(|(k, v)| (k.clone(), *v)));
        VehicleConditions {
            kind: self.kind.or(base.kind),
            params,
            mass: self.mass.or(base.mass),
            inertia: self.inertia.or(base.inertia),
            arm_length: self.arm_length.or(base.arm_length),
            max_thrust: self.max_thrust.or(base.max_thrust),
            thrust_curve: self.thrust_curve.or(base.thrust_curve),
        }
    }

    /// A draw of this entry.
    pub fn draw(&self, rng: &mut Rng) -> DrawnVehicle {
        let mut pick = |d: Option<Dist>, range: (f64, f64)| d.map(|d| d.draw(rng, range));
        let mass = pick(self.mass, MASS);
        let arm_length = pick(self.arm_length, ARM).unwrap_or(crate::emulator::autopilot::DEFAULT_ARM_LENGTH);
        let max_thrust = pick(self.max_thrust, THRUST);
        let thrust_curve = pick(self.thrust_curve, CURVE);
        let params = self.params.iter().map(|(k, d)| (k.clone(), d.draw(rng, PARAM))).collect();
        DrawnVehicle {
            kind: self.kind.unwrap_or_default(),
            params,
            mass,
            inertia: self.inertia,
            arm_length,
            max_thrust,
            thrust_curve,
        }
    }
}

/// Vehicle j's conditions from `[autopilot]` and `[[vehicle]]`, drawn with a stream of
/// their own (so files without vehicles draw every other field as before).
pub fn draw_vehicles(
    every: Option<&VehicleConditions>,
    each: &[VehicleConditions],
    seed: u64,
    n_q: usize,
) -> Vec<DrawnVehicle> {
    if every.is_none() && each.is_empty() {
        return Vec::new();
    }
    let mut rng = Rng::new(seed ^ 0xA070_9170_7000_0019);
    let base = every.cloned().unwrap_or_default();
    (0..n_q).map(|j| each.get(j).map_or_else(|| base.clone(), |v| v.over(&base)).draw(&mut rng)).collect()
}
