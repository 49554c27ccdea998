//! ArduPilot Copter's attitude and rate loops (AC_AttitudeControl, AC_PID) as its parameter
//! documentation describes them, on the emulated vehicle.
//!
//! - **Input shaping.** The commanded attitude is not tracked directly. An attitude *target*
//!   moves towards it at the rate of a square-root controller with gain 1/ATC_INPUT_TC,
//!   limited to ATC_ACCEL_{R,P,Y}_MAX (centi-degrees/s²; 0 turns shaping off). The target's
//!   rate changes by at most that acceleration per step, and it is fed forward.
//! - **Angle loop.** The rate target is the feed-forward plus a square-root controller on the
//!   attitude error, gain ATC_ANG_{RLL,PIT,YAW}_P, with half the acceleration limit (clamped
//!   to 40–720°/s² for roll and pitch, 10–120°/s² for yaw).
//! - **Rate PID** (per axis ATC_RAT_{RLL,PIT,YAW}_): the target is low-passed at FLTT, the
//!   error at FLTE (0: off) and the derivative of the error at FLTD. The output is
//!   P e + I + D ė, and the integral is limited to IMAX and held while the mixer saturates.
//!
//! The output is normalised torque as the mixer takes it ([`super::rotors`]: ArduPilot's X
//! factors ±0.5). MOT_THST_EXPO linearises the motors' curve.
#![allow(non_snake_case)]

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

use super::lowpass;
use crate::emulator::params::ParamTable;

/// The gains as the parameters set them (SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArduGains {
    /// ATC_INPUT_TC \[s\].
    pub input_tc: f64,
    /// ATC_ACCEL_{R,P,Y}_MAX \[rad/s²\] (0: no shaping).
    pub accel_max: Vector3<f64>,
    /// ATC_ANG_{RLL,PIT,YAW}_P.
    pub angle_p: Vector3<f64>,
    /// ATC_RAT_*_P.
    pub p: Vector3<f64>,
    /// ATC_RAT_*_I.
    pub i: Vector3<f64>,
    /// ATC_RAT_*_D.
    pub d: Vector3<f64>,
    /// ATC_RAT_*_IMAX.
    pub imax: Vector3<f64>,
    /// ATC_RAT_*_FLTT \[Hz\].
    pub filter_target: Vector3<f64>,
    /// ATC_RAT_*_FLTE \[Hz\] (0: off).
    pub filter_error: Vector3<f64>,
    /// ATC_RAT_*_FLTD \[Hz\].
    pub filter_derivative: Vector3<f64>,
}

const AXES: [&str; 3] = ["RLL", "PIT", "YAW"];

impl ArduGains {
    /// Reads the gains from `params` (a name not there keeps ArduPilot's default).
    pub fn from_params(params: &ParamTable) -> Self {
        let get = |name: String, default: f64| params.get(&name).unwrap_or(default);
        let cdeg = std::f64::consts::PI / 18000.0;
        let axes = |f: &dyn Fn(usize, &str) -> f64| Vector3::from_fn(|k, _| f(k, AXES[k]));
        let rp_or_yaw = |k: usize, rp: f64, yaw: f64| if k == 2 { yaw } else { rp };
        let accel = ["ATC_ACCEL_R_MAX", "ATC_ACCEL_P_MAX", "ATC_ACCEL_Y_MAX"];
        Self {
            input_tc: get("ATC_INPUT_TC".into(), 0.15).max(0.01),
            accel_max: axes(&|k, _| get(accel[k].into(), rp_or_yaw(k, 110_000.0, 27_000.0)) * cdeg),
            angle_p: axes(&|_, a| get(format!("ATC_ANG_{a}_P"), 4.5)),
            p: axes(&|k, a| get(format!("ATC_RAT_{a}_P"), rp_or_yaw(k, 0.135, 0.18))),
            i: axes(&|k, a| get(format!("ATC_RAT_{a}_I"), rp_or_yaw(k, 0.135, 0.018))),
            d: axes(&|k, a| get(format!("ATC_RAT_{a}_D"), rp_or_yaw(k, 0.0036, 0.0))),
            imax: axes(&|_, a| get(format!("ATC_RAT_{a}_IMAX"), 0.5)),
            filter_target: axes(&|k, a| get(format!("ATC_RAT_{a}_FLTT"), rp_or_yaw(k, 20.0, 20.0))),
            filter_error: axes(&|k, a| get(format!("ATC_RAT_{a}_FLTE"), rp_or_yaw(k, 0.0, 2.5))),
            filter_derivative: axes(&|k, a| get(format!("ATC_RAT_{a}_FLTD"), rp_or_yaw(k, 20.0, 0.0))),
        }
    }
}

