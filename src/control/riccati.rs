//! Riccati equations of the LQR: the finite-horizon differential equation
//! −Ṗ = Q − P B R⁻¹ Bᵀ P + AᵀP + PA, P(T) = P_T, and the algebraic one (CARE).
//!
//! Methods, and why:
//! - Time-invariant (A, B) (setpoints): the exact Hamiltonian step. With
//!   H = [[A, −S], [−Q, −Aᵀ]], S = B R⁻¹ Bᵀ, and Φ = exp(−H Δ) computed once,
//!   P(t − Δ) = (Φ₂₁ + Φ₂₂ P(t)) (Φ₁₁ + Φ₁₂ P(t))⁻¹ (the incremental Davison–Maki form). It is
//!   exact for any Δ, so the stiffness of the fast hose modes costs nothing; P is symmetrised
//!   after each step. Stepping stops early once P no longer changes (to [`CONVERGED`]); the
//!   schedule then holds that gain for earlier times.
//! - Time-varying A(t), B(t) (trajectories): classical RK4 on P with substeps small enough for
//!   the fastest open-loop mode (h·ρ(A) ≤ 0.5, ρ re-estimated along the way), symmetrised at
//!   every step; P S P is formed as (PB)(R⁻¹BᵀP), using the low rank of S.
//! - CARE: the matrix sign function of H with determinant scaling (Byers 1987), then
//!   P from [W₁₂; W₂₂ + I] P = −[W₁₁ + I; W₂₁] in the least-squares sense.
#![allow(non_snake_case)]

use nalgebra::DMatrix;

use crate::math::expm::expm_precise;
use crate::math::is_finite;

/// Relative change of P per step below which the backward sweep has converged.
pub const CONVERGED: f64 = 1e-13;
/// Maximum sign-function iterations.
const SIGN_ITERATIONS: usize = 100;
/// Sign-function convergence tolerance (relative change).
const SIGN_TOLERANCE: f64 = 1e-13;
/// RK4 substep bound for time-varying sweeps: h ρ(A) ≤ this.
const RK4_H_RHO: f64 = 0.5;
/// Grid steps between re-estimates of ρ(A) along a time-varying sweep (the largest seen is
/// kept).
const RHO_REFRESH: usize = 100;

/// A numeric outcome of a Riccati solve that is not a solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RiccatiStatus {
    /// R is not positive definite or a linear solve was singular.
    Singular,
    /// The iteration did not converge (for CARE: the pair is not stabilisable or detectable,
    /// eigenvalues of H on or near the imaginary axis).
    NotConverged,
    /// The solution became non-finite.
    Diverged,
}

/// A gain schedule K(t) = R⁻¹ B(t)ᵀ P(t) on a time grid, linearly interpolated, held constant
/// beyond its ends.
#[derive(Debug, Clone, PartialEq)]
pub struct GainSchedule {
    times: Vec<f64>,
    gains: Vec<DMatrix<f64>>,
    /// P at the earliest grid time (for comparisons and diagnostics).
    pub P_first: DMatrix<f64>,
}

impl GainSchedule {
    /// A constant gain.
    pub fn constant(K: DMatrix<f64>, P: DMatrix<f64>) -> Self {
        Self { times: vec![0.0], gains: vec![K], P_first: P }
    }
    /// The grid.
    pub fn times(&self) -> &[f64] {
        &self.times
    }
    /// Writes K(t) into `out` (n_u × n_x).
    pub fn gain_into(&self, t: f64, out: &mut DMatrix<f64>) {
        let n = self.times.len();
        if n == 1 || t <= self.times[0] {
            out.copy_from(&self.gains[0]);
            return;
        }
        if t >= self.times[n - 1] {
            out.copy_from(&self.gains[n - 1]);
            return;
        }
        let k = self.times.partition_point(|&s| s <= t) - 1;
        let w = (t - self.times[k]) / (self.times[k + 1] - self.times[k]);
        for ((o, a), b) in out.iter_mut().zip(self.gains[k].iter()).zip(self.gains[k + 1].iter()) {
            *o = a + w * (b - a);
        }
    }
    /// K(t).
    pub fn gain(&self, t: f64) -> DMatrix<f64> {
        let mut out = self.gains[0].clone();
        self.gain_into(t, &mut out);
        out
    }
}

fn symmetrize(P: &mut DMatrix<f64>) {
    let t = P.transpose();
    *P += t;
    *P *= 0.5;
}

