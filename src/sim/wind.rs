//! The air the team flies in: steady wind, Dryden turbulence and discrete ½(1 − cos) gusts,
//! uniform over the team (a 1–30 m hose is small against the turbulence's length scales at
//! low altitude). Pure: the wind is a function of time.
//!
//! Turbulence is the Dryden form of MIL-F-8785C (low altitude, h < 1000 ft): with h in feet,
//! L_w = h, L_u = L_v = h / (0.177 + 0.000823 h)^1.2, σ_u = σ_v = σ_w / (0.177 + 0.000823 h)^0.4,
//! and the temporal one-sided spectra at mean wind speed V (Taylor's frozen turbulence)
//!
//! Φ_u(ω) = σ_u² (2 L_u / π V) / (1 + (L_u ω / V)²),
//! Φ_v(ω) = σ_v² (L_v / π V) (1 + 3 (L_v ω / V)²) / (1 + (L_v ω / V)²)², Φ_w likewise with L_w,
//!
//! each integrating to σ² over ω ∈ (0, ∞). It is synthesised as a sum of sinusoids, 96 per
//! axis, log-spaced over [10⁻³, 10²] rad/s, amplitude √(2 Φ(ω_k) Δω_k) and a seeded phase,
//! so the wind at any time is a pure function of the seed (the variance captured is the
//! spectrum's integral over that band: 99 % or more at the defaults, checked in a test).

use nalgebra::Vector3;

use crate::math::rng::Rng;

/// A discrete gust of wind velocity, rising and falling as ½(1 − cos) over `duration`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindGust {
    /// Start (plant time) \[s\].
    pub start: f64,
    /// \[s\].
    pub duration: f64,
    /// Peak wind velocity added (model frame, z up) \[m/s\].
    pub peak: Vector3<f64>,
}

impl WindGust {
    /// The gust's velocity at `t`.
    pub fn at(&self, t: f64) -> Vector3<f64> {
        let s = (t - self.start) / self.duration;
        if self.duration <= 0.0 || !(0.0..=1.0).contains(&s) {
            return Vector3::zeros();
        }
        self.peak * 0.5 * (1.0 - (2.0 * std::f64::consts::PI * s).cos())
    }
}

/// Components per axis of the synthesised turbulence.
pub const COMPONENTS: usize = 96;
/// The band synthesised \[rad/s\].
pub const BAND: (f64, f64) = (1e-3, 1e2);

/// One axis of turbulence: a sum of sinusoids.
#[derive(Debug, Clone, PartialEq)]
struct Axis {
    /// (ω, amplitude, phase).
    terms: Vec<(f64, f64, f64)>,
}

impl Axis {
    fn new(spectrum: impl Fn(f64) -> f64, rng: &mut Rng) -> Self {
        let (lo, hi) = (BAND.0.ln(), BAND.1.ln());
        let edge = |k: usize| (lo + (hi - lo) * k as f64 / COMPONENTS as f64).exp();
        let terms = (0..COMPONENTS)
            .map(|k| {
                let (a, b) = (edge(k), edge(k + 1));
                let w = (a * b).sqrt();
                let phase = 2.0 * std::f64::consts::PI * rng.uniform();
                (w, (2.0 * spectrum(w) * (b - a)).sqrt(), phase)
            })
            .collect();
        Self { terms }
    }

    fn at(&self, t: f64) -> f64 {
        self.terms.iter().map(|(w, a, ph)| a * (w * t + ph).cos()).sum()
    }

    /// The variance this synthesis has (Σ a²/2).
    fn variance(&self) -> f64 {
        self.terms.iter().map(|(_, a, _)| a * a / 2.0).sum()
    }
}

/// Dryden turbulence (MIL-F-8785C, low altitude) about a mean wind.
#[derive(Debug, Clone, PartialEq)]
pub struct Turbulence {
    /// Longitudinal (along the mean wind), lateral (horizontal, 90° left of it), vertical.
    axes: [Axis; 3],
    /// Unit vectors of the three axes (model frame).
    frame: [Vector3<f64>; 3],
    /// σ_u, σ_v, σ_w \[m/s\].
    pub sigma: [f64; 3],
    /// L_u, L_v, L_w \[m\].
    pub length: [f64; 3],
}

