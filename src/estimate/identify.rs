//! Online identification of a vehicle's attitude loop, as the ground sees it: how its thrust
//! direction b₃ = R e₃ (ATTITUDE_QUATERNION) follows the attitude setpoint it applies
//! (ATTITUDE_TARGET, R_sp e₃), both on the vehicle's clock. Each horizontal component is fitted
//! as a first order plus dead time,
//!
//!   τ ẏ(t) = g u(t − d) − y(t) + c,
//!
//! by output error: for each (d, τ) the model's response to the recorded setpoints is
//! linear in (g, c, y(t₀)), found by least squares, and the (d, τ) of least residual is
//! kept (a coarse grid, then refined about its best). The residual is the measurement noise
//! alone when the model is right. Equation-error forms (least squares on the integral
//! equation, or instrumental variables on its increments) were tried first and measured
//! biased in closed loop: the service's setpoints answer past measurements, whose noise
//! those forms accumulate into their error. u between its samples is interpolated
//! linearly. Pure: samples in, fit out.
#![allow(non_snake_case)]

/// Delays tried \[s\]: 0 to this …
pub const MAX_DELAY: f64 = 0.12;
/// … in steps of this.
pub const DELAY_STEP: f64 = 0.002;
/// Time constants tried \[s\]: log-spaced from this …
pub const MIN_TAU: f64 = 0.01;
/// … to this …
pub const MAX_TAU: f64 = 1.0;
/// … in this many (then refined about the best).
const TAU_GRID: usize = 33;

/// A first order plus dead time fit of one channel.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize, utoipa::ToSchema)]
pub struct LoopFit {
    /// Time constant τ \[s\].
    pub tau: f64,
    /// Dead time d \[s\].
    pub delay: f64,
    /// Steady gain g (1: tracks the setpoint).
    pub gain: f64,
    /// RMS of the fit's residual over the RMS of the response's excursion: 0 exact, about
    /// 0.5 with the default sensors' attitude noise on 2.3° doublets, 1 no response.
    pub misfit: f64,
    /// Samples fitted.
    pub samples: usize,
    /// RMS excursion of the setpoint over the record \[rad\] (how well it was excited).
    pub excitation: f64,
}

impl LoopFit {
    /// The time to 63 % of a step: d + τ \[s\].
    pub fn t63(&self) -> f64 {
        self.delay + self.tau
    }
}

/// Samples of one channel: setpoint u(t) and response y(t), each with its own times.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ChannelRecord {
    u: Vec<(f64, f64)>,
    y: Vec<(f64, f64)>,
}

impl ChannelRecord {
    /// Records a setpoint sample (times must not go back; a sample that does is dropped).
    pub fn push_setpoint(&mut self, t: f64, u: f64) {
        if t.is_finite() && u.is_finite() && self.u.last().is_none_or(|(s, _)| t > *s) {
            self.u.push((t, u));
        }
    }

    /// Records a response sample.
    pub fn push_response(&mut self, t: f64, y: f64) {
        if t.is_finite() && y.is_finite() && self.y.last().is_none_or(|(s, _)| t > *s) {
            self.y.push((t, y));
        }
    }

    /// Forgets everything.
    pub fn clear(&mut self) {
        self.u.clear();
        self.y.clear();
    }

    /// Response samples so far.
    pub fn len(&self) -> usize {
        self.y.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.y.is_empty()
    }

    /// u at `t`, linearly interpolated (None outside the record).
    fn u_at(&self, t: f64, hint: &mut usize) -> Option<f64> {
        let u = &self.u;
        if u.is_empty() || t < u[0].0 || t > u[u.len() - 1].0 {
            return None;
        }
        while *hint + 1 < u.len() && u[*hint + 1].0 < t {
            *hint += 1;
        }
        while *hint > 0 && u[*hint].0 > t {
            *hint -= 1;
        }
        let (t0, u0) = u[*hint];
        let Some(&(t1, u1)) = u.get(*hint + 1) else { return Some(u0) };
        Some(if t1 > t0 { u0 + (u1 - u0) * (t - t0) / (t1 - t0) } else { u1 })
    }

