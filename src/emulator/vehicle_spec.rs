//! What one emulated vehicle is: which autopilot it runs, its parameters and its airframe.
//! A rehearsal's conditions draw one per vehicle and flight; a service configuration gives
//! them fixed (`[[fleet.vehicle]]`). Both fit the fleet out here.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::Fleet;
use super::onboard::Loops;
use crate::link::profile::Profile;
use crate::model::SystemParams;

/// Which onboard loops and protocol an emulated vehicle runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum AutopilotKind {
    /// The geometric attitude loop the service was designed against, speaking the
    /// service's protocol profile.
    #[default]
    Geometric,
    /// PX4's protocol and its own attitude and rate loops.
    Px4,
    /// ArduPilot Copter's protocol and its own loops (GUID_OPTIONS = 8 and FS_GCS_ENABLE =
    /// 5 set unless its parameters say otherwise).
    ArduPilot,
}

impl AutopilotKind {
    /// The protocol profile it speaks (`service`: the service's, for the geometric kind).
    pub fn profile(self, service: Profile) -> Profile {
        match self {
            Self::Geometric => service,
            Self::Px4 => Profile::Px4,
            Self::ArduPilot => Profile::ArduPilot,
        }
    }

    /// The loops it flies.
    pub fn loops(self) -> Loops {
        if self == Self::Geometric { Loops::Geometric } else { Loops::Native }
    }
}

/// One emulated vehicle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleSpec {
    /// Its autopilot.
    pub kind: AutopilotKind,
    /// Parameters set after its defaults.
    pub params: BTreeMap<String, f64>,
    /// Real mass \[kg\] (None: the scenario's).
    pub mass: Option<f64>,
    /// Real diag(J) \[kg m²\] (None: the scenario's).
    pub inertia: Option<[f64; 3]>,
    /// Centre to rotor \[m\].
    pub arm_length: f64,
    /// Thrust of all four rotors at full command \[N\] (None: the scenario's factor × mass
    /// × g).
    pub max_thrust: Option<f64>,
    /// The motors' curve, THR_MDL_FAC's form (None: the one the autopilot's thrust model
    /// assumes, so that thrust is linear in the command, as on a vehicle set up for its
    /// motors).
    pub thrust_curve: Option<f64>,
}

impl Default for VehicleSpec {
    fn default() -> Self {
        Self {
            kind: AutopilotKind::default(),
            params: BTreeMap::new(),
            mass: None,
            inertia: None,
            arm_length: super::autopilot::DEFAULT_ARM_LENGTH,
            max_thrust: None,
            thrust_curve: None,
        }
    }
}

/// The ranges a spec's numbers must lie in: mass \[kg\], arm length \[m\], max thrust
/// \[N\], thrust curve, a parameter's value.
pub const MASS: (f64, f64) = (0.05, 50.0);
/// See [`MASS`].
pub const ARM: (f64, f64) = (0.02, 2.0);
/// See [`MASS`].
pub const THRUST: (f64, f64) = (0.1, 2000.0);
/// See [`MASS`].
pub const CURVE: (f64, f64) = (0.0, 1.0);
/// See [`MASS`].
pub const PARAM: (f64, f64) = (-1e7, 1e7);

impl VehicleSpec {
    /// Checks the spec, its fields named under `at` (e.g. `fleet.vehicle[1]`): Err(field,
    /// value, reason).
    pub fn check(&self, at: &str) -> Result<(), (String, String, String)> {
        let bad = |name: &str, value: String, reason: String| Err((format!("{at}.{name}"), value, reason));
        let fields = [
            ("mass", self.mass, MASS),
            ("arm_length", Some(self.arm_length), ARM),
            ("max_thrust", self.max_thrust, THRUST),
            ("thrust_curve", self.thrust_curve, CURVE),
        ];
        for (name, v, (lo, hi)) in fields {
            if let Some(v) = v.filter(|v| !(v.is_finite() && (lo..=hi).contains(v))) {
                return bad(name, v.to_string(), format!("must be within {lo}..={hi}"));
            }
        }
        if let Some(j) = self.inertia.filter(|j| !j.iter().all(|v| v.is_finite() && *v > 0.0)) {
            return bad("inertia", format!("{j:?}"), "three positive moments [kg m²]".into());
        }
        let profile = self.kind.profile(Profile::Px4);
        let known = super::params::ParamTable::defaults(profile, 1);
        for (name, v) in &self.params {
            if known.get(name).is_none() {
                return bad(&format!("params.{name}"), v.to_string(), format!("not a parameter of {profile:?}"));
            }
            if !(v.is_finite() && (PARAM.0..=PARAM.1).contains(v)) {
                return bad(&format!("params.{name}"), v.to_string(), "must be finite".into());
            }
        }
        Ok(())
    }
}

