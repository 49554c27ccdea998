//! Robustness margins of the cascade (issue 19), per vehicle channel: the loop broken at one
//! thrust-vector component of one vehicle, every other loop closed.
//!
//! The loop, about the formation:
//! - the hose's translational dynamics, X_T = G(s) F, with G(s) = (sI − A_T)⁻¹ B_F
//!   ([`super::cascade::thrust_vector_system`]);
//! - each vehicle's thrust vector following its command as identified, V_j(s) =
//!   e^{−s d_j} / (1 + s τ_j) on each component;
//! - the controller: δF_cmd = −K_x δx_T − K_F δF_model, where its lag model follows its own
//!   command, F_model = F_cmd / (1 + s τ_m,j).
//!
//! So F_cmd = −L(s) v, with v what the vehicles receive and L(s) = (I + K_F M(s))⁻¹ K_x G(s)
//! V(s). Breaking channel k with the others closed leaves the scalar loop l_k = L_kk −
//! L_k,−k (I + L_−k,−k)⁻¹ L_−k,k. Its crossovers |l_k(jω)| = 1 give the phase margin and
//! the delay margin PM/ω_c: the extra delay on that channel the loop takes before it goes
//! unstable. Its phase crossings of −180° give the gain margin (upper: the factor on that
//! channel's command). The estimator is not in the loop: these are the state-feedback
//! cascade's margins.
#![allow(non_snake_case)]

use nalgebra::{Complex, DMatrix};

/// A vehicle's thrust-vector response as the loop sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleResponse {
    /// Time constant \[s\].
    pub tau: f64,
    /// Dead time \[s\].
    pub delay: f64,
}

/// The margins of one channel.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize, utoipa::ToSchema)]
pub struct ChannelMargin {
    /// The vehicle.
    pub vehicle: usize,
    /// The thrust-vector component: 0 x, 1 y, 2 z (model frame).
    pub axis: usize,
    /// The smallest phase margin over the crossovers \[°\].
    pub phase_margin: f64,
    /// The crossover of the smallest delay margin \[rad/s\].
    pub crossover: f64,
    /// The extra delay the channel takes before the loop goes unstable \[s\].
    pub delay_margin: f64,
    /// The factor on the channel's command at which the loop goes unstable (∞: none
    /// found above 1).
    pub gain_margin: f64,
}

/// The frequencies swept \[rad/s\]: log-spaced, 0.05 to 300.
pub fn sweep() -> Vec<f64> {
    let (lo, hi, n) = (0.05f64, 300.0f64, 600);
    (0..n).map(|k| lo * (hi / lo).powf(k as f64 / (n - 1) as f64)).collect()
}

/// L(jω), nf × nf: see the module's doc. `K` is 3 n_Q × (nt + 3 n_Q).
pub fn loop_matrix(
    A_T: &DMatrix<f64>,
    B_F: &DMatrix<f64>,
    K: &DMatrix<f64>,
    model_lags: &[f64],
    vehicles: &[VehicleResponse],
    omega: f64,
) -> Option<DMatrix<Complex<f64>>> {
    let (nt, nf) = (A_T.nrows(), B_F.ncols());
    let c = |x: f64| Complex::new(x, 0.0);
    let s = Complex::new(0.0, omega);
    let sI_A = DMatrix::from_fn(nt, nt, |r, k| if r == k { s - c(A_T[(r, k)]) } else { -c(A_T[(r, k)]) });
    let B = B_F.map(c);
    let G = sI_A.lu().solve(&B)?; // nt × nf
    let V = DMatrix::from_fn(nf, nf, |r, k| {
        if r != k {
            return Complex::new(0.0, 0.0);
        }
        let v = vehicles[r / 3];
        (-s * v.delay).exp() / (c(1.0) + s * v.tau)
    });
    let Kx = K.view((0, 0), (nf, nt)).map(c);
    let KF = K.view((0, nt), (nf, nf)).map(c);
    let M = DMatrix::from_fn(nf, nf, |r, k| if r == k { c(1.0) / (c(1.0) + s * model_lags[r / 3]) } else { c(0.0) });
    let left = DMatrix::identity(nf, nf).map(c) + KF * M;
    left.lu().solve(&(Kx * G * V))
}