    /// The fit, or None with too few usable samples or a degenerate record: the (d, τ)
    /// of least output error, on a coarse grid and then refined about its best.
    pub fn fit(&self) -> Option<LoopFit> {
        let mut best: Option<(f64, f64, f64, [f64; 3], usize)> = None; // (sse, d, τ, θ, n)
        let consider = |d: f64, tau: f64, best: &mut Option<(f64, f64, f64, [f64; 3], usize)>| {
            if let Some((sse, theta, n)) = self.output_error(d, tau) {
                if best.is_none_or(|b| sse < b.0) {
                    *best = Some((sse, d, tau, theta, n));
                }
            }
        };
        let taus: Vec<f64> =
            (0..TAU_GRID).map(|k| MIN_TAU * (MAX_TAU / MIN_TAU).powf(k as f64 / (TAU_GRID - 1) as f64)).collect();
        let coarse = (MAX_DELAY / (2.0 * DELAY_STEP)).round() as usize;
        for k in 0..=coarse {
            for &tau in &taus {
                consider(k as f64 * 2.0 * DELAY_STEP, tau, &mut best);
            }
        }
        // Refine: the neighbouring delays, and τ within the grid's step about the best.
        let (_, d0, tau0, _, _) = best?;
        let ratio = (MAX_TAU / MIN_TAU).powf(1.0 / (TAU_GRID - 1) as f64);
        for kd in -2i32..=2 {
            let d = d0 + f64::from(kd) * DELAY_STEP;
            if !(0.0..=MAX_DELAY + 1e-9).contains(&d) {
                continue;
            }
            for kt in -8i32..=8 {
                consider(d, tau0 * ratio.powf(f64::from(kt) / 8.0), &mut best);
            }
        }
        let (sse, delay, tau, [gain, _, _], n) = best?;
        let (_, y_rms) = spread(self.y.iter().map(|(_, y)| *y));
        let (_, u_rms) = spread(self.u.iter().map(|(_, u)| *u));
        // The share of the response's excursion the model leaves (noise included).
        let misfit = (sse / n as f64).sqrt() / y_rms.max(1e-12);
        Some(LoopFit { tau, delay, gain, misfit, samples: n, excitation: u_rms })
    }

    /// The integral equation's rows at delay `d`: the samples' times, delayed setpoints and
    /// responses from the first sample whose delayed setpoint is known.
    fn samples(&self, d: f64) -> Option<Vec<(f64, f64, f64)>> {
        let mut hint = 0;
        let mut out: Vec<(f64, f64, f64)> = Vec::with_capacity(self.y.len());
        for &(t, y) in &self.y {
            match self.u_at(t - d, &mut hint) {
                Some(u) => out.push((t, u, y)),
                None if !out.is_empty() => break,
                None => {}
            }
        }
        (out.len() > 20).then_some(out)
    }

    /// The output error of the model at delay `d` and time constant `tau`: its response
    /// to the recorded setpoints, y ≈ g x_u + c (1 − e^{−(t−t₀)/τ}) + y₀ e^{−(t−t₀)/τ},
    /// with (g, c, y₀) by least squares. Returns (residual sum of squares, [g, c, y₀],
    /// samples). The residual is the measurement noise alone when the model is right, and
    /// no setpoint, answering past measurements in closed loop, correlates with it.
    fn output_error(&self, d: f64, tau: f64) -> Option<(f64, [f64; 3], usize)> {
        use nalgebra::{Matrix3, Vector3};
        let s = self.samples(d)?;
        let t0 = s[0].0;
        let (mut x_u, mut prev) = (0.0, s[0]);
        let mut a = Matrix3::<f64>::zeros();
        let mut b = Vector3::<f64>::zeros();
        let mut rows = Vec::with_capacity(s.len());
        for (k, &(t, u, y)) in s.iter().enumerate() {
            if k > 0 {
                let decay = (-(t - prev.0) / tau).exp();
                x_u = x_u * decay + (1.0 - decay) * 0.5 * (u + prev.1);
            }
            prev = (t, u, y);
            let free = (-(t - t0) / tau).exp();
            let z = Vector3::new(x_u, 1.0 - free, free);
            a += z * z.transpose();
            b += z * y;
            rows.push((z, y));
        }
        let theta = a.lu().solve(&b)?;
        let sse = rows.iter().map(|(z, y)| (y - z.dot(&theta)).powi(2)).sum();
        Some((sse, [theta[0], theta[1], theta[2]], rows.len()))
    }
}

/// One vehicle's record: the two horizontal components of its thrust direction.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct VehicleRecord {
    /// b₃ₓ (world x).
    pub x: ChannelRecord,
    /// b₃ᵧ (world y).
    pub y: ChannelRecord,
}

/// A vehicle's identified attitude loop: one fit per horizontal channel.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize, utoipa::ToSchema)]
pub struct VehicleFit {
    /// b₃ₓ's.
    pub x: LoopFit,
    /// b₃ᵧ's.
    pub y: LoopFit,
}

impl VehicleFit {
    /// The slower channel's time to 63 % \[s\]: the lag the cascade models.
    pub fn lag(&self) -> f64 {
        self.x.t63().max(self.y.t63())
    }
}

