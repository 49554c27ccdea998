//! Per-vehicle thrust effectiveness κ_j: the thrust a vehicle produces per unit the model
//! expects (a vehicle 20 % weaker than its configuration, worn propellers, a sagging
//! battery), learnt from the accelerometer along its thrust axis, as PX4's hover-thrust
//! estimator learns its hover throttle. With the model's thrust κ_j f (f the commanded or
//! reported thrust at κ = 1), the body-z specific force residual is
//! r = s_meas − s_pred = (κ_true − κ_j) f / m_Q, so each residual moves κ_j by
//! gain × r m_Q / f. It also absorbs what acts along the thrust axis and the model does not
//! know: a hose heavier than configured pulls every vehicle down along it.

/// Time constant of the estimate at the accelerometer's 50 Hz \[s\].
pub const TIME_CONSTANT: f64 = 1.5;
/// Accelerometer samples per second the gain assumes.
pub const SAMPLE_RATE: f64 = 50.0;
/// κ stays within these (beyond them the vehicle is not the one configured: the thrust
/// monitor and the divergence hold take over).
pub const BOUNDS: (f64, f64) = (0.5, 1.5);
/// Residuals are learnt from only above this thrust, as a fraction of m_Q g (a vehicle on the
/// ground, or idling, says nothing about its propellers).
pub const MIN_THRUST: f64 = 0.3;
/// One residual moves κ by at most this before the gain (an outlier stays an outlier).
const MAX_STEP: f64 = 0.5;

/// The estimates of a team.
#[derive(Debug, Clone, PartialEq)]
pub struct ThrustEffectiveness {
    kappa: Vec<f64>,
}

impl ThrustEffectiveness {
    /// Every vehicle as configured (κ = 1).
    pub fn new(vehicles: usize) -> Self {
        Self { kappa: vec![1.0; vehicles] }
    }

    /// κ of vehicle `j` (1 for an unknown one).
    pub fn get(&self, j: usize) -> f64 {
        self.kappa.get(j).copied().unwrap_or(1.0)
    }

    /// Learns from a body-z residual `residual` \[m/s²\] of vehicle `j` of mass `mass`
    /// while it was asked for `nominal` \[N\] (its thrust at κ = 1), under gravity `g`.
    /// Non-finite input is ignored.
    pub fn learn(&mut self, j: usize, residual: f64, nominal: f64, mass: f64, g: f64) {
        let Some(k) = self.kappa.get_mut(j) else { return };
        if !(residual.is_finite() && nominal.is_finite() && mass > 0.0) || nominal < MIN_THRUST * mass * g {
            return;
        }
        let step = (residual * mass / nominal).clamp(-MAX_STEP, MAX_STEP);
        *k = (*k + step / (TIME_CONSTANT * SAMPLE_RATE)).clamp(BOUNDS.0, BOUNDS.1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against a vehicle 20 % weaker than modelled, fed the residual the model would make.
    #[test]
    fn converges_to_the_true_effectiveness_within_a_few_time_constants() {
        let (m, g, f) = (0.85, 9.81, 13.0);
        let mut e = ThrustEffectiveness::new(2);
        let truth = 0.8;
        let mut t = 0.0;
        while t < 5.0 * TIME_CONSTANT {
            let r = (truth - e.get(1)) * f / m;
            e.learn(1, r, f, m, g);
            t += 1.0 / SAMPLE_RATE;
        }
        assert!((e.get(1) - truth).abs() < 0.01, "{}", e.get(1));
        assert_eq!(e.get(0), 1.0, "the other vehicle untouched");
        e.learn(1, f64::NAN, f, m, g);
        e.learn(1, 50.0, 0.5, m, g);
        assert!((e.get(1) - truth).abs() < 0.01, "NaN and idle thrust teach nothing");
        for _ in 0..10_000 {
            e.learn(1, -100.0, f, m, g);
        }
        assert_eq!(e.get(1), BOUNDS.0);
    }
}
