//! The closed-loop floor: the steady error covariance of plant + filter + controller for the
//! configured sensor noise, so that a flown error can be read against what the loop can
//! achieve at all (issue 18, item 4).
//!
//! About a held formation the reduced linearised plant (module `linearize::reduced`),
//! sampled at the telemetry period Δ, is z_{k+1} = A_d z_k + B_d u_k (the simulated plant
//! has no process noise: its noise is the sensors'), measured as y_k = C z_k + v_k with
//! v_k ~ N(0, R) (every vehicle's sensors, module `measurement`). The filter is the
//! steady Kalman filter of that model under its own process noise (the EKF's, [`ProcessNoise`]):
//! prior covariance P⁻ from the filtering Riccati equation, gain L = P⁻Cᵀ(C P⁻Cᵀ + R)⁻¹. The
//! law is u = −K T ẑ⁺ (K the controller's gain on the full error state, T: z → δx). With
//! e⁻ = z − ẑ⁻, the joint loop is
//!
//! z_{k+1} = (A_d − B_d K T) z_k + B_d K T (I − L C) e⁻_k − B_d K T L v_k,
//! e⁻_{k+1} = A_d (I − L C) e⁻_k − A_d L v_k,
//!
//! whose steady covariance Σ solves the discrete Lyapunov equation Σ = F Σ Fᵀ + G R Gᵀ.
//! Measurement latency is not modelled (the filter re-propagates late data; its cost is a
//! prediction over the latency that this floor omits).
#![allow(non_snake_case)]

use nalgebra::DMatrix;

use super::ekf::{ProcessNoise, expm};
use super::measurement::{Measurement, SensorNoise};
use super::observability::SensorKind;
use crate::flatness::FlatSample;
use crate::linearize::{Layout, ZLayout, linearize, reduce};
use crate::model::SystemParams;

/// The floor's figures.
#[derive(Debug, Clone, PartialEq)]
pub struct Floor {
    /// RMS ‖x_0 − x_0d‖ of the closed loop \[m\].
    pub x0_rms: f64,
    /// RMS ‖x̂_0 − x_0‖ of the filter (posterior) \[m\].
    pub x0_estimate_rms: f64,
    /// RMS link-direction estimate error over the links (posterior) \[deg\].
    pub link_estimate_rms_deg: f64,
    /// RMS thrust correction |δf_j| of the most active vehicle \[N\] (the gain acting on
    /// the estimate's noise).
    pub thrust_rms: f64,
    /// RMS moment correction ‖δM_j‖ of the most active vehicle \[N m\].
    pub moment_rms: f64,
    /// RMS of the most active single moment axis \[N m\] (the limits are per axis).
    pub moment_axis_rms: f64,
    /// Spectral radius of the joint loop (below 1: stable).
    pub spectral_radius: f64,
}

/// Why no floor.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FloorError {
    /// K's shape does not match the system.
    #[error("the gain is {0}x{1}, the system needs {2}x{3}")]
    Shape(usize, usize, usize, usize),
    /// The filtering Riccati equation did not converge (a mode neither observed nor stable).
    #[error("the filter's Riccati equation did not converge")]
    Filter,
    /// The joint loop is unstable: no steady covariance.
    #[error("the closed loop of plant, filter and gain is unstable (spectral radius {0:.4})")]
    Unstable(String),
}