/// The scalar loop at channel `k` with the others closed.
pub fn channel_loop(L: &DMatrix<Complex<f64>>, k: usize) -> Option<Complex<f64>> {
    let n = L.nrows();
    let others: Vec<usize> = (0..n).filter(|&i| i != k).collect();
    let m = others.len();
    let mut inner = DMatrix::from_fn(m, m, |r, c| L[(others[r], others[c])]);
    for i in 0..m {
        inner[(i, i)] += Complex::new(1.0, 0.0);
    }
    let col = DMatrix::from_fn(m, 1, |r, _| L[(others[r], k)]);
    let row = DMatrix::from_fn(1, m, |_, c| L[(k, others[c])]);
    let x = inner.lu().solve(&col)?;
    Some(L[(k, k)] - (row * x)[(0, 0)])
}

/// Every channel's margins, over the frequencies `omegas` (ascending).
pub fn margins(
    A_T: &DMatrix<f64>,
    B_F: &DMatrix<f64>,
    K: &DMatrix<f64>,
    model_lags: &[f64],
    vehicles: &[VehicleResponse],
    omegas: &[f64],
) -> Vec<ChannelMargin> {
    let nf = B_F.ncols();
    let mut l: Vec<Vec<Complex<f64>>> = vec![Vec::with_capacity(omegas.len()); nf];
    for &w in omegas {
        let Some(L) = loop_matrix(A_T, B_F, K, model_lags, vehicles, w) else { continue };
        for (k, lk) in l.iter_mut().enumerate() {
            lk.push(channel_loop(&L, k).unwrap_or(Complex::new(f64::NAN, f64::NAN)));
        }
    }
    (0..nf).map(|k| channel_margin(k / 3, k % 3, omegas, &l[k])).collect()
}