/// `plant` with each vehicle's real mass and inertia where `specs` gives them (vehicles
/// beyond the list, or a mass the model refuses, keep the plant's).
pub fn plant_with(plant: &SystemParams, specs: &[VehicleSpec]) -> SystemParams {
    let mut plant = plant.clone();
    for (j, v) in specs.iter().enumerate() {
        let Some(q) = plant.quads().get(j) else { break };
        let inertia = v.inertia.map_or(q.J, |d| nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::from(d)));
        if let Ok(p) = plant.with_quadrotor(j, v.mass.unwrap_or(q.mass), inertia) {
            plant = p;
        }
    }
    plant
}

impl Fleet {
    /// Fits vehicle j out as `specs[j]` says (autopilot, parameters, airframe) on `plant`
    /// (see [`plant_with`]), over the service's parameters `service_params`, its motors
    /// lagging `motor_tau` \[s\]; an ArduPilot is set up as the service asks (GUID_OPTIONS =
    /// 8, the GCS failsafe landing) unless its own parameters say otherwise. Returns each
    /// vehicle's protocol profile (`service`'s where none is given).
    pub fn fit_out(
        &mut self,
        plant: &SystemParams,
        specs: &[VehicleSpec],
        service: Profile,
        service_params: &BTreeMap<String, f64>,
        motor_tau: f64,
    ) -> Vec<Profile> {
        let mut profiles = vec![service; plant.n_q()];
        for (j, v) in specs.iter().enumerate() {
            let Some(q) = plant.quads().get(j) else { break };
            let profile = v.kind.profile(service);
            let max_thrust = v.max_thrust.unwrap_or(crate::control::DEFAULT_THRUST_FACTOR * q.mass * plant.g());
            let mut params = service_params.clone();
            if profile == Profile::ArduPilot {
                params.entry("GUID_OPTIONS".into()).or_insert(8.0);
                params.entry("FS_GCS_ENABLE".into()).or_insert(5.0);
            }
            params.extend(v.params.iter().map(|(k, x)| (k.clone(), *x)));
            let thrust_curve =
                v.thrust_curve.unwrap_or_else(|| super::onboard::thrust_model(profile, |k| params.get(k).copied()));
            let airframe = super::Airframe {
                arm_length: v.arm_length,
                thrust_curve,
                motor_tau,
                ..super::Airframe::new(q.mass, q.J, max_thrust)
            };
            self.set_vehicle(j, profile, v.kind.loops(), airframe, &params);
            profiles[j] = profile;
        }
        profiles
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_spec_sets_the_plant_s_vehicle_and_the_fleet_s_autopilot() {
        let (p, x, _) = crate::bench::two_quad_system(4, 0.6, 0.05);
        let specs = [
            VehicleSpec::default(),
            VehicleSpec {
                kind: AutopilotKind::ArduPilot,
                mass: Some(1.5),
                inertia: Some([0.015, 0.015, 0.026]),
                ..VehicleSpec::default()
            },
        ];
        let plant = plant_with(&p, &specs);
        assert_eq!(plant.quads()[0].mass, p.quads()[0].mass, "vehicle 0 keeps the scenario's");
        assert_eq!((plant.quads()[1].mass, plant.quads()[1].J[(2, 2)]), (1.5, 0.026));
        let mut fleet = Fleet::new(&plant, x, 1, 2.0);
        let profiles = fleet.fit_out(&plant, &specs, Profile::Px4, &BTreeMap::new(), 0.015);
        assert_eq!(profiles, vec![Profile::Px4, Profile::ArduPilot]);
        assert_eq!(fleet.autopilots()[1].params().get("GUID_OPTIONS"), Some(8.0), "set up as the service asks");
    }

    #[test]
    fn a_bad_spec_is_named_by_field_and_value() {
        let ok = VehicleSpec { kind: AutopilotKind::Px4, ..VehicleSpec::default() };
        assert_eq!(ok.check("v"), Ok(()));
        let mass = VehicleSpec { mass: Some(-1.0), ..ok.clone() };
        assert_eq!(mass.check("v").unwrap_err().0, "v.mass");
        let j = VehicleSpec { inertia: Some([0.01, 0.0, 0.02]), ..ok.clone() };
        assert_eq!(j.check("v").unwrap_err().0, "v.inertia");
        let mut p = ok.clone();
        p.params.insert("ATC_RAT_RLL_P".into(), 0.1);
        let e = p.check("v").unwrap_err();
        assert_eq!((e.0.as_str(), e.1.as_str()), ("v.params.ATC_RAT_RLL_P", "0.1"), "{e:?}");
        p.kind = AutopilotKind::ArduPilot;
        assert_eq!(p.check("v"), Ok(()), "an ArduPilot parameter of an ArduPilot");
    }
}