/// The floor about the held formation `d` with gain `K` (n_u × n_x), every vehicle sending
/// `sensors` with `noise` every `period` \[s\], the filter assuming `process`.
pub fn closed_loop_floor(
    p: &SystemParams,
    d: &FlatSample,
    K: &DMatrix<f64>,
    sensors: &[SensorKind],
    noise: &SensorNoise,
    process: &ProcessNoise,
    period: f64,
) -> Result<Floor, FloorError> {
    let L = Layout::of(p);
    if K.nrows() != L.nu() || K.ncols() != L.nx() {
        return Err(FloorError::Shape(K.nrows(), K.ncols(), L.nu(), L.nx()));
    }
    let lin = linearize(p, d);
    let red = reduce(&lin, d, None);
    let nz = red.A.nrows();
    let (Ad, Bd) = discretise(&red.A, &red.B, period);
    let (C, Rdiag) = measurements(p, d, &lin.A, &red.T, sensors, noise);
    let Qd = process_noise(p, process, period);
    let P = filter_riccati(&Ad, &C, &Rdiag, &Qd).ok_or(FloorError::Filter)?;
    let R = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&Rdiag));
    let S = &C * &P * C.transpose() + &R;
    let S_inv = S.try_inverse().ok_or(FloorError::Filter)?;
    let Lg = &P * C.transpose() * S_inv;
    let I = DMatrix::<f64>::identity(nz, nz);
    let ImLC = &I - &Lg * &C;
    let Kz = K * &red.T;
    let BK = &Bd * &Kz;
    let mut F = DMatrix::zeros(2 * nz, 2 * nz);
    F.view_mut((0, 0), (nz, nz)).copy_from(&(&Ad - &BK));
    F.view_mut((0, nz), (nz, nz)).copy_from(&(&BK * &ImLC));
    F.view_mut((nz, nz), (nz, nz)).copy_from(&(&Ad * &ImLC));
    let mut G = DMatrix::zeros(2 * nz, C.nrows());
    G.view_mut((0, 0), (nz, C.nrows())).copy_from(&(-(&BK * &Lg)));
    G.view_mut((nz, 0), (nz, C.nrows())).copy_from(&(-(&Ad * &Lg)));
    let rho = spectral_radius(&F);
    if rho.is_nan() || rho >= 1.0 {
        return Err(FloorError::Unstable(format!("{rho}")));
    }
    let W = &G * &R * G.transpose();
    let Sigma = lyapunov(&F, &W).ok_or_else(|| FloorError::Unstable(format!("{rho}")))?;
    let z = ZLayout::of(&L);
    let trace = |M: &DMatrix<f64>, at: usize, len: usize| (at..at + len).map(|k| M[(k, k)]).sum::<f64>();
    let P_post = &ImLC * &P;
    let links = (1..=p.n()).map(|i| trace(&P_post, z.zeta(i), 2)).sum::<f64>() / p.n().max(1) as f64;
    // u = −K T ẑ⁺, ẑ⁺ = z − (I − LC) e⁻ + L v (v independent of the joint state).
    let mut M = DMatrix::zeros(nz, 2 * nz);
    M.view_mut((0, 0), (nz, nz)).copy_from(&I);
    M.view_mut((0, nz), (nz, nz)).copy_from(&(-&ImLC));
    let estimate = &M * &Sigma * M.transpose() + &Lg * &R * Lg.transpose();
    let U = &Kz * estimate * Kz.transpose();
    let most = |at: &dyn Fn(usize) -> usize, len: usize| {
        (0..p.n_q()).map(|j| trace(&U, at(j), len)).fold(0.0, f64::max).sqrt()
    };
    Ok(Floor {
        thrust_rms: most(&|j| L.df(j), 1),
        moment_rms: most(&|j| L.dM(j), 3),
        moment_axis_rms: (0..p.n_q())
            .flat_map(|j| (0..3).map(move |a| L.dM(j) + a))
            .map(|k| U[(k, k)])
            .fold(0.0, f64::max)
            .sqrt(),
        x0_rms: trace(&Sigma, z.dx0(), 3).sqrt(),
        x0_estimate_rms: trace(&P_post, z.dx0(), 3).sqrt(),
        link_estimate_rms_deg: links.sqrt().to_degrees(),
        spectral_radius: rho,
    })
}

/// Zero-order-hold discretisation: (e^{AΔ}, ∫₀^Δ e^{As} ds B).
fn discretise(A: &DMatrix<f64>, B: &DMatrix<f64>, dt: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let (n, m) = (A.nrows(), B.ncols());
    let mut M = DMatrix::zeros(n + m, n + m);
    M.view_mut((0, 0), (n, n)).copy_from(&(A * dt));
    M.view_mut((0, n), (n, m)).copy_from(&(B * dt));
    let E = expm(&M);
    (E.view((0, 0), (n, n)).into_owned(), E.view((0, n), (n, m)).into_owned())
}

