//! The four rotors of an X quadrotor as an autopilot's mixer drives them. In: a normalised
//! collective thrust t ∈ [0, 1] and normalised torques u ∈ [−1, 1]³ (roll, pitch, yaw, the
//! rate loops' outputs). Out: the thrust f \[N\] and moment M \[N m\] the motors produce.
//!
//! - **Mixer.** Motor i's thrust fraction is τ_i = t + ½ (s_r,i u_r + s_p,i u_p + s_y,i u_y),
//!   so a unit roll or pitch torque puts the motors ½ of full thrust apart, as ArduPilot's X
//!   factors (±0.5) do.
//! - **Desaturation.** Roll and pitch come first, then the collective, then yaw. Yaw is cut
//!   until the fractions fit in [0, 1]. If they still do not fit, the collective shifts, and
//!   last roll and pitch are scaled down. Each step is flagged as a saturation.
//! - **Thrust curve.** A motor's thrust fraction is φ_a(c) = (1 − a) c + a c² of its command
//!   c (a: the airframe's true curve). The autopilot commands c = φ_â⁻¹(τ) with its own
//!   model â (PX4 THR_MDL_FAC, ArduPilot MOT_THST_EXPO). A correct â makes thrust linear in
//!   t; a wrong one does not.
//! - **Lag.** Each motor's thrust follows φ_a(c_i) with a first-order lag.
//!
//! Motors sit at (±L/√2, ±L/√2) in FLU. A unit roll torque gives M_x = √2 L F_max / 4, and a
//! unit yaw torque gives M_z = k_m F_max / 2 (k_m: reaction moment per thrust \[m\]).

use nalgebra::Vector3;

/// An X quadrotor's rotors: geometry, motors and thrust curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotorSpec {
    /// Centre to rotor \[m\].
    pub arm_length: f64,
    /// Rotor reaction moment per unit thrust \[m\].
    pub yaw_coefficient: f64,
    /// Thrust of all four at full command \[N\].
    pub max_thrust: f64,
    /// The motors' true thrust curve a: fraction (1 − a) c + a c² of command c.
    pub curve: f64,
    /// Motor time constant \[s\] (0: instantaneous).
    pub tau: f64,
}

/// Per motor: signs of its roll, pitch and yaw contributions. Front-right, back-left,
/// front-left, back-right, with props spinning so that the diagonals share a yaw sign.
const SIGNS: [[f64; 3]; 4] = [[-1.0, -1.0, 1.0], [1.0, 1.0, 1.0], [1.0, -1.0, -1.0], [-1.0, 1.0, -1.0]];

/// The thrust fraction of command `c` on a curve `a`.
pub fn thrust_fraction(a: f64, c: f64) -> f64 {
    (1.0 - a) * c + a * c * c
}

/// The command giving thrust fraction `tau` on a curve `a` (the inverse of
/// [`thrust_fraction`] on [0, 1]).
pub fn command_for(a: f64, tau: f64) -> f64 {
    let tau = tau.clamp(0.0, 1.0);
    if a.abs() < 1e-9 {
        return tau;
    }
    let b = 1.0 - a;
    ((b * b + 4.0 * a * tau).max(0.0).sqrt() - b) / (2.0 * a)
}

impl RotorSpec {
    /// Torque per unit normalised torque, per axis \[N m\].
    pub fn authority(&self) -> Vector3<f64> {
        let per_motor = self.max_thrust / 4.0;
        let rp = std::f64::consts::SQRT_2 * self.arm_length * per_motor;
        Vector3::new(rp, rp, 2.0 * self.yaw_coefficient * per_motor)
    }
}

/// The rotors' state: each motor's present thrust fraction.
#[derive(Debug, Clone, PartialEq)]
pub struct Rotors {
    spec: RotorSpec,
    /// Thrust fractions now; None until the first step (spun up at the first demand).
    thrust: Option<[f64; 4]>,
    /// Whether the last demand's roll or pitch, or its collective, had to be given up.
    saturated: bool,
}

impl Rotors {
    /// Rotors of `spec`, at rest until the first demand.
    pub fn new(spec: RotorSpec) -> Self {
        Self { spec, thrust: None, saturated: false }
    }