impl VehicleRecord {
    /// The attitude setpoint `R_sp` the vehicle reported applying at its time `t`.
    pub fn push_setpoint(&mut self, t: f64, R_sp: &nalgebra::Matrix3<f64>) {
        let b = R_sp.column(2);
        self.x.push_setpoint(t, b.x);
        self.y.push_setpoint(t, b.y);
    }

    /// The attitude `R` it measured at its time `t`.
    pub fn push_attitude(&mut self, t: f64, R: &nalgebra::Matrix3<f64>) {
        let b = R.column(2);
        self.x.push_response(t, b.x);
        self.y.push_response(t, b.y);
    }

    /// Forgets everything.
    pub fn clear(&mut self) {
        self.x.clear();
        self.y.clear();
    }

    /// Both channels' fits, if both have one.
    pub fn fit(&self) -> Option<VehicleFit> {
        Some(VehicleFit { x: self.x.fit()?, y: self.y.fit()? })
    }
}

fn spread(v: impl Iterator<Item = f64> + Clone) -> (f64, f64) {
    let n = v.clone().count().max(1) as f64;
    let mean = v.clone().sum::<f64>() / n;
    (mean, (v.map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt())
}

/// The first order plus dead time whose step response has the given times to 10 % and
/// 63 % (the two-point method): τ = (t63 − t10) / (1 − ln 10/9 …), d = t63 − τ.
pub fn fopdt_from_step(t10: f64, t63: f64) -> (f64, f64) {
    // 1 − e^{−(t−d)/τ} = 0.1 at t10 → t10 = d + τ ln(10/9); at t63, ≈ d + τ (0.63 → ln(1/0.37)).
    let (k10, k63) = ((1.0f64 / 0.9).ln(), (1.0f64 / 0.37).ln());
    let tau = (t63 - t10) / (k63 - k10);
    (tau, t63 - k63 * tau)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::rng::Rng;

    /// A first order plus dead time driven by `u`, integrated finely, sampled every `h`
    /// with noise `sigma`.
    fn record(tau: f64, delay: f64, gain: f64, sigma: f64, h: f64, u: impl Fn(f64) -> f64) -> ChannelRecord {
        let mut r = ChannelRecord::default();
        let mut rng = Rng::new(7);
        let (dt, mut y) = (1e-4, 0.0);
        let mut next = 0.0;
        let mut t = 0.0;
        while t < 6.0 {
            if t >= next - 1e-12 {
                r.push_setpoint(t, u(t));
                r.push_response(t + 1e-9, y + sigma * rng.normal());
                next += h;
            }
            y += dt * (gain * u(t - delay) - y) / tau;
            t += dt;
        }
        r
    }

    fn doublets(t: f64) -> f64 {
        // 0.03 rad for 0.3 s, then −0.03 for 0.3 s, every 1.5 s from t = 0.5037 (between
        // samples, as the service's ticks fall).
        let s = (t - 0.5037).rem_euclid(1.5);
        if t < 0.5037 {
            0.0
        } else if s < 0.3 {
            0.03
        } else if s < 0.6 {
            -0.03
        } else {
            0.0
        }
    }

    #[test]
    fn a_first_order_with_dead_time_is_recovered_from_noisy_doublets() {
        // At 200 Hz (the rate the service asks for while identifying), the attitude noise of
        // the default sensors.
        for (tau, delay) in [(0.08, 0.0), (0.13, 0.04), (0.25, 0.07)] {
            let fit = record(tau, delay, 1.0, 0.5f64.to_radians(), 0.005, doublets).fit().expect("a fit");
            assert!((fit.tau / tau - 1.0).abs() < 0.2, "τ {tau} d {delay}: {fit:?}");
            assert!((fit.delay - delay).abs() <= (0.2 * delay).max(0.01), "τ {tau} d {delay}: {fit:?}");
            assert!((fit.gain - 1.0).abs() < 0.05, "{fit:?}");
        }
    }

    #[test]
    fn the_two_point_method_inverts_a_first_order_step() {
        let (tau, d) = (0.12, 0.03);
        let t_at = |level: f64| d - tau * (1.0f64 - level).ln();
        let (t2, d2) = fopdt_from_step(t_at(0.1), t_at(0.63));
        assert!((t2 - tau).abs() < 1e-3 && (d2 - d).abs() < 1e-3, "{t2} {d2}");
    }

    #[test]
    fn too_few_samples_give_no_fit() {
        let mut r = ChannelRecord::default();
        for k in 0..10 {
            r.push_setpoint(k as f64 * 0.02, 0.0);
            r.push_response(k as f64 * 0.02, 0.0);
        }
        assert!(r.fit().is_none());
    }
}