/// C (in z) and R's diagonal for every vehicle's `sensors`.
fn measurements(
    p: &SystemParams,
    d: &FlatSample,
    A: &DMatrix<f64>,
    T: &DMatrix<f64>,
    sensors: &[SensorKind],
    noise: &SensorNoise,
) -> (DMatrix<f64>, Vec<f64>) {
    let mut rows: Vec<DMatrix<f64>> = Vec::new();
    let mut r = Vec::new();
    for j in 0..p.n_q() {
        for s in sensors {
            let m = Measurement { t: d.t, quad: j, observation: s.observation() };
            let (_, H) = m.model(p, d, A);
            r.extend(std::iter::repeat_n(m.sigma(noise).powi(2), H.nrows()));
            rows.push(H * T);
        }
    }
    let nz = T.ncols();
    let mut C = DMatrix::zeros(r.len(), nz);
    let mut at = 0;
    for H in rows {
        C.view_mut((at, 0), (H.nrows(), nz)).copy_from(&H);
        at += H.nrows();
    }
    (C, r)
}

/// The EKF's process noise over one period (its `add_process_noise`, without disturbances).
fn process_noise(p: &SystemParams, q: &ProcessNoise, dt: f64) -> DMatrix<f64> {
    let nz = ZLayout::of(&Layout::of(p)).nz();
    let mut Q = DMatrix::zeros(nz, nz);
    let cfg = super::EkfConfig { process: *q, disturbance: None, ..Default::default() };
    super::ekf::add_process_noise(p, &cfg, &mut Q, dt);
    Q
}

/// The prior covariance of the steady Kalman filter,
/// P = A P Aᵀ − A P Cᵀ (C P Cᵀ + R)⁻¹ C P Aᵀ + Q,
/// by the structure-preserving doubling algorithm (the control form's dual:
/// A_0 = Aᵀ, G_0 = Cᵀ R⁻¹ C, H_0 = Q; H_k → P quadratically). None if it does not converge.
pub fn filter_riccati(A: &DMatrix<f64>, C: &DMatrix<f64>, R: &[f64], Q: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = A.nrows();
    let I = DMatrix::<f64>::identity(n, n);
    let mut Ak = A.transpose();
    let mut Gk = DMatrix::zeros(n, n);
    for (row, r) in C.row_iter().zip(R) {
        Gk += row.transpose() * row / *r;
    }
    let mut Hk = Q.clone();
    for _ in 0..60 {
        let W = (&I + &Gk * &Hk).try_inverse()?;
        let WA = &W * &Ak;
        let A_next = &Ak * &WA;
        let G_next = &Gk + &Ak * &W * &Gk * Ak.transpose();
        let H_next = &Hk + Ak.transpose() * &Hk * &WA;
        let change = (&H_next - &Hk).norm() / H_next.norm().max(1e-300);
        (Ak, Gk, Hk) = (A_next, G_next, H_next);
        if !Hk.iter().all(|v| v.is_finite()) {
            return None;
        }
        if change < 1e-13 {
            return Some((&Hk + Hk.transpose()) * 0.5);
        }
    }
    None
}

/// Σ = F Σ Fᵀ + W by Smith's doubling (Σ = Σ_k F^k W F^kᵀ); None if it does not converge
/// (ρ(F) ≥ 1).
pub fn lyapunov(F: &DMatrix<f64>, W: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let mut A = F.clone();
    let mut X = W.clone();
    for _ in 0..64 {
        let step = &A * &X * A.transpose();
        X += &step;
        A = &A * &A;
        if !X.iter().all(|v| v.is_finite()) {
            return None;
        }
        // Converged only when F^(2^k) has gone to 0 too (a growing F can give a small step).
        if step.norm() <= 1e-15 * X.norm() && A.norm() < 1e-12 {
            return Some((&X + X.transpose()) * 0.5);
        }
    }
    None
}

