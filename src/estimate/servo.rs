//! The vehicles' onboard attitude loop as the ground models it. An autopilot does not take
//! moments from the ground: it tracks an attitude setpoint (reported back in ATTITUDE_TARGET),
//! so the moment M_j that drives R_j, Ω_j is a feedback of the vehicle's own state: Lee, Leok
//! & McClamroch's geometric attitude controller, M = −k_R e_R − k_Ω e_Ω + Ω × JΩ, with
//! k_R = κ_R J̄ and k_Ω = κ_Ω J̄ (J̄ the mean principal inertia), written as PX4 runs it: an
//! attitude loop whose rate setpoint Ω_sp = −(κ_R/κ_Ω) e_R is limited to `max_rate` (PX4
//! MC_ROLLRATE_MAX, 220°/s), then a rate loop M = −k_Ω (Ω − Ω_sp) + Ω × JΩ. Identical to the
//! PD law for small errors; for large setpoint steps it slews at the rate limit instead of
//! saturating the moments.
#![allow(non_snake_case)]

use nalgebra::{Matrix3, Vector3};

use crate::math::so3::vee;

/// A vehicle's attitude loop: gains per unit inertia.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeServo {
    /// κ_R = k_R / J̄ \[1/s²\].
    pub k_R: f64,
    /// κ_Ω = k_Ω / J̄ \[1/s\].
    pub k_Omega: f64,
    /// Largest body rate the attitude loop asks for \[rad/s\].
    pub max_rate: f64,
}

/// PX4's MC_ROLLRATE_MAX / MC_PITCHRATE_MAX default \[rad/s\] (220°/s).
pub const PX4_MAX_RATE: f64 = 220.0 * std::f64::consts::PI / 180.0;

impl Default for AttitudeServo {
    /// The emulated PX4-like vehicles' loop: critically damped at 20 rad/s.
    fn default() -> Self {
        Self::critically_damped(20.0)
    }
}

impl AttitudeServo {
    /// Critically damped at `natural_frequency` \[rad/s\] (per axis, motors without lag).
    pub fn critically_damped(natural_frequency: f64) -> Self {
        Self { k_R: natural_frequency * natural_frequency, k_Omega: 2.0 * natural_frequency, max_rate: PX4_MAX_RATE }
    }

    /// Critically damped with a tilt step's time to 63 % equal to `t63` \[s\] (a vehicle's
    /// identified lag: 1 − (1 + ω t) e^{−ω t} = 0.63 at ω t ≈ 2.146).
    pub fn with_lag(t63: f64) -> Self {
        Self::critically_damped(2.146 / t63.max(1e-3))
    }

    /// The gains (k_R, k_Ω) for inertia `J`.
    pub fn gains(&self, J: &Matrix3<f64>) -> (f64, f64) {
        let j = J.trace() / 3.0;
        (self.k_R * j, self.k_Omega * j)
    }

    /// The moment the loop applies at attitude `R`, rates `Omega`, tracking `R_sp` (at rest).
    pub fn moment(
        &self,
        J: &Matrix3<f64>,
        R: &Matrix3<f64>,
        Omega: &Vector3<f64>,
        R_sp: &Matrix3<f64>,
    ) -> Vector3<f64> {
        let (_, k_W) = self.gains(J);
        let E = R_sp.transpose() * R;
        let e_R = vee(&(E - E.transpose())) * 0.5;
        let mut rate_sp = -e_R * (self.k_R / self.k_Omega);
        let n = rate_sp.norm();
        if n > self.max_rate {
            rate_sp *= self.max_rate / n;
        }
        -(Omega - rate_sp) * k_W + Omega.cross(&(J * Omega))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_small_attitude_error_about_one_axis_gives_the_pd_moment() {
        let s = AttitudeServo::critically_damped(20.0);
        let J = Matrix3::from_diagonal(&Vector3::new(0.05, 0.05, 0.1));
        let (k_R, k_W) = s.gains(&J);
        assert!((k_R - 400.0 * 0.2 / 3.0).abs() < 1e-12 && (k_W - 40.0 * 0.2 / 3.0).abs() < 1e-12);
        // Rolled by 1 mrad, rolling at 0.01 rad/s, setpoint level: M ≈ −k_R 1e-3 − k_Ω 0.01 about x.
        let R = crate::math::so3::exp(&Vector3::new(1e-3, 0.0, 0.0));
        let m = s.moment(&J, &R, &Vector3::new(0.01, 0.0, 0.0), &Matrix3::identity());
        assert!((m.x + k_R * 1e-3 + k_W * 0.01).abs() < 1e-8 && m.y.abs() < 1e-12, "{m}");
        // Rolled by 1 rad at rest: the rate asked for is the limit, not 10 rad/s.
        let R = crate::math::so3::exp(&Vector3::new(1.0, 0.0, 0.0));
        let m = s.moment(&J, &R, &Vector3::zeros(), &Matrix3::identity());
        assert!((m.x + k_W * PX4_MAX_RATE).abs() < 1e-9, "{m}");
    }
}
