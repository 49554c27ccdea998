//! A vehicle's attitude response on its own: the rigid body J Ω̇ = M − Ω × JΩ, Ṙ = R Ω^,
//! hovering free of the hose, driven by its onboard loops through an attitude step. This is
//! the truth the ground's identification is checked against, and a quick look at a tuning.
#![allow(non_snake_case)]

use nalgebra::{Matrix3, Vector3};

use super::{Goal, NativeLoops};
use crate::emulator::autopilot::Airframe;
use crate::emulator::params::ParamTable;
use crate::link::profile::Profile;
use crate::math::so3;

/// One vehicle alone: its loops and its rigid body, settled at hover.
struct Alone<'a> {
    loops: NativeLoops,
    params: &'a ParamTable,
    J: Matrix3<f64>,
    J_inv: Matrix3<f64>,
    R: Matrix3<f64>,
    Omega: Vector3<f64>,
    hover: f64,
}

impl<'a> Alone<'a> {
    /// Level at hover thrust `hover`, after 0.5 s settling (the motors spun up, the
    /// integrals at rest).
    fn new(profile: Profile, params: &'a ParamTable, airframe: &Airframe, hover: f64, dt: f64) -> Self {
        Self::at(profile, params, airframe, hover, Matrix3::identity(), dt)
    }

    /// [`Self::new`] at attitude `R0`, held.
    fn at(
        profile: Profile,
        params: &'a ParamTable,
        airframe: &Airframe,
        hover: f64,
        R0: Matrix3<f64>,
        dt: f64,
    ) -> Self {
        let J = airframe.J;
        let mut a = Self {
            loops: NativeLoops::new(profile, params, airframe.rotors()),
            params,
            J,
            J_inv: J.try_inverse().unwrap_or_else(Matrix3::identity),
            R: R0,
            Omega: Vector3::zeros(),
            hover,
        };
        for _ in 0..(0.5 / dt) as usize {
            a.loops.step(params, Goal::Attitude(R0), hover, &a.R, &a.Omega, dt);
        }
        a
    }

    /// One step of `dt` tracking `R_sp`.
    fn step(&mut self, R_sp: &Matrix3<f64>, dt: f64) {
        let (_, M) = self.loops.step(self.params, Goal::Attitude(*R_sp), self.hover, &self.R, &self.Omega, dt);
        let Omega_dot = self.J_inv * (M - self.Omega.cross(&(self.J * self.Omega)));
        self.R *= so3::exp(&((self.Omega + Omega_dot * (0.5 * dt)) * dt));
        self.Omega += Omega_dot * dt;
    }
}

/// Roll angle \[rad\] against time \[s\] after a roll step of `amplitude` \[rad\] at t = 0,
/// hovering at the thrust `hover` (normalised), sampled every `dt` for `duration`.
pub fn roll_step(
    profile: Profile,
    params: &ParamTable,
    airframe: &Airframe,
    hover: f64,
    amplitude: f64,
    duration: f64,
    dt: f64,
) -> Vec<(f64, f64)> {
    let mut v = Alone::new(profile, params, airframe, hover, dt);
    let R_sp = so3::exp(&Vector3::new(amplitude, 0.0, 0.0));
    let steps = (duration / dt).round() as usize;
    let mut out = Vec::with_capacity(steps + 1);
    for k in 0..=steps {
        out.push((k as f64 * dt, so3::log(&v.R).x));
        v.step(&R_sp, dt);
    }
    out
}

/// The attitude loop as the ground's identification would find it with perfect telemetry:
/// the vehicle alone flies `schedule`'s doublets (vehicle 0's) about hover at thrust
/// `hover`, sampled every `h` \[s\], and the record is fitted by
/// [`crate::estimate::identify`]. The emulator's true response, in the fit's terms.
pub fn doublet_fit(
    profile: Profile,
    params: &ParamTable,
    airframe: &Airframe,
    hover: f64,
    schedule: &crate::control::excitation::Doublets,
    h: f64,
) -> Option<crate::estimate::identify::VehicleFit> {
    use crate::control::excitation::Doublets;
    let dt = 1e-3;
    let mut v = Alone::new(profile, params, airframe, hover, dt);
    let mut record = crate::estimate::identify::VehicleRecord::default();
    let steps = ((schedule.duration() + 0.3) / dt).round() as usize;
    let every = (h / dt).round().max(1.0) as usize;
    for k in 0..=steps {
        let t = k as f64 * dt;
        let R_sp = Doublets::apply(&schedule.tilt(0, t), &Matrix3::identity());
        if k % every == 0 {
            record.push_setpoint(t, &R_sp);
            record.push_attitude(t, &v.R);
        }
        v.step(&R_sp, dt);
    }
    record.fit()
}