/// ρ(F) = max |λ(F)| by Gelfand's formula, ρ = lim ‖F^k‖^{1/k}, on k = 2^16 by repeated
/// squaring with the scale kept in a logarithm: the estimate is within a factor
/// (‖V‖‖V⁻¹‖)^{2^-16} of ρ (V the eigenvectors), one part in 10⁴ for a condition number of
/// 10³ and below. (nalgebra's Schur iteration has no iteration cap and was seen not to
/// return on these loops.)
pub fn spectral_radius(F: &DMatrix<f64>) -> f64 {
    const SQUARINGS: i32 = 16;
    let mut A = F.clone();
    let mut log_norm = 0.0;
    for _ in 0..SQUARINGS {
        let n = A.norm();
        if n == 0.0 || !n.is_finite() {
            return if n == 0.0 { 0.0 } else { f64::INFINITY };
        }
        A /= n;
        log_norm = 2.0 * (log_norm + n.ln());
        A = &A * &A;
    }
    let n = A.norm();
    if n == 0.0 {
        return 0.0;
    }
    ((log_norm + n.ln()) / 2f64.powi(SQUARINGS)).exp()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m(rows: usize, cols: usize, v: &[f64]) -> DMatrix<f64> {
        DMatrix::from_row_slice(rows, cols, v)
    }

    #[test]
    fn spectral_radius_matches_known_spectra() {
        let (c, s) = (0.3f64.cos(), 0.3f64.sin());
        assert!((spectral_radius(&(m(2, 2, &[c, -s, s, c]) * 0.9)) - 0.9).abs() < 1e-4);
        assert!((spectral_radius(&m(2, 2, &[1.2, 5.0, 0.0, 0.3])) - 1.2).abs() < 1e-3);
        // A Jordan block: the polynomial growth costs only k^(1/k).
        assert!((spectral_radius(&m(2, 2, &[0.5, 1.0, 0.0, 0.5])) - 0.5).abs() < 1e-3);
        assert_eq!(spectral_radius(&DMatrix::zeros(3, 3)), 0.0);
    }

    /// P from the doubling equals the limit of the plain Riccati recursion.
    #[test]
    fn filter_riccati_is_the_recursions_fixed_point() {
        let A = m(3, 3, &[1.05, 0.1, 0.0, 0.0, 0.9, 0.2, 0.1, 0.0, 0.7]);
        let C = m(1, 3, &[1.0, 0.0, 0.5]);
        let R = [0.04];
        let Q = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&[0.01, 0.02, 0.005]));
        let P = filter_riccati(&A, &C, &R, &Q).expect("detectable");
        let mut X = Q.clone();
        for _ in 0..5000 {
            let S = (&C * &X * C.transpose())[(0, 0)] + R[0];
            X = &A * &X * A.transpose() - &A * &X * C.transpose() * (&C * &X * A.transpose()) / S + &Q;
        }
        assert!((&P - &X).norm() < 1e-10 * X.norm(), "{P} vs {X}");
    }

    /// Σ from Smith's doubling equals the series Σ_k F^k W F^kᵀ, and is None when unstable.
    #[test]
    fn lyapunov_sums_the_series() {
        let F = m(2, 2, &[0.8, 0.3, -0.2, 0.6]);
        let W = m(2, 2, &[1.0, 0.1, 0.1, 0.5]);
        let S = lyapunov(&F, &W).expect("stable");
        let (mut X, mut Fk) = (DMatrix::zeros(2, 2), DMatrix::identity(2, 2));
        for _ in 0..2000 {
            X += &Fk * &W * Fk.transpose();
            Fk = &Fk * &F;
        }
        assert!((&S - &X).norm() < 1e-12 * X.norm());
        let bad = lyapunov(&(F * 1.5), &W);
        assert!(bad.is_none(), "{bad:?}");
    }
}
