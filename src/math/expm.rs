//! Matrix exponentials by scaling and squaring of a Taylor polynomial, after a diagonal
//! balancing: products only, no linear solve (nalgebra's Padé exponential spends most of its
//! time in one, on the long hoses' 768 × 768 Hamiltonians).
#![allow(non_snake_case)]

use nalgebra::DMatrix;

use super::is_finite;

/// exp(M) by scaling and squaring of a 6th-order Taylor polynomial, after a diagonal
/// balancing D⁻¹MD (Parlett & Reinsch 1969; powers of two, so exact) that evens out row and
/// column norms: the error state mixes metres, radians and rates, and balancing lowers the
/// norm that decides the number of squarings. ‖X‖₁ ≤ ½ per factor keeps the truncation below
/// 3e-7, far below the process noise this is used with.
///
/// A matrix with a non-finite entry, or whose balanced norm needs more than
/// [`MAX_SQUARINGS`] squarings, has no usable exponential here: the answer is all NaN (the
/// caller's finiteness check turns it into a reset), never an endless computation.
pub fn expm(M: &DMatrix<f64>) -> DMatrix<f64> {
    scaled_and_squared(M, 0.5, |X| {
        // Paterson–Stockmeyer: Σ_{k≤6} X^k/k! = I + X + X²/2 + X³/6 + X³ (X/24 + X²/120 +
        // X³/720), three products instead of six.
        let X2 = X * X;
        let X3 = &X2 * X;
        let tail = X / 24.0 + &X2 / 120.0 + &X3 / 720.0;
        let mut E = &X3 * tail + X + &X2 / 2.0 + &X3 / 6.0;
        for k in 0..X.nrows() {
            E[(k, k)] += 1.0;
        }
        E
    })
}

/// exp(M) to the rounding of double precision, for designs (the Riccati doubling's
/// Hamiltonian step): [`expm`]'s balancing and squaring around a 19th-order Taylor
/// polynomial with ‖X‖₁ ≤ 1 per factor, where the truncation Σ_{k≥20} 1/k! is 4e-19. Seven
/// products (Paterson–Stockmeyer in blocks of four) and no solve. Unusable matrices give NaN,
/// as for [`expm`].
pub fn expm_precise(M: &DMatrix<f64>) -> DMatrix<f64> {
    scaled_and_squared(M, 1.0, |X| {
        const DEGREE: usize = 19;
        let mut c = [1.0; DEGREE + 1];
        for k in 1..=DEGREE {
            c[k] = c[k - 1] / k as f64;
        }
        let X2 = X * X;
        let X3 = &X2 * X;
        let X4 = &X3 * X;
        // B_i = c_{4i} I + c_{4i+1} X + c_{4i+2} X² + c_{4i+3} X³; p = B_0 + X⁴ (B_1 + X⁴ (…)).
        let block = |i: usize| {
            let mut B = X * c[4 * i + 1] + &X2 * c[4 * i + 2] + &X3 * c[4 * i + 3];
            for k in 0..X.nrows() {
                B[(k, k)] += c[4 * i];
            }
            B
        };
        let mut E = block(4);
        for i in (0..4).rev() {
            E = &X4 * E + block(i);
        }
        E
    })
}

/// exp(M) = D exp(B / 2^s)^(2^s) D⁻¹ with B = D⁻¹ M D balanced and s the fewest halvings
/// that bring ‖B‖₁ to `theta`, `poly` the Taylor polynomial good up to `theta`.
fn scaled_and_squared(M: &DMatrix<f64>, theta: f64, poly: impl Fn(&DMatrix<f64>) -> DMatrix<f64>) -> DMatrix<f64> {
    let n = M.nrows();
    let unusable = || DMatrix::from_element(n, M.ncols(), f64::NAN);
    if !is_finite(M) {
        return unusable();
    }
    let (B, d) = balance(M);
    let norm = B.column_iter().map(|c| c.iter().map(|v| v.abs()).sum::<f64>()).fold(0.0, f64::max);
    if !norm.is_finite() || norm > theta * 2f64.powi(MAX_SQUARINGS) {
        return unusable();
    }
    let s = if norm > theta { (norm / theta).log2().ceil() as i32 } else { 0 };
    let X = B / 2f64.powi(s);
    let mut E = poly(&X);
    for _ in 0..s {
        E = &E * &E;
    }
    // exp(M) = D exp(D⁻¹ M D) D⁻¹ (powers of two: exact).
    for (c, mut col) in E.column_iter_mut().enumerate() {
        let inv = 1.0 / d[c];
        for (v, dr) in col.iter_mut().zip(&d) {
            *v *= dr * inv;
        }
    }
    E
}