impl Turbulence {
    /// Turbulence of horizontal intensity `sigma_u` \[m/s\] at `altitude` \[m\] (at least 3 m,
    /// the form's 10 ft) about the mean wind `mean` (its direction sets the longitudinal axis;
    /// its speed, at least 1 m/s, the frozen-turbulence speed), drawn from `seed`.
    pub fn new(sigma_u: f64, altitude: f64, mean: &Vector3<f64>, seed: u64) -> Self {
        const FT: f64 = 0.3048;
        let h = (altitude.max(3.0)) / FT;
        let k = 0.177 + 0.000823 * h;
        let l_uv = h / k.powf(1.2) * FT;
        let l_w = h * FT;
        let sigma_w = sigma_u * k.powf(0.4);
        let speed = Vector3::new(mean.x, mean.y, 0.0).norm();
        let v = speed.max(1.0);
        let along = if speed > 1e-9 { Vector3::new(mean.x, mean.y, 0.0) / speed } else { Vector3::x() };
        let frame = [along, Vector3::z().cross(&along), Vector3::z()];
        let longitudinal = move |s: f64, l: f64| {
            move |w: f64| s * s * (2.0 * l / (std::f64::consts::PI * v)) / (1.0 + (l * w / v).powi(2))
        };
        let transverse = move |s: f64, l: f64| {
            move |w: f64| {
                let x = (l * w / v).powi(2);
                s * s * (l / (std::f64::consts::PI * v)) * (1.0 + 3.0 * x) / (1.0 + x).powi(2)
            }
        };
        let mut rng = Rng::new(seed ^ 0xD41D_E000_7B0B_0001);
        let axes = [
            Axis::new(longitudinal(sigma_u, l_uv), &mut rng),
            Axis::new(transverse(sigma_u, l_uv), &mut rng),
            Axis::new(transverse(sigma_w, l_w), &mut rng),
        ];
        Self { axes, frame, sigma: [sigma_u, sigma_u, sigma_w], length: [l_uv, l_uv, l_w] }
    }

    /// The turbulent velocity at `t` (model frame) \[m/s\].
    pub fn at(&self, t: f64) -> Vector3<f64> {
        (0..3).map(|k| self.frame[k] * self.axes[k].at(t)).sum()
    }

    /// The variance synthesised per axis \[m²/s²\].
    pub fn synthesised_variance(&self) -> [f64; 3] {
        [self.axes[0].variance(), self.axes[1].variance(), self.axes[2].variance()]
    }
}

/// The wind over the team.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Wind {
    /// Steady wind (model frame) \[m/s\].
    pub steady: Vector3<f64>,
    /// Turbulence about it.
    pub turbulence: Option<Turbulence>,
    /// Discrete gusts.
    pub gusts: Vec<WindGust>,
}

impl Wind {
    /// The wind velocity at `t` \[m/s\].
    pub fn at(&self, t: f64) -> Vector3<f64> {
        let mut w = self.steady;
        if let Some(turb) = &self.turbulence {
            w += turb.at(t);
        }
        for g in &self.gusts {
            w += g.at(t);
        }
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn turbulence_has_the_dryden_variance_and_length_scales() {
        // 5 m/s mean wind north-east at 5 m: L_u = 36.5 m (from 16.4 ft / 0.1905^1.2).
        let mean = Vector3::new(3.0, 4.0, 0.0);
        let t = Turbulence::new(1.0, 5.0, &mean, 7);
        assert!((t.length[0] - 36.6).abs() < 0.5, "{:?}", t.length);
        assert!((t.length[2] - 5.0).abs() < 1e-9);
        let var = t.synthesised_variance();
        for (k, v) in var.iter().enumerate() {
            let s2 = t.sigma[k].powi(2);
            assert!(v / s2 > 0.98 && v / s2 < 1.0 + 1e-9, "axis {k}: {v} of {s2}");
        }
        // The sample variance over 3000 s along each axis (in its own frame), against σ².
        let dt = 0.05;
        let along = mean.normalize();
        let lateral = Vector3::z().cross(&along);
        let mut sums = [0.0; 3];
        let count = (3000.0 / dt) as usize;
        for i in 0..count {
            let w = t.at(i as f64 * dt);
            for (k, axis) in [along, lateral, Vector3::z()].iter().enumerate() {
                sums[k] += w.dot(axis).powi(2);
            }
        }
        for k in 0..3 {
            let sample = sums[k] / count as f64;
            assert!((sample / t.sigma[k].powi(2) - 1.0).abs() < 0.15, "axis {k}: sample {sample}");
        }
        // Seeded: the same seed the same wind, another seed another.
        assert_eq!(t.at(12.3), Turbulence::new(1.0, 5.0, &mean, 7).at(12.3));
        assert_ne!(t.at(12.3), Turbulence::new(1.0, 5.0, &mean, 8).at(12.3));
    }

    #[test]
    fn a_gust_rises_and_falls_as_half_one_minus_cosine() {
        let g = WindGust { start: 1.0, duration: 2.0, peak: Vector3::new(0.0, 4.0, 0.0) };
        assert_eq!(g.at(0.99), Vector3::zeros());
        assert!((g.at(2.0).y - 4.0).abs() < 1e-12 && (g.at(1.5).y - 2.0).abs() < 1e-12);
        assert_eq!(g.at(3.01), Vector3::zeros());
        let w = Wind { steady: Vector3::new(5.0, 0.0, 0.0), turbulence: None, gusts: vec![g] };
        assert_eq!(w.at(2.0), Vector3::new(5.0, 4.0, 0.0));
    }
}