fn hamiltonian(A: &DMatrix<f64>, S: &DMatrix<f64>, Q: &DMatrix<f64>) -> DMatrix<f64> {
    let n = A.nrows();
    let mut H = DMatrix::zeros(2 * n, 2 * n);
    H.view_mut((0, 0), (n, n)).copy_from(A);
    H.view_mut((0, n), (n, n)).copy_from(&(-S));
    H.view_mut((n, 0), (n, n)).copy_from(&(-Q));
    H.view_mut((n, n), (n, n)).copy_from(&(-A.transpose()));
    H
}

fn input_weights(B: &DMatrix<f64>, R: &DMatrix<f64>) -> Result<(DMatrix<f64>, DMatrix<f64>), RiccatiStatus> {
    let R_inv = R.clone().cholesky().ok_or(RiccatiStatus::Singular)?.inverse();
    let R_inv_Bt = &R_inv * B.transpose();
    Ok((B * &R_inv_Bt, R_inv_Bt))
}

/// Finite-horizon LQR for time-invariant (A, B) on [0, horizon], K stored every `dt`.
pub fn solve_time_invariant(
    A: &DMatrix<f64>,
    B: &DMatrix<f64>,
    Q: &DMatrix<f64>,
    R: &DMatrix<f64>,
    P_T: &DMatrix<f64>,
    horizon: f64,
    dt: f64,
) -> Result<GainSchedule, RiccatiStatus> {
    let n = A.nrows();
    let (S, R_inv_Bt) = input_weights(B, R)?;
    let Phi = (hamiltonian(A, &S, Q) * (-dt)).exp();
    let (P11, P12) = (Phi.view((0, 0), (n, n)).into_owned(), Phi.view((0, n), (n, n)).into_owned());
    let (P21, P22) = (Phi.view((n, 0), (n, n)).into_owned(), Phi.view((n, n), (n, n)).into_owned());
    let steps = (horizon / dt).round() as usize;
    let mut P = P_T.clone();
    let mut times = vec![horizon];
    let mut gains = vec![&R_inv_Bt * &P];
    for k in 1..=steps {
        let X = &P11 + &P12 * &P;
        let Y = &P21 + &P22 * &P;
        // P_new = Y X⁻¹  ⇔  Xᵀ P_newᵀ = Yᵀ.
        let mut next = X.transpose().lu().solve(&Y.transpose()).ok_or(RiccatiStatus::Singular)?.transpose();
        symmetrize(&mut next);
        if !next.iter().all(|v| v.is_finite()) {
            return Err(RiccatiStatus::Diverged);
        }
        let change = (&next - &P).norm() / next.norm().max(1e-300);
        P = next;
        times.push(horizon - k as f64 * dt);
        gains.push(&R_inv_Bt * &P);
        if change < CONVERGED {
            break;
        }
    }
    times.reverse();
    gains.reverse();
    Ok(GainSchedule { times, gains, P_first: P })
}

/// The largest number of doublings [`solve_time_invariant_doubling`] takes (2³⁰ steps).
const MAX_DOUBLINGS: u32 = 30;

