//! A rehearsal condition's value per seed: a number or a distribution, drawn per seed and
//! kept within its field's range. Errors name the field and the value.

use serde::{Deserialize, Serialize};

use super::RehearsalError;
use crate::math::rng::Rng;

/// A value per seed: fixed, uniform between two bounds, or normal (mean, standard
/// deviation; draws kept within the field's range).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(untagged)]
pub enum Dist {
    /// Always this.
    Fixed(f64),
    /// Uniform in [lo, hi].
    Uniform {
        /// \[lo, hi\].
        uniform: [f64; 2],
    },
    /// Normal, \[mean, standard deviation\].
    Normal {
        /// \[mean, sd\].
        normal: [f64; 2],
    },
}

impl Dist {
    pub(super) fn check(&self, field: &str, range: (f64, f64)) -> Result<(), RehearsalError> {
        let (lo, hi) = range;
        let within = |v: f64| v.is_finite() && v >= lo && v <= hi;
        let bad =
            |value: String, reason: String| Err(RehearsalError::Conditions { field: field.into(), value, reason });
        match *self {
            Self::Fixed(v) if !within(v) => bad(v.to_string(), format!("must be within [{lo}, {hi}]")),
            Self::Uniform { uniform: [a, b] } if !(within(a) && within(b) && a <= b) => {
                bad(format!("uniform [{a}, {b}]"), format!("needs lo <= hi, both within [{lo}, {hi}]"))
            }
            Self::Normal { normal: [m, sd] } if !(within(m) && sd.is_finite() && sd >= 0.0) => {
                bad(format!("normal [{m}, {sd}]"), format!("needs a mean within [{lo}, {hi}] and a finite sd >= 0"))
            }
            _ => Ok(()),
        }
    }

    /// A draw, kept within `range`. Always takes two numbers from `rng` (the draws of
    /// the fields after it do not depend on this one's kind).
    pub(super) fn draw(&self, rng: &mut Rng, range: (f64, f64)) -> f64 {
        let (u, z) = (rng.uniform(), rng.uniform());
        let v = match *self {
            Self::Fixed(v) => v,
            Self::Uniform { uniform: [a, b] } => a + (b - a) * u,
            // Box–Muller from the same two numbers.
            Self::Normal { normal: [m, sd] } => {
                m + sd * (-2.0 * (1.0 - u).ln()).sqrt() * (2.0 * std::f64::consts::PI * z).cos()
            }
        };
        v.clamp(range.0, range.1)
    }
}