/// ArduPilot's square-root controller: P e near zero, √(2 a (|e| − a/(2P²))) beyond a/P²,
/// and never more than closes the error in one step.
pub fn sqrt_controller(error: f64, p: f64, accel: f64, dt: f64) -> f64 {
    let out = if accel <= 0.0 {
        p * error
    } else if p <= 0.0 {
        error.signum() * (2.0 * accel * error.abs()).sqrt()
    } else {
        let linear = accel / (p * p);
        if error.abs() > linear {
            error.signum() * (2.0 * accel * (error.abs() - 0.5 * linear)).sqrt()
        } else {
            p * error
        }
    };
    if dt > 0.0 { out.clamp(-error.abs() / dt, error.abs() / dt) } else { out }
}

/// The loops' state.
#[derive(Debug, Clone, PartialEq)]
pub struct ArduLoops {
    gains: ArduGains,
    generation: u64,
    /// The shaped attitude target (body → world) and its body rate.
    target: Option<(UnitQuaternion<f64>, Vector3<f64>)>,
    integral: Vector3<f64>,
    rate_target: Vector3<f64>,
    error: Vector3<f64>,
    last_error: Option<Vector3<f64>>,
    derivative: Vector3<f64>,
}

fn quat(R: &Matrix3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*R))
}

impl ArduLoops {
    /// Fresh loops with `params`' gains.
    pub fn new(params: &ParamTable) -> Self {
        Self {
            gains: ArduGains::from_params(params),
            generation: params.generation(),
            target: None,
            integral: Vector3::zeros(),
            rate_target: Vector3::zeros(),
            error: Vector3::zeros(),
            last_error: None,
            derivative: Vector3::zeros(),
        }
    }

    /// The gains in use.
    pub fn gains(&self) -> &ArduGains {
        &self.gains
    }

    /// The shaped target's attitude, if shaping has started.
    pub fn target(&self) -> Option<Matrix3<f64>> {
        self.target.map(|(q, _)| q.to_rotation_matrix().into_inner())
    }

    /// The body-rate target for attitude `R` tracking the command `R_sp` over `dt`: shapes
    /// the target, then the angle loop.
    pub fn rate_setpoint(
        &mut self,
        params: &ParamTable,
        R: &Matrix3<f64>,
        R_sp: &Matrix3<f64>,
        dt: f64,
    ) -> Vector3<f64> {
        if params.generation() != self.generation {
            self.gains = ArduGains::from_params(params);
            self.generation = params.generation();
        }
        let g = self.gains;
        let (q, q_sp) = (quat(R), quat(R_sp));
        let (mut target, mut target_rate) = self.target.unwrap_or((q, Vector3::zeros()));
        if g.accel_max.iter().all(|a| *a > 0.0) {
            let e = (target.inverse() * q_sp).scaled_axis();
            for k in 0..3 {
                let want = sqrt_controller(e[k], 1.0 / g.input_tc, g.accel_max[k], dt);
                let step = g.accel_max[k] * dt;
                target_rate[k] += (want - target_rate[k]).clamp(-step, step);
            }
            target *= UnitQuaternion::from_scaled_axis(target_rate * dt);
        } else {
            (target, target_rate) = (q_sp, Vector3::zeros());
        }
        self.target = Some((target, target_rate));
        // Angle loop on the error from the attitude to the target, feed-forward added.
        let e = (q.inverse() * target).scaled_axis();
        Vector3::from_fn(|k, _| {
            let (lo, hi) = if k == 2 {
                (10f64.to_radians(), 120f64.to_radians())
            } else {
                (40f64.to_radians(), 720f64.to_radians())
            };
            let accel = if g.accel_max[k] > 0.0 { (g.accel_max[k] / 2.0).clamp(lo, hi) } else { 0.0 };
            sqrt_controller(e[k], g.angle_p[k], accel, dt) + target_rate[k]
        })
    }

