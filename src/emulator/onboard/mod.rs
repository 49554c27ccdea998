//! The onboard loops an emulated vehicle flies with, from attitude setpoint to motor thrust.
//!
//! - **Geometric** (the default, and every vehicle before issue 19): Lee's geometric
//!   attitude controller at 20 rad/s ([`crate::estimate::AttitudeServo`]), with one
//!   first-order lag on thrust and moment. This is the loop the service's cascade was
//!   designed against.
//! - **Native**: the loops of the autopilot the vehicle speaks for, from its published
//!   structure and default parameters. [`px4`] is the quaternion P loop and rate PID.
//!   [`ardupilot`] is input shaping, angle P and rate PID. Both drive the X quadrotor's
//!   mixer and motors ([`rotors`]): desaturation, the thrust curve and each motor's lag. The
//!   loops read their gains from the vehicle's parameter table, so a PARAM_SET retunes them.
#![allow(non_snake_case)]

pub mod ardupilot;
pub mod px4;
pub mod response;
pub mod rotors;

use nalgebra::{Matrix3, Vector3};

pub use ardupilot::ArduLoops;
pub use px4::Px4Loops;
pub use rotors::{RotorSpec, Rotors};

use super::params::ParamTable;
use crate::link::profile::Profile;

/// Which onboard loops a vehicle flies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Loops {
    /// Lee's geometric controller (the service's own model of a vehicle).
    #[default]
    Geometric,
    /// The autopilot's own loops (PX4's or ArduPilot's, by the vehicle's protocol profile).
    Native,
}

/// First-order low pass at `hz` over `dt` (`hz` ≤ 0: none).
pub fn lowpass(state: Vector3<f64>, input: Vector3<f64>, hz: f64, dt: f64) -> Vector3<f64> {
    if hz <= 0.0 || dt <= 0.0 {
        return input;
    }
    let rc = 1.0 / (2.0 * std::f64::consts::PI * hz);
    state + (input - state) * (dt / (dt + rc))
}

/// `profile`'s model of its motors' thrust curve, read by `get` (PX4 THR_MDL_FAC, default
/// 0; ArduPilot MOT_THST_EXPO, default 0.65), within [0, 1].
pub fn thrust_model(profile: Profile, get: impl Fn(&str) -> Option<f64>) -> f64 {
    let (name, default) = match profile {
        Profile::Px4 => ("THR_MDL_FAC", 0.0),
        Profile::ArduPilot => ("MOT_THST_EXPO", 0.65),
    };
    get(name).unwrap_or(default).clamp(0.0, 1.0)
}

/// What the loops are asked to track.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Goal {
    /// An attitude (body → world).
    Attitude(Matrix3<f64>),
    /// Body rates (FLU) \[rad/s\].
    Rates(Vector3<f64>),
}

/// An autopilot's attitude and rate loops.
#[derive(Debug, Clone, PartialEq)]
pub enum Law {
    /// PX4's.
    Px4(Px4Loops),
    /// ArduPilot Copter's.
    ArduCopter(ArduLoops),
}

/// A vehicle's native loops with its rotors.
#[derive(Debug, Clone, PartialEq)]
pub struct NativeLoops {
    law: Law,
    rotors: Rotors,
}

impl NativeLoops {
    /// `profile`'s loops, tuned by `params`, driving rotors of `spec`.
    pub fn new(profile: Profile, params: &ParamTable, spec: RotorSpec) -> Self {
        let law = match profile {
            Profile::Px4 => Law::Px4(Px4Loops::new(params)),
            Profile::ArduPilot => Law::ArduCopter(ArduLoops::new(params)),
        };
        Self { law, rotors: Rotors::new(spec) }
    }

    /// The loops.
    pub fn law(&self) -> &Law {
        &self.law
    }

    /// The rotors.
    pub fn rotors(&self) -> &Rotors {
        &self.rotors
    }

    /// Changes the motors' time constant \[s\].
    pub fn set_motor_tau(&mut self, tau: f64) {
        self.rotors.set_tau(tau);
    }

    /// Motors stopped (disarmed).
    pub fn stop(&mut self) {
        self.rotors.stop();
    }

    /// Whether the mixer gave up roll, pitch or the collective at the last step.
    pub fn saturated(&self) -> bool {
        self.rotors.saturated()
    }

    /// The autopilot's model of its motors' thrust curve (PX4 THR_MDL_FAC, ArduPilot
    /// MOT_THST_EXPO).
    pub fn thrust_model(&self, params: &ParamTable) -> f64 {
        let profile = match self.law {
            Law::Px4(_) => Profile::Px4,
            Law::ArduCopter(_) => Profile::ArduPilot,
        };
        thrust_model(profile, |name| params.get(name))
    }

    /// Over the next `dt`: the loops tracking `goal` with normalised collective `thrust` at
    /// attitude `R` and rates `Omega`; returns what the motors give, (f \[N\], M \[N m\]).
    pub fn step(
        &mut self,
        params: &ParamTable,
        goal: Goal,
        thrust: f64,
        R: &Matrix3<f64>,
        Omega: &Vector3<f64>,
        dt: f64,
    ) -> (f64, Vector3<f64>) {
        let saturated = self.rotors.saturated();
        let model = self.thrust_model(params);
        let u = match &mut self.law {
            Law::Px4(l) => {
                let rate_sp = match goal {
                    Goal::Attitude(R_sp) => l.rate_setpoint(R, &R_sp),
                    Goal::Rates(w) => w,
                };
                l.torque(params, Omega, &rate_sp, saturated, dt)
            }
            Law::ArduCopter(l) => {
                let rate_sp = match goal {
                    Goal::Attitude(R_sp) => l.rate_setpoint(params, R, &R_sp, dt),
                    Goal::Rates(w) => w,
                };
                l.torque(Omega, &rate_sp, saturated, dt)
            }
        };
        self.rotors.step(thrust, &u, model, dt)
    }
}