    /// Their spec.
    pub fn spec(&self) -> &RotorSpec {
        &self.spec
    }

    /// Changes the motors' time constant \[s\].
    pub fn set_tau(&mut self, tau: f64) {
        self.spec.tau = tau.max(0.0);
    }

    /// Stops the motors (disarmed).
    pub fn stop(&mut self) {
        self.thrust = Some([0.0; 4]);
    }

    /// Whether the last demand saturated roll, pitch or the collective.
    pub fn saturated(&self) -> bool {
        self.saturated
    }

    /// The mixer's desaturated thrust fractions for `t` and `u`, and whether roll, pitch or
    /// the collective had to give way.
    pub fn mix(t: f64, u: &Vector3<f64>) -> ([f64; 4], bool) {
        let part = |axis: usize, k: usize| 0.5 * SIGNS[k][axis] * u[axis];
        let rp: [f64; 4] = std::array::from_fn(|k| part(0, k) + part(1, k));
        let yaw: [f64; 4] = std::array::from_fn(|k| part(2, k));
        let t = t.clamp(0.0, 1.0);
        // Yaw: the largest share of it that fits beside roll, pitch and the collective.
        let mut share: f64 = 1.0;
        for k in 0..4 {
            let base = t + rp[k];
            if yaw[k] > 0.0 && base + yaw[k] > 1.0 {
                share = share.min(((1.0 - base) / yaw[k]).max(0.0));
            } else if yaw[k] < 0.0 && base + yaw[k] < 0.0 {
                share = share.min((base / -yaw[k]).max(0.0));
            }
        }
        let tau: [f64; 4] = std::array::from_fn(|k| t + rp[k] + share * yaw[k]);
        let (lo, hi) = tau.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &x| (l.min(x), h.max(x)));
        if lo >= 0.0 && hi <= 1.0 {
            return (tau, false);
        }
        let spread = hi - lo;
        if spread <= 1.0 {
            // The collective shifts to fit.
            let shift = if lo < 0.0 { -lo } else { 1.0 - hi };
            return (tau.map(|x| x + shift), true);
        }
        // Roll and pitch scaled to the full range, centred.
        let scale = 1.0 / spread;
        let mid = 0.5 * (lo + hi);
        (tau.map(|x| (0.5 + (x - mid) * scale).clamp(0.0, 1.0)), true)
    }

    /// Over the next `dt`: the motors driven by collective `t` and torques `u`, commanded
    /// through the autopilot's thrust model `assumed`; returns (f \[N\], M \[N m\], body FLU).
    pub fn step(&mut self, t: f64, u: &Vector3<f64>, assumed: f64, dt: f64) -> (f64, Vector3<f64>) {
        let (tau, saturated) = Self::mix(t, u);
        self.saturated = saturated;
        let target = tau.map(|x| thrust_fraction(self.spec.curve, command_for(assumed, x)));
        let k = if self.spec.tau > 0.0 { 1.0 - (-dt / self.spec.tau).exp() } else { 1.0 };
        let now = self.thrust.get_or_insert(target);
        for (y, goal) in now.iter_mut().zip(target) {
            *y += (goal - *y) * k;
        }
        self.output()
    }

    /// (f \[N\], M \[N m\]) the motors produce now.
    pub fn output(&self) -> (f64, Vector3<f64>) {
        let Some(y) = self.thrust else { return (0.0, Vector3::zeros()) };
        let per_motor = self.spec.max_thrust / 4.0;
        let a = self.spec.authority();
        let f = per_motor * y.iter().sum::<f64>();
        let mut M = Vector3::zeros();
        for (k, yk) in y.iter().enumerate() {
            for axis in 0..3 {
                // Each motor's share of a unit torque is ½ s; four such give the authority.
                M[axis] += SIGNS[k][axis] * yk * a[axis] * 0.5;
            }
        }
        (f, M)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> RotorSpec {
        RotorSpec { arm_length: 0.2, yaw_coefficient: 0.016, max_thrust: 20.0, curve: 0.0, tau: 0.0 }
    }

    #[test]
    fn moments_are_the_lever_arms_of_the_motor_thrusts() {
        // Independent check: each motor's thrust at its position (±L/√2, ±L/√2), r × F.
        let mut r = Rotors::new(spec());
        let u = Vector3::new(0.3, -0.2, 0.1);
        let (f, M) = r.step(0.5, &u, 0.0, 0.01);
        let (tau, sat) = Rotors::mix(0.5, &u);
        assert!(!sat);
        let d = 0.2 / std::f64::consts::SQRT_2;
        // Front-right, back-left, front-left, back-right.
        let pos = [(d, -d), (-d, d), (d, d), (-d, -d)];
        let mut m = Vector3::zeros();
        for k in 0..4 {
            let F = Vector3::new(0.0, 0.0, 5.0 * tau[k]);
            m += Vector3::new(pos[k].0, pos[k].1, 0.0).cross(&F);
            m.z += SIGNS[k][2] * 0.016 * 5.0 * tau[k];
        }
        assert!((f - 10.0).abs() < 1e-12, "{f}");
        assert!((M - m).norm() < 1e-12, "{M} against {m}");
        assert!((M - u.component_mul(&spec().authority())).norm() < 1e-12);
    }

    /// The torques and collective a set of thrust fractions gives (the mixer's inverse).
    fn unmix(tau: &[f64; 4]) -> (f64, Vector3<f64>) {
        let u = Vector3::from_fn(|axis, _| (0..4).map(|k| SIGNS[k][axis] * tau[k]).sum::<f64>() / 2.0);
        (tau.iter().sum::<f64>() / 4.0, u)
    }

    #[test]
    fn roll_and_pitch_come_before_yaw_and_the_collective() {
        // Yaw given up first: roll 0.8 at t 0.5 fits, yaw 0.6 on top does not.
        let (tau, sat) = Rotors::mix(0.5, &Vector3::new(0.8, 0.0, 0.6));
        let (t, u) = unmix(&tau);
        assert!(!sat && tau.iter().all(|x| (0.0..=1.0).contains(x)));
        assert!((u.x - 0.8).abs() < 1e-12 && (t - 0.5).abs() < 1e-12 && u.z > 0.0 && u.z < 0.6, "{tau:?}");
        // At t 0.9 roll 0.6 does not fit: the collective comes down, roll stays.
        let (tau, sat) = Rotors::mix(0.9, &Vector3::new(0.6, 0.0, 0.0));
        let (t, u) = unmix(&tau);
        assert!(sat && (u.x - 0.6).abs() < 1e-12 && (t - 0.7).abs() < 1e-12, "{tau:?}");
        // Roll 1.5 cannot fit at all: scaled to the full range.
        let (tau, sat) = Rotors::mix(0.5, &Vector3::new(1.5, 0.0, 0.0));
        let (t, u) = unmix(&tau);
        assert!(sat && (u.x - 1.0).abs() < 1e-12 && (t - 0.5).abs() < 1e-12, "{tau:?}");
    }

    #[test]
    fn the_thrust_model_linearises_only_when_it_matches_the_curve() {
        for a in [0.0, 0.3, 0.65, 1.0] {
            for tau in [0.0, 0.2, 0.5, 0.9, 1.0] {
                assert!((thrust_fraction(a, command_for(a, tau)) - tau).abs() < 1e-12, "a {a} tau {tau}");
            }
        }
        // Motors of curve 0.5 commanded as linear: at t 0.5 they give 0.375, not 0.5.
        let mut r = Rotors::new(RotorSpec { curve: 0.5, ..spec() });
        let (f, _) = r.step(0.5, &Vector3::zeros(), 0.0, 0.01);
        assert!((f - 20.0 * 0.375).abs() < 1e-12, "{f}");
    }

    #[test]
    fn motor_thrust_lags_its_command() {
        let mut r = Rotors::new(RotorSpec { tau: 0.02, ..spec() });
        r.stop();
        let dt = 0.001;
        let mut f = 0.0;
        for _ in 0..20 {
            f = r.step(0.5, &Vector3::zeros(), 0.0, dt).0;
        }
        // After one time constant: 1 − e⁻¹ of the step.
        assert!((f / 10.0 - (1.0 - (-1.0f64).exp())).abs() < 1e-9, "{f}");
    }
}
