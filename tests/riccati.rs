//! Riccati solvers against independent solutions: a tight adaptive Dormand–Prince
//! integration of the matrix ODE, the one-shot Davison–Maki formula, and CARE residuals.
#![allow(non_snake_case)]

mod common;

use nalgebra::{DMatrix, dmatrix};
use skyhose::control::{care, solve_time_invariant, solve_time_invariant_doubling, solve_time_varying};
use skyhose::linearize::{linearize, reduce};

/// −Ṗ = Q + AᵀP + PA − P B R⁻¹ Bᵀ P.
fn rhs(A: &DMatrix<f64>, B: &DMatrix<f64>, Q: &DMatrix<f64>, R: &DMatrix<f64>, P: &DMatrix<f64>) -> DMatrix<f64> {
    let S = B * R.clone().try_inverse().unwrap() * B.transpose();
    Q + A.transpose() * P + P * A - P * S * P
}

/// Integrates P backwards from t1 to t0 with adaptive Dormand–Prince 5(4), rtol = atol = tol.
fn dopri_backwards(
    system: &dyn Fn(f64) -> (DMatrix<f64>, DMatrix<f64>),
    Q: &DMatrix<f64>,
    R: &DMatrix<f64>,
    P_T: &DMatrix<f64>,
    t1: f64,
    t0: f64,
    tol: f64,
) -> DMatrix<f64> {
    const C: [f64; 7] = [0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0];
    const A: [[f64; 6]; 7] = [
        [0.0; 6],
        [0.2, 0.0, 0.0, 0.0, 0.0, 0.0],
        [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
        [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
        [19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0, 0.0, 0.0],
        [9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0, 0.0],
        [35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0],
    ];
    const E: [f64; 7] =
        [71.0 / 57600.0, 0.0, -71.0 / 16695.0, 71.0 / 1920.0, -17253.0 / 339200.0, 22.0 / 525.0, -1.0 / 40.0];
    let f = |s: f64, P: &DMatrix<f64>| {
        let (a, b) = system(t1 - s);
        rhs(&a, &b, Q, R, P)
    };
    let (mut s, end, mut h, mut P): (f64, f64, f64, DMatrix<f64>) = (0.0, t1 - t0, 1e-3, P_T.clone());
    while s < end {
        h = h.min(end - s);
        let mut k: Vec<DMatrix<f64>> = Vec::with_capacity(7);
        for i in 0..7 {
            let mut y = P.clone();
            for j in 0..i {
                y += &k[j] * (A[i][j] * h);
            }
            k.push(f(s + C[i] * h, &y));
        }
        let mut next = P.clone();
        let mut err = DMatrix::zeros(P.nrows(), P.ncols());
        for i in 0..6 {
            next += &k[i] * (A[6][i] * h);
        }
        for i in 0..7 {
            err += &k[i] * (E[i] * h);
        }
        let scale = tol * (1.0 + next.amax());
        let ratio = err.amax() / scale;
        if ratio <= 1.0 {
            s += h;
            P = next;
        }
        h *= (0.9 * ratio.max(1e-10).powf(-0.2)).clamp(0.2, 5.0);
    }
    P
}

fn rel(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    (a - b).norm() / b.norm()
}

type Lti = (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>);

fn small_lti() -> Lti {
    let A = dmatrix![0.0, 1.0, 0.0; -4.0, -0.1, 1.0; 0.0, 0.0, -0.5];
    let B = dmatrix![0.0, 0.0; 1.0, 0.0; 0.2, 1.0];
    let Q = DMatrix::from_diagonal(&nalgebra::dvector![1.0, 0.5, 0.2]);
    let R = dmatrix![0.3, 0.05; 0.05, 0.2];
    let P_T = DMatrix::identity(3, 3) * 0.01;
    (A, B, Q, R, P_T)
}

#[test]
fn time_invariant_sweep_matches_adaptive_integration_and_davison_maki() {
    let (A, B, Q, R, P_T) = small_lti();
    let T = 5.0;
    let schedule = solve_time_invariant(&A, &B, &Q, &R, &P_T, T, 0.05).unwrap();
    let R_inv_Bt = R.clone().try_inverse().unwrap() * B.transpose();
    for t in [0.0, 2.5, 4.0] {
        let P_ref = dopri_backwards(&|_| (A.clone(), B.clone()), &Q, &R, &P_T, T, t, 1e-12);
        let K_ref = &R_inv_Bt * &P_ref;
        let e = rel(&schedule.gain(t), &K_ref);
        // One-shot Davison–Maki: P(t) = (Φ21 + Φ22 P_T)(Φ11 + Φ12 P_T)^-1, Φ = exp(−H (T − t)).
        let n = 3;
        let S = &B * &R_inv_Bt;
        let mut H = DMatrix::zeros(6, 6);
        H.view_mut((0, 0), (n, n)).copy_from(&A);
        H.view_mut((0, n), (n, n)).copy_from(&(-&S));
        H.view_mut((n, 0), (n, n)).copy_from(&(-&Q));
        H.view_mut((n, n), (n, n)).copy_from(&(-A.transpose()));
        let Phi = (H * (-(T - t))).exp();
        let X = Phi.view((0, 0), (n, n)) + Phi.view((0, n), (n, n)) * &P_T;
        let Y = Phi.view((n, 0), (n, n)) + Phi.view((n, n), (n, n)) * &P_T;
        let P_dm = Y * X.try_inverse().unwrap();
        eprintln!("t = {t}: K vs adaptive {e:.2e}; Davison-Maki vs adaptive {:.2e}", rel(&P_dm, &P_ref));
        assert!(e <= 1e-7, "{e:e}");
        assert!(rel(&P_dm, &P_ref) <= 1e-7);
    }
}

/// The doubling's P(0) against an adaptive integration of the Riccati equation (an
/// independent method), with a terminal weight and horizons that are not a power of two
/// steps (the doubling's step is then shorter than asked for).
#[test]
fn doubling_matches_adaptive_integration() {
    let (A, B, Q, R, P_T) = small_lti();
    let R_inv_Bt = R.clone().try_inverse().unwrap() * B.transpose();
    for (T, step) in [(0.3, 0.5), (5.0, 0.05), (7.3, 0.4), (40.0, 0.5)] {
        let P_ref = dopri_backwards(&|_| (A.clone(), B.clone()), &Q, &R, &P_T, T, 0.0, 1e-12);
        let (K, P) = solve_time_invariant_doubling(&A, &B, &Q, &R, &P_T, T, step).unwrap();
        let (eP, eK) = (rel(&P, &P_ref), rel(&K, &(&R_inv_Bt * &P_ref)));
        eprintln!("T = {T}, step {step}: P vs adaptive {eP:.2e}, K {eK:.2e}");
        assert!(eP <= 1e-8 && eK <= 1e-8, "{T} {step}: {eP:e} {eK:e}");
    }
}

#[test]
fn time_varying_sweep_matches_adaptive_integration() {
    let system = |t: f64| {
        let A = dmatrix![0.0, 1.0; -(1.0 + 0.5 * t.sin()), -0.1];
        let B = dmatrix![0.0; 1.0 + 0.3 * t.cos()];
        (A, B)
    };
    let Q = DMatrix::identity(2, 2);
    let R = dmatrix![0.5];
    let P_T = DMatrix::identity(2, 2) * 0.1;
    let schedule = solve_time_varying(system, &Q, &R, &P_T, (0.0, 6.0), 0.01, |_| {}).unwrap();
    for t in [0.0, 3.0, 5.5] {
        let P_ref = dopri_backwards(&system, &Q, &R, &P_T, 6.0, t, 1e-12);
        let K_ref = R.clone().try_inverse().unwrap() * system(t).1.transpose() * &P_ref;
        let e = rel(&schedule.gain(t), &K_ref);
        eprintln!("time-varying, t = {t}: K relative error {e:.2e}");
        assert!(e <= 1e-7, "{e:e}");
    }
}

#[test]
fn long_horizons_converge_to_the_care_solution() {
    let (A, B, Q, R, P_T) = small_lti();
    let P = care(&A, &B, &Q, &R).unwrap();
    let residual =
        (A.transpose() * &P + &P * &A - &P * &B * R.clone().try_inverse().unwrap() * B.transpose() * &P + &Q).norm();
    assert!(residual < 1e-10, "{residual:e}");
    let long = solve_time_invariant(&A, &B, &Q, &R, &P_T, 60.0, 0.1).unwrap();
    let e = rel(&long.P_first, &P);
    eprintln!("small system: |P(0; T = 60) - P_care| / |P_care| = {e:.2e}");
    assert!(e < 1e-9, "{e:e}");
}

#[test]
fn the_reduced_setpoint_system_has_a_care_solution_the_sweep_approaches() {
    let sc = common::scenario("setpoint-2quad");
    let p = &sc.system;
    let d = sc.trajectory.as_ref().unwrap().sample(p, 0.0).unwrap();
    let r = reduce(&linearize(p, &d), &d, None);
    let nz = r.A.nrows();
    let Q = DMatrix::identity(nz, nz);
    let R = DMatrix::identity(r.B.ncols(), r.B.ncols()) * 0.2;
    let P = care(&r.A, &r.B, &Q, &R).unwrap();
    let closed = &r.A - &r.B * R.clone().try_inverse().unwrap() * r.B.transpose() * &P;
    let max_re = closed.complex_eigenvalues().iter().map(|l| l.re).fold(f64::NEG_INFINITY, f64::max);
    eprintln!("setpoint-2quad reduced: CARE closed loop max Re(lambda) = {max_re:.3e}");
    assert!(max_re < 0.0);
    let mut last = f64::INFINITY;
    for horizon in [10.0, 40.0, 160.0] {
        let s = solve_time_invariant(&r.A, &r.B, &Q, &R, &(DMatrix::identity(nz, nz) * 0.01), horizon, 0.05).unwrap();
        let e = rel(&s.P_first, &P);
        eprintln!("  horizon {horizon} s: |P(0) - P_care| / |P_care| = {e:.2e}");
        assert!(e < last || e < 1e-9);
        last = e;
    }
    assert!(last < 1e-6, "{last:e}");
}

/// The cascade's design sweep (exact Hamiltonian steps) gives the same 25 s gain at its
/// design step (`DESIGN_STEP`, 0.5 s) as at 0.1 s: the step only trades round-off (the
/// step matrix grows as e^{λ dt}) for the number of steps. Coarse and fine weights, the
/// paper's systems and the 10 m hose.
#[test]
fn the_cascade_gain_is_the_same_at_its_coarse_design_step() {
    use nalgebra::DVector;
    use skyhose::control::cascade::{ATTITUDE_LAG, lagged_system};
    for name in ["setpoint-2quad", "setpoint-3quad", "hose-10m-4quad"] {
        let sc = common::scenario(name);
        let p = &sc.system;
        let d = sc.trajectory.as_ref().unwrap().sample(p, 0.0).unwrap();
        let (A, B) = lagged_system(p, &d, &vec![ATTITUDE_LAG; p.n_q()]);
        let (n, nf) = (A.nrows(), B.ncols());
        let nt = n - nf;
        for (label, w) in [
            ("coarse", skyhose::service::core::service_weights(p)),
            ("fine 6400", skyhose::service::core::fine_weights(p, 6400.0)),
        ] {
            let mut q = DVector::zeros(n);
            q.rows_mut(0, nt).copy_from(&w);
            let Q = DMatrix::from_diagonal(&q);
            let R = DMatrix::identity(nf, nf) * 5.0;
            let PT = DMatrix::identity(n, n) * 0.01;
            let gain = |dt: f64| {
                let t = std::time::Instant::now();
                let k = solve_time_invariant(&A, &B, &Q, &R, &PT, 25.0, dt).unwrap().gain(0.0);
                (k, t.elapsed().as_secs_f64() * 1e3)
            };
            let (k1, t1) = gain(0.1);
            let t = std::time::Instant::now();
            let (kd, _) = solve_time_invariant_doubling(&A, &B, &Q, &R, &PT, 25.0, 0.5).unwrap();
            let td = t.elapsed().as_secs_f64() * 1e3;
            let rel_d = (&kd - &k1).norm() / k1.norm();
            eprintln!("{name} {label}: doubling: relative gain difference {rel_d:.1e}; {t1:.0} -> {td:.0} ms");
            assert!(rel_d < 1e-9, "{name} {label} doubling: {rel_d:e}");
            for dt in [skyhose::control::cascade::DESIGN_STEP, 1.0] {
                let (k2, t2) = gain(dt);
                let rel = (&k2 - &k1).norm() / k1.norm();
                eprintln!("{name} {label}: step {dt} s: relative gain difference {rel:.1e}; {t1:.0} -> {t2:.0} ms");
                assert!(rel < 1e-9, "{name} {label} at {dt}: {rel:e}");
            }
        }
    }
}

/// The doubling at the size its speed is for: the 30 m hose under 6 vehicles (n_aug = 384),
/// coarse and fine weights, against the 0.5 s sweep the service used before it. Measured:
/// 6.6e-11 and 2.5e-11, in 0.5 s against 1.7 s each (the 50 m hose: 1.7e-10 and 7.1e-11).
#[test]
fn the_doubling_gives_the_sweeps_gain_on_the_30_m_hose() {
    use nalgebra::DVector;
    use skyhose::control::cascade::{ATTITUDE_LAG, lagged_system};
    let sc = common::scenario("hose-30m-6quad");
    let p = &sc.system;
    let d = sc.trajectory.as_ref().unwrap().sample(p, 0.0).unwrap();
    let (A, B) = lagged_system(p, &d, &vec![ATTITUDE_LAG; p.n_q()]);
    let (n, nf) = (A.nrows(), B.ncols());
    for w in [skyhose::service::core::service_weights(p), skyhose::service::core::fine_weights(p, 6400.0)] {
        let mut q = DVector::zeros(n);
        q.rows_mut(0, n - nf).copy_from(&w);
        let Q = DMatrix::from_diagonal(&q);
        let R = DMatrix::identity(nf, nf) * 5.0;
        let PT = DMatrix::identity(n, n) * 0.01;
        let sweep = solve_time_invariant(&A, &B, &Q, &R, &PT, 25.0, 0.5).unwrap().gain(0.0);
        let (doubled, _) = solve_time_invariant_doubling(&A, &B, &Q, &R, &PT, 25.0, 0.5).unwrap();
        let rel = (&doubled - &sweep).norm() / sweep.norm();
        eprintln!("30 m hose: doubling against the sweep {rel:.1e}");
        assert!(rel < 1e-9, "{rel:e}");
    }
}
