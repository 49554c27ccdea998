//! PX4's multicopter attitude and rate loops as its parameter reference describes them, on
//! the emulated vehicle.
//!
//! - **Attitude** (mc_att_control): a P loop on the quaternion error. The thrust axis is
//!   corrected first. Yaw joins with weight MC_YAW_WEIGHT: the yaw part of the setpoint's
//!   rotation is scaled by it. The rate setpoint is Ω_sp = P ⊙ 2 sgn(q_e,w) q_e,vec with
//!   P = (MC_ROLL_P, MC_PITCH_P, MC_YAW_P), then limited per axis by MC_*RATE_MAX.
//! - **Rate** (mc_rate_control): u = K ⊙ (P e + I ∫e − D Ω̇) + FF ⊙ Ω_sp, with e = Ω_sp − Ω and
//!   gains MC_*RATE_{P,I,D,FF,K}. The integral is limited to MC_*_INT_LIM. It is frozen while
//!   the mixer saturates and it fades for large errors (factor 1 − (e/400°/s)²). Ω̇ is the
//!   gyro's derivative, low-passed at IMU_DGYRO_CUTOFF.
//!
//! The output is normalised torque, which the rotors' mixer takes ([`super::rotors`]). The
//! thrust model THR_MDL_FAC linearises the motors' curve.
#![allow(non_snake_case)]

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

use super::lowpass;
use crate::emulator::params::ParamTable;

/// The gains as the parameters set them (rates in rad/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Px4Gains {
    /// MC_ROLL_P, MC_PITCH_P, MC_YAW_P.
    pub attitude_p: Vector3<f64>,
    /// MC_YAW_WEIGHT.
    pub yaw_weight: f64,
    /// MC_ROLLRATE_MAX, MC_PITCHRATE_MAX, MC_YAWRATE_MAX \[rad/s\].
    pub rate_max: Vector3<f64>,
    /// K ⊙ P, K ⊙ I, K ⊙ D per axis.
    pub p: Vector3<f64>,
    /// K ⊙ I.
    pub i: Vector3<f64>,
    /// K ⊙ D.
    pub d: Vector3<f64>,
    /// MC_*RATE_FF.
    pub ff: Vector3<f64>,
    /// MC_RR_INT_LIM, MC_PR_INT_LIM, MC_YR_INT_LIM.
    pub int_lim: Vector3<f64>,
    /// IMU_DGYRO_CUTOFF \[Hz\].
    pub dgyro_cutoff: f64,
}

impl Px4Gains {
    /// Reads the gains from `params` (a name not there keeps PX4's default).
    pub fn from_params(params: &ParamTable) -> Self {
        let get = |name: &str, default: f64| params.get(name).unwrap_or(default);
        let axes = |f: &dyn Fn(&str) -> f64| Vector3::new(f("ROLL"), f("PITCH"), f("YAW"));
        let rad = std::f64::consts::PI / 180.0;
        let k = axes(&|a| get(&format!("MC_{a}RATE_K"), 1.0));
        let dflt = |a: &str, roll: f64, yaw: f64| if a == "YAW" { yaw } else { roll };
        Self {
            attitude_p: axes(&|a| get(&format!("MC_{a}_P"), dflt(a, 6.5, 2.8))),
            yaw_weight: get("MC_YAW_WEIGHT", 0.4).clamp(0.0, 1.0),
            rate_max: axes(&|a| get(&format!("MC_{a}RATE_MAX"), dflt(a, 220.0, 200.0)) * rad),
            p: k.component_mul(&axes(&|a| get(&format!("MC_{a}RATE_P"), dflt(a, 0.15, 0.2)))),
            i: k.component_mul(&axes(&|a| get(&format!("MC_{a}RATE_I"), dflt(a, 0.2, 0.1)))),
            d: k.component_mul(&axes(&|a| get(&format!("MC_{a}RATE_D"), dflt(a, 0.003, 0.0)))),
            ff: axes(&|a| get(&format!("MC_{a}RATE_FF"), 0.0)),
            int_lim: Vector3::new(get("MC_RR_INT_LIM", 0.3), get("MC_PR_INT_LIM", 0.3), get("MC_YR_INT_LIM", 0.3)),
            dgyro_cutoff: get("IMU_DGYRO_CUTOFF", 30.0),
        }
    }
}

/// The loops' state.
#[derive(Debug, Clone, PartialEq)]
pub struct Px4Loops {
    gains: Px4Gains,
    /// The parameter table's generation the gains were read at.
    generation: u64,
    integral: Vector3<f64>,
    last_Omega: Option<Vector3<f64>>,
    Omega_dot: Vector3<f64>,
}

impl Px4Loops {
    /// Fresh loops with `params`' gains.
    pub fn new(params: &ParamTable) -> Self {
        Self {
            gains: Px4Gains::from_params(params),
            generation: params.generation(),
            integral: Vector3::zeros(),
            last_Omega: None,
            Omega_dot: Vector3::zeros(),
        }
    }

    /// The gains in use.
    pub fn gains(&self) -> &Px4Gains {
        &self.gains
    }

