//! Dual-mode gains: a high-gain ("fine") schedule that takes over from the coarse one only
//! near the goal. A gain chosen against the estimate's noise (module `scenario::floor`)
//! holds a formation to the floor, but answers an error of a few centimetres with the whole
//! actuator room; the paper's gain recovers from large errors within it. Dual-mode control
//! flies the coarse gain far from the goal and blends to the fine one inside a radius,
//! with hysteresis so that noise at the edge does not chatter between them.
#![allow(non_snake_case)]

use nalgebra::DMatrix;

use super::riccati::GainSchedule;

/// How long a switch between the gains is blended over \[s\].
pub const FINE_BLEND: f64 = 1.0;

/// The fine gain leaves at this multiple of its engage radius.
pub const RELEASE_FACTOR: f64 = 2.0;

/// The engage radius over time: `values[k]` from k × `step` \[s\] on (the last beyond).
#[derive(Debug, Clone, PartialEq)]
pub struct EngageRadius {
    /// Spacing \[s\].
    pub step: f64,
    /// Radii \[m\], at least one.
    pub values: Vec<f64>,
}

impl EngageRadius {
    /// One radius for all time.
    pub fn constant(r: f64) -> Self {
        Self { step: 1.0, values: vec![r] }
    }

    /// The radius at `t` (the sample at or before it).
    pub fn at(&self, t: f64) -> f64 {
        let k = if t.is_finite() && t > 0.0 { (t / self.step).floor() as usize } else { 0 };
        self.values.get(k).or(self.values.last()).copied().unwrap_or(0.0)
    }
}

/// The fine schedule and the state of the switch.
#[derive(Debug, Clone)]
pub struct FineGain {
    schedule: GainSchedule,
    engage: EngageRadius,
    engaged: bool,
    /// Share of the fine gain in the law, 0..1.
    beta: f64,
    last_t: Option<f64>,
    K: DMatrix<f64>,
}

impl FineGain {
    /// `schedule` engages once ‖δx_0‖ ≤ `engage` at the time \[m\] and releases beyond
    /// [`RELEASE_FACTOR`] × that.
    pub fn new(schedule: GainSchedule, engage: EngageRadius, shape: (usize, usize)) -> Self {
        Self { schedule, engage, engaged: false, beta: 0.0, last_t: None, K: DMatrix::zeros(shape.0, shape.1) }
    }

    /// The share of the fine gain now.
    pub fn share(&self) -> f64 {
        self.beta
    }

    /// Blends the fine gain at `t` into `K` at its current share, the switch unchanged.
    pub fn blend_at(&self, t: f64, K: &mut DMatrix<f64>) {
        if self.beta > 0.0 {
            let mut fine = K.clone();
            self.schedule.gain_into(t, &mut fine);
            *K += (fine - &*K) * self.beta;
        }
    }

    /// Updates the switch for position error `x0_error` at `t` and blends the fine gain
    /// into `K` (the coarse gain at `t`): K ← K + β (K_fine − K). A non-finite error
    /// releases the fine gain.
    pub fn blend_into(&mut self, t: f64, x0_error: f64, K: &mut DMatrix<f64>) {
        let engage = self.engage.at(t);
        if !x0_error.is_finite() || x0_error > RELEASE_FACTOR * engage {
            self.engaged = false;
        } else if x0_error <= engage {
            self.engaged = true;
        }
        let dt = self.last_t.map_or(0.0, |last| (t - last).max(0.0));
        self.last_t = Some(t);
        let step = dt / FINE_BLEND;
        self.beta = if self.engaged { (self.beta + step).min(1.0) } else { (self.beta - step).max(0.0) };
        if self.beta > 0.0 {
            self.schedule.gain_into(t, &mut self.K);
            *K += (&self.K - &*K) * self.beta;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn schedule(k: f64) -> GainSchedule {
        GainSchedule::constant(DMatrix::from_element(1, 1, k), DMatrix::zeros(1, 1))
    }

    /// Engages inside the radius over FINE_BLEND, holds in the hysteresis band, releases
    /// beyond it and on a NaN.
    #[test]
    fn switch_blends_with_hysteresis() {
        let mut f = FineGain::new(schedule(10.0), EngageRadius::constant(0.05), (1, 1));
        let mut K = DMatrix::from_element(1, 1, 1.0);
        let mut at = |f: &mut FineGain, t: f64, e: f64| {
            K[(0, 0)] = 1.0;
            f.blend_into(t, e, &mut K);
            K[(0, 0)]
        };
        assert_eq!(at(&mut f, 0.0, 0.2), 1.0);
        assert_eq!(at(&mut f, 0.5, 0.04), 1.0 + 9.0 * 0.5);
        assert_eq!(at(&mut f, 1.0, 0.08), 10.0); // in the band: stays engaged
        assert_eq!(at(&mut f, 1.25, 0.11), 1.0 + 9.0 * 0.75); // released: blends out
        assert_eq!(at(&mut f, 1.5, f64::NAN), 1.0 + 9.0 * 0.5);
        assert_eq!(at(&mut f, 3.0, 0.08), 1.0); // the band does not engage
    }
}

#[cfg(test)]
mod radius_tests {
    use super::EngageRadius;

    #[test]
    fn the_radius_is_the_sample_at_or_before_t() {
        let r = EngageRadius { step: 0.5, values: vec![0.1, 0.2, 0.3] };
        assert_eq!(
            (r.at(-1.0), r.at(0.0), r.at(0.49), r.at(0.5), r.at(1.2), r.at(9.0)),
            (0.1, 0.1, 0.1, 0.2, 0.3, 0.3)
        );
        assert_eq!(r.at(f64::NAN), 0.1);
    }
}
