//! Actuator limits: thrust in [0, f_max] and a per-axis moment bound.
#![allow(non_snake_case)]

use crate::model::{Inputs, SystemParams};

/// Default maximum thrust as a multiple of each vehicle's own hover thrust m_Q g.
pub const DEFAULT_THRUST_FACTOR: f64 = 2.5;
/// Default per-axis moment limit \[N m\].
pub const DEFAULT_MAX_MOMENT: f64 = 2.0;

/// Limits applied to every command.
#[derive(Debug, Clone, PartialEq)]
pub struct Limits {
    /// f_max per quadrotor \[N\].
    pub max_thrust: Vec<f64>,
    /// |M_j,axis| ≤ this \[N m\].
    pub max_moment: f64,
}

impl Limits {
    /// `factor` × m_Q g per quadrotor, and `max_moment`.
    pub fn new(p: &SystemParams, factor: f64, max_moment: f64) -> Self {
        Self { max_thrust: p.quads().iter().map(|q| factor * q.mass * p.g()).collect(), max_moment }
    }
    /// The defaults (2.5 × hover, 2 N m).
    pub fn default_for(p: &SystemParams) -> Self {
        Self::new(p, DEFAULT_THRUST_FACTOR, DEFAULT_MAX_MOMENT)
    }
    /// Clamps `u` in place; non-finite commands become zero thrust and moment. Returns
    /// whether anything was clamped.
    pub fn apply(&self, u: &mut Inputs) -> bool {
        let mut clamped = false;
        for (f, max) in u.f.iter_mut().zip(&self.max_thrust) {
            let c = if f.is_finite() { f.clamp(0.0, *max) } else { 0.0 };
            clamped |= c != *f;
            *f = c;
        }
        for M in u.M.iter_mut() {
            for m in M.iter_mut() {
                let c = if m.is_finite() { m.clamp(-self.max_moment, self.max_moment) } else { 0.0 };
                clamped |= c != *m;
                *m = c;
            }
        }
        clamped
    }
}
