//! The short excitation flown before a mission to identify each vehicle's attitude loop
//! (`estimate::identify`): tilt doublets added to the cascade's attitude setpoints. A doublet
//! is +A for one pulse, then −A for one pulse, then a rest, so it leaves no net velocity.
//! Each axis gets a doublet (x, then y), and the pair repeats. Vehicle j's doublets have the
//! sign (−1)ʲ, so neighbours pull the hose apart and together instead of moving the team.
#![allow(non_snake_case)]

use nalgebra::{Matrix3, Vector2, Vector3};

use crate::math::so3;

/// A doublet schedule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Doublets {
    /// Tilt amplitude A \[rad\].
    pub amplitude: f64,
    /// Length of each pulse \[s\].
    pub pulse: f64,
    /// Rest after each doublet \[s\].
    pub rest: f64,
    /// How many times the x-then-y pair repeats.
    pub repeats: usize,
}

impl Default for Doublets {
    /// 2.3° pulses of 0.25 s, 0.4 s rests, the pair three times: 5.4 s in all.
    fn default() -> Self {
        Self { amplitude: 0.06, pulse: 0.25, rest: 0.4, repeats: 3 }
    }
}

impl Doublets {
    /// How long the whole schedule lasts \[s\].
    pub fn duration(&self) -> f64 {
        2.0 * self.repeats as f64 * (2.0 * self.pulse + self.rest)
    }

    /// The tilt offset (b₃ₓ, b₃ᵧ) for vehicle `j` at `s` seconds into the schedule (zero
    /// outside it).
    pub fn tilt(&self, j: usize, s: f64) -> Vector2<f64> {
        if !(0.0..self.duration()).contains(&s) {
            return Vector2::zeros();
        }
        let one = 2.0 * self.pulse + self.rest;
        let k = (s / one).floor();
        let within = s - k * one;
        let level = if within < self.pulse {
            self.amplitude
        } else if within < 2.0 * self.pulse {
            -self.amplitude
        } else {
            0.0
        };
        let sign = if j % 2 == 0 { 1.0 } else { -1.0 };
        let v = level * sign;
        if (k as usize) % 2 == 0 { Vector2::new(v, 0.0) } else { Vector2::new(0.0, v) }
    }

    /// `R` tilted so that its thrust axis moves by `tilt` (small): a rotation about world y
    /// by tilt.x and about world x by −tilt.y.
    pub fn apply(tilt: &Vector2<f64>, R: &Matrix3<f64>) -> Matrix3<f64> {
        if tilt.x == 0.0 && tilt.y == 0.0 {
            return *R;
        }
        so3::exp(&Vector3::new(-tilt.y, tilt.x, 0.0)) * R
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn doublets_have_no_net_tilt_and_alternate_axes_and_signs() {
        let d = Doublets::default();
        let dt = 1e-3;
        let (mut sx, mut sy) = (0.0, 0.0);
        let mut s = 0.0;
        while s < d.duration() {
            let t = d.tilt(0, s);
            assert_eq!(d.tilt(1, s), -t);
            assert!(t.x == 0.0 || t.y == 0.0);
            sx += t.x * dt;
            sy += t.y * dt;
            s += dt;
        }
        assert!(sx.abs() < 1e-9 + 2.0 * d.amplitude * dt && sy.abs() < 1e-9 + 2.0 * d.amplitude * dt);
        assert_eq!(d.tilt(0, d.duration() + 0.1), Vector2::zeros());
        assert!(d.tilt(0, 0.1).x > 0.0 && d.tilt(0, 0.3).x < 0.0 && d.tilt(0, 0.95).y > 0.0);
    }

    #[test]
    fn the_tilt_moves_the_thrust_axis_as_asked() {
        let R = Doublets::apply(&Vector2::new(0.01, -0.02), &Matrix3::identity());
        let b3 = R.column(2);
        assert!((b3.x - 0.01).abs() < 1e-4 && (b3.y + 0.02).abs() < 1e-4, "{b3}");
    }
}