/// P(0) and K(0) of the same finite-horizon problem as [`solve_time_invariant`], without the
/// schedule: the structure-preserving doubling of the exact Hamiltonian step. With
/// Φ = exp(−H h), h = horizon / 2^k ≤ `step`, one step P ↦ (Φ₂₁ + Φ₂₂ P)(Φ₁₁ + Φ₁₂ P)⁻¹ is
/// P ↦ H₀ + A₀ᵀ P (I + G₀ P)⁻¹ A₀ with A₀ = Φ₁₁⁻¹, G₀ = Φ₁₁⁻¹ Φ₁₂, H₀ = Φ₂₁ Φ₁₁⁻¹ (Φ is
/// symplectic, so Φ₂₂ − Φ₂₁ Φ₁₁⁻¹ Φ₁₂ = Φ₁₁⁻ᵀ, and G₀, H₀ are symmetric). Composing the
/// map with itself keeps that form:
/// W = I + G H, A' = A W⁻¹ A, G' = G + A W⁻¹ G Aᵀ, H' = H + Aᵀ H W⁻¹ A,
/// so k doublings are 2^k steps: H_k is P(0) from P(horizon) = 0, and from P_T it is
/// H_k + A_kᵀ P_T (I + G_k P_T)⁻¹ A_k. That is k inversions instead of 2^k solves, and the
/// iterates stay bounded where Φ^(2^k) would not (Chu, Fan, Lin 2005). The sweep's early
/// stop once P converges changes nothing here: past convergence every step is the identity
/// on P.
pub fn solve_time_invariant_doubling(
    A: &DMatrix<f64>,
    B: &DMatrix<f64>,
    Q: &DMatrix<f64>,
    R: &DMatrix<f64>,
    P_T: &DMatrix<f64>,
    horizon: f64,
    step: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>), RiccatiStatus> {
    let n = A.nrows();
    let (S, R_inv_Bt) = input_weights(B, R)?;
    let ratio = (horizon / step).max(1.0);
    let k = (ratio.log2().ceil().max(0.0) as u32).min(MAX_DOUBLINGS);
    let h = horizon / 2f64.powi(k as i32);
    let Phi = expm_precise(&(hamiltonian(A, &S, Q) * (-h)));
    let inv = |M: DMatrix<f64>| M.try_inverse().ok_or(RiccatiStatus::Singular);
    let mut Ak = inv(Phi.view((0, 0), (n, n)).into_owned())?;
    let mut Gk = &Ak * Phi.view((0, n), (n, n));
    let mut Hk = Phi.view((n, 0), (n, n)) * &Ak;
    symmetrize(&mut Gk);
    symmetrize(&mut Hk);
    let I = DMatrix::<f64>::identity(n, n);
    for _ in 0..k {
        let W_inv = inv(&I + &Gk * &Hk)?;
        let W_inv_A = &W_inv * &Ak;
        let W_inv_G = &W_inv * &Gk;
        let mut G_next = &Gk + &Ak * W_inv_G * Ak.transpose();
        let mut H_next = &Hk + Ak.transpose() * (&Hk * &W_inv_A);
        Ak = &Ak * W_inv_A;
        symmetrize(&mut G_next);
        symmetrize(&mut H_next);
        Gk = G_next;
        Hk = H_next;
        if !(is_finite(&Ak) && is_finite(&Gk) && is_finite(&Hk)) {
            return Err(RiccatiStatus::Diverged);
        }
    }
    // P(0) = H_k + A_kᵀ P_T (I + G_k P_T)⁻¹ A_k.
    let mut P = &Hk + Ak.transpose() * P_T * inv(&I + &Gk * P_T)? * &Ak;
    symmetrize(&mut P);
    if !is_finite(&P) {
        return Err(RiccatiStatus::Diverged);
    }
    Ok((&R_inv_Bt * &P, P))
}

/// The Riccati right-hand side −Ṗ = Q + AᵀP + PA − (PB) R⁻¹ (PB)ᵀ, using the low rank of
/// S = B R⁻¹ Bᵀ (`R_inv_Bt` = R⁻¹Bᵀ, so (PB) R⁻¹ (PB)ᵀ = (PB)(R⁻¹Bᵀ P)).
fn minus_p_dot(
    A: &DMatrix<f64>,
    B: &DMatrix<f64>,
    R_inv_Bt: &DMatrix<f64>,
    Q: &DMatrix<f64>,
    P: &DMatrix<f64>,
) -> DMatrix<f64> {
    let AtP = A.transpose() * P;
    let PB = P * B;
    let K = R_inv_Bt * P;
    Q + &AtP + AtP.transpose() - PB * K
}

/// Spectral radius of A (largest |λ|).
fn spectral_radius(A: &DMatrix<f64>) -> f64 {
    A.complex_eigenvalues().iter().map(|l| l.norm()).fold(0.0, f64::max)
}