/// Figures of a step response: the time to 63 % of the final value, the time to 10 %
/// (a delay's share), the overshoot as a fraction of the step, and the final value over
/// the last tenth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepFigures {
    /// Time to 63 % \[s\].
    pub t63: f64,
    /// Time to 10 % \[s\].
    pub t10: f64,
    /// Peak over the final value, as a fraction of the step.
    pub overshoot: f64,
    /// Mean over the last tenth of the record.
    pub settled: f64,
}

/// The figures of `response` to a step of `amplitude`.
pub fn figures(response: &[(f64, f64)], amplitude: f64) -> StepFigures {
    let first = |level: f64| response.iter().find(|(_, y)| *y / amplitude >= level).map_or(f64::INFINITY, |(t, _)| *t);
    let tail = &response[response.len() * 9 / 10..];
    let settled = tail.iter().map(|(_, y)| y).sum::<f64>() / tail.len().max(1) as f64;
    let peak = response.iter().map(|(_, y)| y / amplitude).fold(f64::NEG_INFINITY, f64::max);
    StepFigures { t63: first(0.63), t10: first(0.10), overshoot: peak - settled / amplitude, settled }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn px4_and_ardupilot_defaults_track_a_roll_step_on_a_450_frame() {
        // A 450-class vehicle: 1.5 kg, J 0.015/0.015/0.026, 0.225 m arms, 2.5 m g of thrust.
        let J = Matrix3::from_diagonal(&Vector3::new(0.015, 0.015, 0.026));
        let frame = Airframe::new(1.5, J, 2.5 * 1.5 * 9.81);
        for profile in [Profile::Px4, Profile::ArduPilot] {
            let params = ParamTable::defaults(profile, 1);
            let r = roll_step(profile, &params, &frame, 0.4, 0.1, 2.0, 0.001);
            let f = figures(&r, 0.1);
            eprintln!("{profile:?}: {f:?}");
            assert!((f.settled - 0.1).abs() < 0.005, "{profile:?} {f:?}");
            assert!(f.t63 < 0.4 && f.overshoot < 0.3, "{profile:?} {f:?}");
            let fit = doublet_fit(profile, &params, &frame, 0.4, &Default::default(), 0.005).unwrap();
            eprintln!("{profile:?} doublets: {fit:?}");
        }
    }

    /// A tilt setpoint at any heading is flown as that tilt about the vehicle's heading
    /// (MAVSDK's offboard example sends roll 5° at the present yaw).
    #[test]
    fn a_roll_setpoint_at_any_heading_is_flown_about_that_heading() {
        let J = Matrix3::from_diagonal(&Vector3::new(0.01, 0.01, 0.018));
        let frame = Airframe::new(0.85, J, 2.5 * 0.85 * 9.81);
        for profile in [Profile::Px4, Profile::ArduPilot] {
            let params = ParamTable::defaults(profile, 1);
            for yaw in [0.0, 1.0, 2.5, -2.5, 3.1] {
                let heading = so3::exp(&Vector3::new(0.0, 0.0, yaw));
                let mut v = Alone::at(profile, &params, &frame, 0.4, heading, 0.001);
                let R_sp = heading * so3::exp(&Vector3::new(5f64.to_radians(), 0.0, 0.0));
                for _ in 0..2000 {
                    v.step(&R_sp, 0.001);
                }
                let e = so3::log(&(R_sp.transpose() * v.R)).norm().to_degrees();
                eprintln!("{profile:?} yaw {yaw}: {e:.2}° from the setpoint");
                assert!(e < 0.5, "{profile:?} at yaw {yaw}: {e:.2}° from the setpoint");
            }
        }
    }
}