/// The most squarings [`expm`] does: ‖M‖₁ up to 2⁴⁰ ≈ 10¹²; an error-state matrix that
/// large over one step is a diverged linearisation, not a model.
pub const MAX_SQUARINGS: i32 = 40;

/// The largest scale [`balance`] gives an axis: 2^±this. exp(M) = D exp(B) D⁻¹ carries
/// exp(B)'s rounding (ε‖exp(B)‖) times up to κ(D) = 2^(2·this) into exp(M): at 2¹⁶ that is
/// ~4e-7 of ‖exp(B)‖, the truncation's size. Unbounded, entries of 1e-49 in the 10 m hose's
/// chain about its moving reference (110 states) drove D to 2^±320, and the exponential
/// overflowed to NaN on every covariance job of the move.
pub const MAX_SCALE_EXPONENT: i32 = 16;

/// Balances `M` by powers of two: returns (D⁻¹ M D, diag D). Each factor stays within
/// 2^±[`MAX_BALANCE_EXPONENT`] per sweep, and 2^±[`MAX_SCALE_EXPONENT`] in all.
fn balance(M: &DMatrix<f64>) -> (DMatrix<f64>, Vec<f64>) {
    const SWEEPS: usize = 5;
    const MAX_BALANCE_EXPONENT: usize = 64;
    let n = M.nrows();
    let mut B = M.clone();
    let mut d = vec![1.0; n];
    let mut exponent = vec![0i32; n];
    // Off-diagonal absolute row and column sums, kept up to date as rows and columns scale.
    let mut col = vec![0.0; n];
    let mut row = vec![0.0; n];
    for (c, column) in B.column_iter().enumerate() {
        for (r, v) in column.iter().enumerate() {
            if r != c {
                col[c] += v.abs();
                row[r] += v.abs();
            }
        }
    }
    for _ in 0..SWEEPS {
        let mut changed = false;
        for i in 0..n {
            let (c, r) = (col[i], row[i]);
            if c == 0.0 || r == 0.0 {
                continue;
            }
            let mut f = 1.0;
            let (mut cc, mut rr) = (c, r);
            let mut steps = 0;
            let mut e = exponent[i];
            while cc < rr / 2.0 && steps < MAX_BALANCE_EXPONENT && e < MAX_SCALE_EXPONENT {
                steps += 1;
                e += 1;
                cc *= 2.0;
                rr /= 2.0;
                f *= 2.0;
            }
            while cc > rr * 2.0 && steps < MAX_BALANCE_EXPONENT && e > -MAX_SCALE_EXPONENT {
                steps += 1;
                e -= 1;
                cc /= 2.0;
                rr *= 2.0;
                f /= 2.0;
            }
            if f != 1.0 && (cc + rr) < 0.95 * (c + r) {
                changed = true;
                exponent[i] = e;
                d[i] *= f;
                // Row i divides by f, column i multiplies by f.
                for k in 0..n {
                    if k == i {
                        continue;
                    }
                    let (a, b) = (B[(i, k)].abs(), B[(k, i)].abs());
                    B[(i, k)] /= f;
                    B[(k, i)] *= f;
                    col[k] += a / f - a;
                    row[k] += b * f - b;
                }
                col[i] = cc;
                row[i] = rr;
            }
        }
        if !changed {
            break;
        }
    }
    (B, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expm_matches_nalgebra_on_a_badly_scaled_matrix() {
        let mut M = DMatrix::<f64>::from_fn(6, 6, |r, c| ((r * 7 + c * 3) % 5) as f64 - 2.0);
        for k in 0..6 {
            M[(0, k)] *= 300.0;
            M[(k, 0)] /= 300.0;
        }
        let M = M * 0.05;
        let ours = expm(&M);
        let theirs = M.clone().exp();
        assert!((&ours - &theirs).norm() <= 1e-6 * theirs.norm(), "{}", (&ours - &theirs).norm() / theirs.norm());
    }

    /// The precise exponential against closed forms: a rotation generator (cos, sin of a
    /// large angle, many squarings) and a Jordan block with a large coupling (e^λ (I + k N),
    /// which balancing cannot even out: its norm asks for 17 squarings, each of which may
    /// double the relative rounding, so 2¹⁷ ε ≈ 1.5e-11 is its bound).
    #[test]
    fn expm_precise_matches_closed_forms() {
        let w = 37.3;
        let mut J = DMatrix::<f64>::zeros(2, 2);
        J[(0, 1)] = -w;
        J[(1, 0)] = w;
        let E = expm_precise(&J);
        let R = nalgebra::dmatrix![w.cos(), -w.sin(); w.sin(), w.cos()];
        assert!((&E - &R).norm() <= 1e-13, "{}", (&E - &R).norm());
        let (lambda, k) = (-3.0, 1e5);
        let mut Jb = DMatrix::<f64>::identity(2, 2) * lambda;
        Jb[(0, 1)] = k;
        let E = expm_precise(&Jb);
        let exact = nalgebra::dmatrix![lambda.exp(), k * lambda.exp(); 0.0, lambda.exp()];
        for (a, b) in E.iter().zip(exact.iter()) {
            assert!((a - b).abs() <= 1.5e-11 * b.abs(), "{E} against {exact}");
        }
        let mut M = DMatrix::<f64>::from_fn(8, 8, |r, c| ((r * 7 + c * 3) % 5) as f64 - 2.0);
        for k in 0..8 {
            M[(0, k)] *= 300.0;
            M[(k, 0)] /= 300.0;
        }
        let (ours, theirs) = (expm_precise(&M), M.clone().exp());
        assert!((&ours - &theirs).norm() <= 1e-12 * theirs.norm(), "{}", (&ours - &theirs).norm() / theirs.norm());
        let mut bad = M.clone();
        bad[(1, 2)] = f64::NAN;
        assert!(expm_precise(&bad).iter().all(|v| v.is_nan()));
    }

    /// A dt of the 10 m hose's chain about its moving reference (tests/data): beside
    /// ordinary entries, some of 1e-49. Balancing them away once took D to 2^±320, and
    /// exp(B)'s rounding, scaled back by D, overflowed to NaN on every covariance job of the
    /// move. The answer agrees with nalgebra's on the same matrix.
    #[test]
    fn expm_of_a_matrix_with_vanishing_entries_is_finite_and_right() {
        let text = include_str!("../../tests/data/expm-hose-10m-move.txt");
        let mut lines = text.lines().filter(|l| !l.starts_with('#'));
        let n: usize = lines.next().unwrap().parse().unwrap();
        let mut M = DMatrix::<f64>::zeros(n, n);
        for l in lines {
            let v: Vec<&str> = l.split_whitespace().collect();
            M[(v[0].parse().unwrap(), v[1].parse().unwrap())] = v[2].parse().unwrap();
        }
        assert!(M.iter().any(|v| *v != 0.0 && v.abs() < 1e-45));
        let (ours, theirs) = (expm(&M), M.clone().exp());
        assert!(ours.iter().all(|v| v.is_finite()), "not finite");
        assert!((&ours - &theirs).norm() <= 1e-6 * theirs.norm(), "{}", (&ours - &theirs).norm() / theirs.norm());
    }

    /// A diverged linearisation once hung the service's control task inside `expm` (an
    /// infinite norm asked for 2³¹ squarings): such a matrix must come back NaN, at once.
    #[test]
    fn expm_of_an_unusable_matrix_is_nan_not_a_hang() {
        let mut M = DMatrix::<f64>::identity(6, 6);
        M[(2, 3)] = f64::INFINITY;
        assert!(expm(&M).iter().all(|v| v.is_nan()));
        M[(2, 3)] = f64::NAN;
        assert!(expm(&M).iter().all(|v| v.is_nan()));
        let huge = DMatrix::<f64>::from_fn(6, 6, |r, c| if r == c { 0.0 } else { 1e300 });
        assert!(expm(&huge).iter().all(|v| v.is_nan()));
        // Badly unbalanced but modest once balanced: still the right answer.
        let mut skew = DMatrix::<f64>::zeros(4, 4);
        skew[(0, 1)] = 1e8;
        skew[(1, 0)] = 1e-8;
        let (ours, theirs) = (expm(&skew), skew.clone().exp());
        assert!((&ours - &theirs).norm() <= 1e-6 * theirs.norm(), "{ours} against {theirs}");
    }
}