/// Finite-horizon LQR for time-varying (A, B) = `system(t)` on [t0, t1], integrating backwards
/// from P(t1) = P_T; K stored every `dt`. `progress` receives the fraction done.
pub fn solve_time_varying(
    mut system: impl FnMut(f64) -> (DMatrix<f64>, DMatrix<f64>),
    Q: &DMatrix<f64>,
    R: &DMatrix<f64>,
    P_T: &DMatrix<f64>,
    (t0, t1): (f64, f64),
    dt: f64,
    mut progress: impl FnMut(f64),
) -> Result<GainSchedule, RiccatiStatus> {
    let steps = ((t1 - t0) / dt).round().max(1.0) as usize;
    let dt = (t1 - t0) / steps as f64;
    // (A, B, R⁻¹ Bᵀ) at a time.
    type Stage = (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>);
    let mut at = |t: f64| -> Result<Stage, RiccatiStatus> {
        let (A, B) = system(t);
        let (_, R_inv_Bt) = input_weights(&B, R)?;
        Ok((A, B, R_inv_Bt))
    };
    let mut P = P_T.clone();
    let mut here = at(t1)?;
    let mut times = vec![t1];
    let mut gains = vec![&here.2 * &P];
    let mut rho = spectral_radius(&here.0);
    for k in 0..steps {
        let t = t1 - k as f64 * dt;
        if k % RHO_REFRESH == 0 {
            rho = rho.max(spectral_radius(&here.0));
        }
        let sub = ((dt * rho / RK4_H_RHO).ceil() as usize).max(1);
        let h = dt / sub as f64;
        for s in 0..sub {
            let ts = t - s as f64 * h;
            let mid = at(ts - 0.5 * h)?;
            let next = at(ts - h)?;
            // Backwards in time: dP/d(−t) = −Ṗ.
            let k1 = minus_p_dot(&here.0, &here.1, &here.2, Q, &P);
            let k2 = minus_p_dot(&mid.0, &mid.1, &mid.2, Q, &(&P + &k1 * (0.5 * h)));
            let k3 = minus_p_dot(&mid.0, &mid.1, &mid.2, Q, &(&P + &k2 * (0.5 * h)));
            let k4 = minus_p_dot(&next.0, &next.1, &next.2, Q, &(&P + &k3 * h));
            P += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
            symmetrize(&mut P);
            here = next;
        }
        if !P.iter().all(|v| v.is_finite()) {
            return Err(RiccatiStatus::Diverged);
        }
        times.push(t - dt);
        gains.push(&here.2 * &P);
        progress((k + 1) as f64 / steps as f64);
    }
    times.reverse();
    gains.reverse();
    Ok(GainSchedule { times, gains, P_first: P })
}

/// The stabilising solution of the CARE AᵀP + PA − P B R⁻¹ Bᵀ P + Q = 0.
pub fn care(
    A: &DMatrix<f64>,
    B: &DMatrix<f64>,
    Q: &DMatrix<f64>,
    R: &DMatrix<f64>,
) -> Result<DMatrix<f64>, RiccatiStatus> {
    let n = A.nrows();
    let (S, _) = input_weights(B, R)?;
    let mut Z = hamiltonian(A, &S, Q);
    let mut converged = false;
    for _ in 0..SIGN_ITERATIONS {
        let lu = Z.clone().lu();
        // Determinant scaling c = |det Z|^(−1/2n), from the LU diagonal in logs.
        let log_det: f64 = lu.u().diagonal().iter().map(|d| d.abs().ln()).sum();
        let inv = lu.try_inverse().ok_or(RiccatiStatus::Singular)?;
        let c = (-log_det / (2 * n) as f64).exp();
        let next = (&Z * c + inv / c) * 0.5;
        let change = (&next - &Z).norm() / next.norm();
        Z = next;
        if !Z.iter().all(|v| v.is_finite()) {
            return Err(RiccatiStatus::Diverged);
        }
        if change < SIGN_TOLERANCE {
            converged = true;
            break;
        }
    }
    if !converged {
        return Err(RiccatiStatus::NotConverged);
    }
    let I = DMatrix::<f64>::identity(n, n);
    let mut lhs = DMatrix::zeros(2 * n, n);
    lhs.view_mut((0, 0), (n, n)).copy_from(&Z.view((0, n), (n, n)));
    lhs.view_mut((n, 0), (n, n)).copy_from(&(Z.view((n, n), (n, n)) + &I));
    let mut rhs = DMatrix::zeros(2 * n, n);
    rhs.view_mut((0, 0), (n, n)).copy_from(&(-(Z.view((0, 0), (n, n)) + &I)));
    rhs.view_mut((n, 0), (n, n)).copy_from(&(-Z.view((n, 0), (n, n))));
    let mut P = lhs.svd(true, true).solve(&rhs, 1e-14).map_err(|_| RiccatiStatus::Singular)?;
    symmetrize(&mut P);
    let residual = (A.transpose() * &P + &P * A - &P * &S * &P + Q).norm() / P.norm().max(1.0);
    if !residual.is_finite() || residual > 1e-6 {
        return Err(RiccatiStatus::NotConverged);
    }
    Ok(P)
}
