//! Symmetric tridiagonal solves (Thomas algorithm), in place and allocation free.

/// Solves the tridiagonal system `sub[k] x[k-1] + diag[k] x[k] + sup[k] x[k+1] = rhs[k]` in
/// place (the solution replaces `rhs`; `diag` is overwritten with the eliminated pivots).
/// `sub[0]` and `sup[last]` are ignored. No pivoting: meant for symmetric positive definite
/// or diagonally dominant systems, which the link-tension system of the hose is.
/// Returns `false` when a pivot is zero or not finite (the system is singular).
pub fn solve_in_place(sub: &[f64], diag: &mut [f64], sup: &[f64], rhs: &mut [f64]) -> bool {
    let n = diag.len();
    debug_assert!(sub.len() == n && sup.len() == n && rhs.len() == n);
    for k in 1..n {
        if diag[k - 1] == 0.0 || !diag[k - 1].is_finite() {
            return false;
        }
        let w = sub[k] / diag[k - 1];
        diag[k] -= w * sup[k - 1];
        rhs[k] -= w * rhs[k - 1];
    }
    if n == 0 {
        return true;
    }
    if diag[n - 1] == 0.0 || !diag[n - 1].is_finite() {
        return false;
    }
    rhs[n - 1] /= diag[n - 1];
    for k in (0..n - 1).rev() {
        rhs[k] = (rhs[k] - sup[k] * rhs[k + 1]) / diag[k];
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_against_a_dense_solution() {
        let n = 7;
        let sub: Vec<f64> = (0..n).map(|k| 0.3 + 0.1 * k as f64).collect();
        let sup: Vec<f64> = (0..n).map(|k| if k + 1 < n { sub[k + 1] } else { 0.0 }).collect();
        let diag: Vec<f64> = (0..n).map(|k| 2.0 + 0.05 * k as f64).collect();
        let rhs: Vec<f64> = (0..n).map(|k| (k as f64).sin()).collect();
        let mut a = nalgebra::DMatrix::<f64>::zeros(n, n);
        for k in 0..n {
            a[(k, k)] = diag[k];
            if k > 0 {
                a[(k, k - 1)] = sub[k];
            }
            if k + 1 < n {
                a[(k, k + 1)] = sup[k];
            }
        }
        let dense = a.lu().solve(&nalgebra::DVector::from_vec(rhs.clone())).unwrap();
        let (mut d, mut x) = (diag.clone(), rhs.clone());
        assert!(solve_in_place(&sub, &mut d, &sup, &mut x));
        for k in 0..n {
            assert!((x[k] - dense[k]).abs() < 1e-14);
        }
        let mut zero = vec![0.0; 2];
        assert!(!solve_in_place(&[0.0, 1.0], &mut zero, &[1.0, 0.0], &mut [1.0, 1.0]));
    }
}