    /// The rate setpoint the attitude loop asks for at `R`, tracking `R_sp` (both
    /// body → world).
    pub fn rate_setpoint(&self, R: &Matrix3<f64>, R_sp: &Matrix3<f64>) -> Vector3<f64> {
        let g = &self.gains;
        let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*R));
        let qd = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*R_sp));
        let (e_z, e_z_d) = (R * Vector3::z(), R_sp * Vector3::z());
        // The tilt correction alone, then the yaw part of the rest at its weight.
        let qd = match UnitQuaternion::rotation_between(&e_z, &e_z_d) {
            Some(tilt) => {
                let qd_red = tilt * q;
                let mut mix = qd_red.inverse() * qd;
                if mix.w < 0.0 {
                    mix = UnitQuaternion::new_unchecked(-mix.into_inner());
                }
                let (w, z) = (mix.w.clamp(-1.0, 1.0), mix.k.clamp(-1.0, 1.0));
                let mixed = nalgebra::Quaternion::new(
                    (g.yaw_weight * w.acos()).cos(),
                    0.0,
                    0.0,
                    (g.yaw_weight * z.asin()).sin(),
                );
                qd_red * UnitQuaternion::from_quaternion(mixed)
            }
            None => qd,
        };
        let qe = q.inverse() * qd;
        let sign = if qe.w >= 0.0 { 2.0 } else { -2.0 };
        let e = qe.imag() * sign;
        let rate = e.component_mul(&g.attitude_p);
        Vector3::from_fn(|k, _| rate[k].clamp(-g.rate_max[k], g.rate_max[k]))
    }

    /// The normalised torque of the rate loop for rates `Omega` against `rate_sp`;
    /// `saturated`: whether the mixer gave way at the last step (the integral holds).
    pub fn torque(
        &mut self,
        params: &ParamTable,
        Omega: &Vector3<f64>,
        rate_sp: &Vector3<f64>,
        saturated: bool,
        dt: f64,
    ) -> Vector3<f64> {
        if params.generation() != self.generation {
            self.gains = Px4Gains::from_params(params);
            self.generation = params.generation();
        }
        let g = self.gains;
        if let Some(last) = self.last_Omega {
            if dt > 0.0 {
                self.Omega_dot = lowpass(self.Omega_dot, (Omega - last) / dt, g.dgyro_cutoff, dt);
            }
        }
        self.last_Omega = Some(*Omega);
        let e = rate_sp - Omega;
        if !saturated {
            let full = 400f64.to_radians();
            for k in 0..3 {
                let fade = (1.0 - (e[k] / full).powi(2)).max(0.0);
                self.integral[k] = (self.integral[k] + fade * g.i[k] * e[k] * dt).clamp(-g.int_lim[k], g.int_lim[k]);
            }
        }
        g.p.component_mul(&e) + self.integral - g.d.component_mul(&self.Omega_dot) + g.ff.component_mul(rate_sp)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::profile::Profile;
    use crate::math::so3;

    #[test]
    fn small_errors_give_p_times_the_angle_and_yaw_is_weighted() {
        let params = ParamTable::defaults(Profile::Px4, 1);
        let l = Px4Loops::new(&params);
        // Setpoint rolled 0.01 rad: rate setpoint 6.5 × 0.01 about x.
        let sp = so3::exp(&Vector3::new(0.01, 0.0, 0.0));
        let w = l.rate_setpoint(&Matrix3::identity(), &sp);
        assert!((w.x - 0.065).abs() < 1e-6 && w.y.abs() < 1e-9 && w.z.abs() < 1e-9, "{w}");
        // Setpoint yawed 0.1 rad: the weighted error 0.4 × 0.1, times MC_YAW_P 2.8.
        let sp = so3::exp(&Vector3::new(0.0, 0.0, 0.1));
        let w = l.rate_setpoint(&Matrix3::identity(), &sp);
        assert!((w.z - 2.8 * 0.04).abs() < 1e-4 && w.x.abs() < 1e-9, "{w}");
        // A large tilt asks for the rate limit, 220°/s.
        let sp = so3::exp(&Vector3::new(1.0, 0.0, 0.0));
        let w = l.rate_setpoint(&Matrix3::identity(), &sp);
        assert!((w.x - 220f64.to_radians()).abs() < 1e-9, "{w}");
    }

    #[test]
    fn the_rate_loop_is_k_times_pid_and_follows_a_param_set() {
        let mut params = ParamTable::defaults(Profile::Px4, 1);
        let mut l = Px4Loops::new(&params);
        let u = l.torque(&params, &Vector3::zeros(), &Vector3::new(1.0, 0.0, 0.0), true, 0.001);
        assert!((u.x - 0.15).abs() < 1e-6, "{u}");
        assert!(params.set("MC_ROLLRATE_K", 2.0));
        let u = l.torque(&params, &Vector3::zeros(), &Vector3::new(1.0, 0.0, 0.0), true, 0.001);
        assert!((u.x - 0.30).abs() < 1e-6, "{u}");
        // The integral grows at K I e while not saturated, up to its limit.
        let mut l = Px4Loops::new(&params);
        for _ in 0..1000 {
            l.torque(&params, &Vector3::zeros(), &Vector3::new(0.1, 0.0, 0.0), false, 0.001);
        }
        let expected = (2.0 * 0.2 * 0.1 * 1.0 * (1.0 - (0.1f64 / 400f64.to_radians()).powi(2))).min(0.3);
        assert!((l.integral.x - expected).abs() < 1e-6, "{} against {expected}", l.integral.x);
    }
}