/// The margins of one channel's frequency response `l` at `omegas`.
pub fn channel_margin(vehicle: usize, axis: usize, omegas: &[f64], l: &[Complex<f64>]) -> ChannelMargin {
    // Phase of −l (the negative feedback's own), unwrapped from the lowest frequency.
    let mut phase = Vec::with_capacity(l.len());
    let mut last: Option<f64> = None;
    for z in l {
        let mut p = z.arg();
        if let Some(q) = last {
            while p - q > std::f64::consts::PI {
                p -= 2.0 * std::f64::consts::PI;
            }
            while p - q < -std::f64::consts::PI {
                p += 2.0 * std::f64::consts::PI;
            }
        }
        last = Some(p);
        phase.push(p);
    }
    let mut out = ChannelMargin {
        vehicle,
        axis,
        phase_margin: f64::INFINITY,
        crossover: f64::NAN,
        delay_margin: f64::INFINITY,
        gain_margin: f64::INFINITY,
    };
    for i in 1..l.len() {
        let (a0, a1) = (l[i - 1].norm(), l[i].norm());
        if !(a0.is_finite() && a1.is_finite()) {
            continue;
        }
        // A crossover: |l| through 1 (interpolated in log magnitude).
        if (a0 - 1.0) * (a1 - 1.0) <= 0.0 && a0 != a1 {
            let f = (a0.ln()) / (a0.ln() - a1.ln());
            let w = omegas[i - 1] * (omegas[i] / omegas[i - 1]).powf(f);
            let p = phase[i - 1] + f * (phase[i] - phase[i - 1]);
            // The lag a delay must add to bring l to −1 (clockwise), and the phase margin:
            // the angle between l and −1.
            let lag = (p + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI);
            let wrapped = (p + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI;
            let pm = std::f64::consts::PI - wrapped.abs();
            let dm = lag / w;
            if dm < out.delay_margin {
                out.delay_margin = dm;
                out.crossover = w;
            }
            out.phase_margin = out.phase_margin.min(pm.to_degrees());
        }
        // A phase crossing of −180° (mod 360°) with |l| < 1: the gain margin above.
        let wrap = |p: f64| ((p + std::f64::consts::PI) / (2.0 * std::f64::consts::PI)).floor();
        if wrap(phase[i - 1]) != wrap(phase[i]) {
            let a = 0.5 * (a0 + a1);
            if a < 1.0 && a > 0.0 {
                out.gain_margin = out.gain_margin.min(1.0 / a);
            }
        }
    }
    out
}

/// The numerical check of the margins: the same linear loop in the time domain (explicit
/// steps of `h`, each delay a buffer of commands), with channel `k`'s command scaled by
/// `gain` and delayed by `extra` beyond its vehicle's own delay. From a small kick on every
/// thrust-vector command it runs `duration` and returns the growth: the RMS of δx_0 and
/// δv_0 over the last quarter over that of the second quarter (above 1: unstable).
#[allow(clippy::too_many_arguments)]
pub fn growth(
    A_T: &DMatrix<f64>,
    B_F: &DMatrix<f64>,
    K: &DMatrix<f64>,
    model_lags: &[f64],
    vehicles: &[VehicleResponse],
    k: usize,
    gain: f64,
    extra: f64,
    duration: f64,
    h: f64,
) -> f64 {
    use nalgebra::DVector;
    let (nt, nf) = (A_T.nrows(), B_F.ncols());
    let Kx = K.view((0, 0), (nf, nt)).clone_owned();
    let KF = K.view((0, nt), (nf, nf)).clone_owned();
    let mut x = DVector::<f64>::zeros(nt);
    let mut f_true = DVector::<f64>::from_element(nf, 1e-3);
    let mut f_model = DVector::<f64>::zeros(nf);
    let delay_steps: Vec<usize> =
        (0..nf).map(|c| ((vehicles[c / 3].delay + if c == k { extra } else { 0.0 }) / h).round() as usize).collect();
    let mut buffers: Vec<std::collections::VecDeque<f64>> =
        delay_steps.iter().map(|&n| std::collections::VecDeque::from(vec![0.0; n])).collect();
    let steps = (duration / h).round() as usize;
    let (mut early, mut late) = (0.0, 0.0);
    for i in 0..steps {
        let cmd = -(&Kx * &x) - &KF * &f_model;
        for c in 0..nf {
            let sent = if c == k { gain * cmd[c] } else { cmd[c] };
            buffers[c].push_back(sent);
            let arrived = buffers[c].pop_front().unwrap_or(sent);
            let tau = vehicles[c / 3].tau.max(h);
            f_true[c] += h * (arrived - f_true[c]) / tau;
            f_model[c] += h * (cmd[c] - f_model[c]) / model_lags[c / 3].max(h);
        }
        // The hose's lightly damped modes need more than Euler: RK4 on ẋ = A x + B F.
        let bf = B_F * &f_true;
        let k1 = A_T * &x + &bf;
        let k2 = A_T * (&x + &k1 * (0.5 * h)) + &bf;
        let k3 = A_T * (&x + &k2 * (0.5 * h)) + &bf;
        let k4 = A_T * (&x + &k3 * h) + &bf;
        x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        // Growth of δx_0 and δv_0 only: the link coordinates' redundant directions (ξ_i and
        // δω_i along q_i) are neutral and uncontrollable, and drift without meaning.
        let q = 4 * i / steps;
        let physical = x.rows(0, 3).norm_squared() + x.rows(nt / 2, 3).norm_squared();
        if q == 1 {
            early += physical;
        } else if q == 3 {
            late += physical;
        }
        if !x.iter().all(|v| v.is_finite()) || x.norm() > 1e6 {
            return f64::INFINITY;
        }
    }
    (late / early.max(1e-300)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_first_order_loop_with_delay_has_its_textbook_margins() {
        // l(s) = k e^{−sd} / s: crossover at ω = k, phase −90° − k d, PM = 90° − k d (in
        // degrees), delay margin π/(2k) − d; gain margin at ω₁₈₀ = π/(2d): 1/|l| = π/(2kd).
        let (k, d) = (2.0, 0.1);
        let w = sweep();
        let l: Vec<Complex<f64>> = w
            .iter()
            .map(|&w| Complex::new(k, 0.0) * (Complex::new(0.0, -w * d)).exp() / Complex::new(0.0, w))
            .collect();
        let m = channel_margin(0, 0, &w, &l);
        let pm = 90.0 - (k * d).to_degrees();
        assert!((m.phase_margin - pm).abs() < 0.5, "{m:?} against {pm}");
        assert!((m.delay_margin - (std::f64::consts::FRAC_PI_2 / k - d)).abs() < 2e-3, "{m:?}");
        assert!((m.gain_margin - std::f64::consts::PI / (2.0 * k * d)).abs() < 0.05, "{m:?}");
    }
}