    /// The normalised torque of the rate PIDs for rates `Omega` against `rate_sp`;
    /// `saturated`: whether the mixer gave way at the last step (the integral holds).
    pub fn torque(&mut self, Omega: &Vector3<f64>, rate_sp: &Vector3<f64>, saturated: bool, dt: f64) -> Vector3<f64> {
        let g = self.gains;
        let filtered = |state: Vector3<f64>, input: Vector3<f64>, hz: &Vector3<f64>| {
            Vector3::from_fn(|k, _| if hz[k] > 0.0 { lowpass1(state[k], input[k], hz[k], dt) } else { input[k] })
        };
        self.rate_target = filtered(self.rate_target, *rate_sp, &g.filter_target);
        self.error = filtered(self.error, self.rate_target - Omega, &g.filter_error);
        if let (Some(last), true) = (self.last_error, dt > 0.0) {
            self.derivative = filtered(self.derivative, (self.error - last) / dt, &g.filter_derivative);
        }
        self.last_error = Some(self.error);
        if !saturated {
            for k in 0..3 {
                self.integral[k] = (self.integral[k] + g.i[k] * self.error[k] * dt).clamp(-g.imax[k], g.imax[k]);
            }
        }
        g.p.component_mul(&self.error) + self.integral + g.d.component_mul(&self.derivative)
    }
}

fn lowpass1(state: f64, input: f64, hz: f64, dt: f64) -> f64 {
    lowpass(Vector3::new(state, 0.0, 0.0), Vector3::new(input, 0.0, 0.0), hz, dt).x
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::profile::Profile;
    use crate::math::so3;

    #[test]
    fn the_square_root_controller_is_linear_then_a_constant_deceleration() {
        // Linear within a/P²: P e.
        assert!((sqrt_controller(0.01, 4.5, 10.0, 0.0) - 0.045).abs() < 1e-12);
        // Beyond it: the speed from which the acceleration stops in the remaining distance.
        let (p, a, e): (f64, f64, f64) = (4.5, 10.0, 1.0);
        let expect = (2.0 * a * (e - 0.5 * a / (p * p))).sqrt();
        assert!((sqrt_controller(e, p, a, 0.0) - expect).abs() < 1e-12);
        // Continuous at the hand-over.
        let lin = a / (p * p);
        assert!((sqrt_controller(lin * (1.0 + 1e-9), p, a, 0.0) - p * lin).abs() < 1e-6);
    }

    #[test]
    fn shaping_moves_the_target_at_one_over_input_tc() {
        let params = ParamTable::defaults(Profile::ArduPilot, 1);
        let mut l = ArduLoops::new(&params);
        let sp = so3::exp(&Vector3::new(0.02, 0.0, 0.0));
        let dt = 0.0025;
        // The target's rate ramps at the acceleration limit, then follows gap / TC: once
        // the ramp is done the gap decays as exp(−t / TC).
        let mut gaps = Vec::new();
        for k in 0..400 {
            l.rate_setpoint(&params, &Matrix3::identity(), &sp, dt);
            if k % 60 == 59 {
                let gap = so3::log(&(l.target().unwrap().transpose() * sp)).x;
                gaps.push(gap);
            }
        }
        for w in gaps.windows(2).skip(1) {
            let ratio = w[1] / w[0];
            let expect = (-60.0 * dt / 0.15f64).exp();
            assert!((ratio - expect).abs() < 0.05, "gaps {gaps:?}");
        }
    }

    #[test]
    fn the_rate_pid_is_p_plus_i_and_a_param_set_changes_it() {
        let mut params = ParamTable::defaults(Profile::ArduPilot, 1);
        let mut l = ArduLoops::new(&params);
        // Unfiltered target (FLTT large) to read P directly.
        assert!(params.set("ATC_RAT_RLL_FLTT", 1e6));
        assert!(params.set("ATC_RAT_RLL_FLTD", 0.0));
        l.rate_setpoint(&params, &Matrix3::identity(), &Matrix3::identity(), 0.001);
        let u = l.torque(&Vector3::zeros(), &Vector3::new(1.0, 0.0, 0.0), true, 0.001);
        assert!((u.x - 0.135).abs() < 1e-3, "{u}");
        assert!(params.set("ATC_RAT_RLL_P", 0.27));
        l.rate_setpoint(&params, &Matrix3::identity(), &Matrix3::identity(), 0.001);
        let u = l.torque(&Vector3::zeros(), &Vector3::new(1.0, 0.0, 0.0), true, 0.001);
        assert!((u.x - 0.27).abs() < 1e-3, "{u}");
    }
}
