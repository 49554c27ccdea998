//! Maps on SO(3) and its Lie algebra so(3) ≅ R³, and their action on S².
//!
//! Notation as in the paper: `hat(x) y = x × y` is the paper's cross-map (·)^×, `vee` its
//! inverse. Rotation vectors are axis × angle.
#![allow(non_snake_case)]

use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion, Vector3};

/// Below this angle the Rodrigues coefficients use their Taylor series to θ⁸, whose
/// truncation error (≤ θ¹⁰/10!) is below 1e-19 there: exact to round-off, and no sin/cos on
/// the integrator's hot path, where per-step angles are tiny.
const SMALL_ANGLE: f64 = 0.05;

/// The cross-map x^×: `hat(x) * y == x.cross(&y)`.
#[inline]
pub fn hat(x: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -x.z, x.y, x.z, 0.0, -x.x, -x.y, x.x, 0.0)
}

/// The inverse of [`hat`]: reads the axial vector of the skew part of `m`
/// (`vee(hat(x)) == x`; for a non-skew `m` it returns the vee of ½(m − mᵀ)).
#[inline]
pub fn vee(m: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(0.5 * (m[(2, 1)] - m[(1, 2)]), 0.5 * (m[(0, 2)] - m[(2, 0)]), 0.5 * (m[(1, 0)] - m[(0, 1)]))
}

/// (sin θ / θ, (1 − cos θ) / θ²) for θ = |theta|, accurate down to θ = 0.
#[inline]
fn rodrigues_coefficients(theta: &Vector3<f64>) -> (f64, f64) {
    let t2 = theta.norm_squared();
    if t2 < SMALL_ANGLE * SMALL_ANGLE {
        let a = 1.0 - t2 / 6.0 * (1.0 - t2 / 20.0 * (1.0 - t2 / 42.0 * (1.0 - t2 / 72.0)));
        let b = 0.5 * (1.0 - t2 / 12.0 * (1.0 - t2 / 30.0 * (1.0 - t2 / 56.0 * (1.0 - t2 / 90.0))));
        (a, b)
    } else {
        let t = t2.sqrt();
        (t.sin() / t, (1.0 - t.cos()) / t2)
    }
}

/// The exponential map so(3) → SO(3): exp(theta^×) by Rodrigues' formula.
pub fn exp(theta: &Vector3<f64>) -> Matrix3<f64> {
    let (a, b) = rodrigues_coefficients(theta);
    let K = hat(theta);
    Matrix3::identity() + K * a + K * K * b
}

/// exp(theta^×) v without forming the matrix: the rotation of `v` by the rotation vector
/// `theta`. Used for the S² update q ← exp(Θ^×) q.
#[inline]
pub fn rotate(theta: &Vector3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
    let (a, b) = rodrigues_coefficients(theta);
    let c = theta.cross(v);
    v + c * a + theta.cross(&c) * b
}

/// The inverse of the derivative of the exponential map, truncated for a 4th-order
/// Runge–Kutta–Munthe-Kaas method: dexp⁻¹_u(v) ≈ v − ½ u × v + (1/12) u × (u × v)
/// (Hairer, Lubich & Wanner, Geometric Numerical Integration, §IV.8: order p needs the
/// Bernoulli terms up to ad^(p−2)).
#[inline]
pub fn dexp_inv_rk4(u: &Vector3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
    let uv = u.cross(v);
    v - uv * 0.5 + u.cross(&uv) / 12.0
}

/// The logarithm SO(3) → so(3) as a rotation vector (angle in [0, π]). Accurate to
/// round-off near the identity: θ = atan2(|w|, (tr R − 1)/2) with w = (R − Rᵀ)^∨/2 = sin θ·axis
/// (an arccos of the trace would lose half the digits there).
pub fn log(R: &Matrix3<f64>) -> Vector3<f64> {
    let w = vee(R);
    let s = w.norm();
    let c = 0.5 * (R.trace() - 1.0);
    let theta = s.atan2(c);
    if theta < 1e-4 {
        // θ/sin θ = 1 + θ²/6 + 7θ⁴/360.
        w * (1.0 + theta * theta / 6.0 + 7.0 * theta.powi(4) / 360.0)
    } else if theta < std::f64::consts::PI - 1e-3 {
        w * (theta / s)
    } else {
        Rotation3::from_matrix_unchecked(*R).scaled_axis()
    }
}

/// Unit quaternion (w, x, y, z) of a rotation matrix, with w ≥ 0.
pub fn quaternion_wxyz(R: &Matrix3<f64>) -> [f64; 4] {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*R));
    let q = q.into_inner();
    let s = if q.w < 0.0 { -1.0 } else { 1.0 };
    [s * q.w, s * q.i, s * q.j, s * q.k]
}

/// Rotation matrix of a quaternion (w, x, y, z); the quaternion is normalised first.
/// Returns `None` for a zero or non-finite quaternion.
pub fn rotation_from_wxyz(q: [f64; 4]) -> Option<Matrix3<f64>> {
    if q.iter().any(|c| !c.is_finite()) {
        return None;
    }
    let raw = Quaternion::new(q[0], q[1], q[2], q[3]);
    if raw.norm() < 1e-12 {
        return None;
    }
    Some(UnitQuaternion::from_quaternion(raw).to_rotation_matrix().into_inner())
}

/// ‖RᵀR − I‖ (Frobenius): how far `R` is from being a rotation.
pub fn orthogonality_error(R: &Matrix3<f64>) -> f64 {
    (R.transpose() * R - Matrix3::identity()).norm()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64, z: f64) -> Vector3<f64> {
        Vector3::new(x, y, z)
    }

    #[test]
    fn hat_is_cross_and_vee_inverts_it() {
        let (x, y) = (v(0.3, -1.2, 2.0), v(-0.7, 0.1, 0.4));
        assert!((hat(&x) * y - x.cross(&y)).norm() < 1e-15);
        assert!((vee(&hat(&x)) - x).norm() < 1e-15);
    }

    #[test]
    fn exp_matches_nalgebra_and_rotate_matches_exp() {
        for theta in
            [v(0.0, 0.0, 0.0), v(1e-6, 2e-6, -1e-6), v(0.03, -0.02, 0.025), v(0.3, -0.2, 1.1), v(3.0, 0.1, 0.0)]
        {
            let ours = exp(&theta);
            let theirs = Rotation3::new(theta).into_inner();
            assert!((ours - theirs).norm() < 1e-14, "{theta:?}");
            let p = v(0.2, -0.5, 0.9);
            assert!((rotate(&theta, &p) - ours * p).norm() < 1e-14);
            assert!(orthogonality_error(&ours) < 1e-14);
        }
    }

    #[test]
    fn log_inverts_exp_and_quaternion_round_trips() {
        for theta in [v(0.4, -0.9, 0.25), v(1e-7, -3e-8, 2e-7), v(2e-3, 1e-3, -5e-4), v(0.0, 3.1, 0.0)] {
            let back = log(&exp(&theta));
            assert!((back - theta).norm() <= 1e-13 * theta.norm().max(1e-3), "{theta:?}: {back:?}");
        }
        let theta = v(0.4, -0.9, 0.25);
        let R = exp(&theta);
        let R2 = rotation_from_wxyz(quaternion_wxyz(&R)).unwrap();
        assert!((R - R2).norm() < 1e-14);
        assert!(rotation_from_wxyz([0.0; 4]).is_none());
        assert!(rotation_from_wxyz([f64::NAN, 0.0, 0.0, 1.0]).is_none());
    }

    #[test]
    fn dexp_inv_inverts_the_derivative_of_exp_to_third_order() {
        // d/ds exp((u + s v)^×) exp(u^×)^T at s = 0 is dexp_u(v)^×; check dexp⁻¹ ∘ dexp ≈ id.
        let u = v(0.01, -0.02, 0.015);
        let w = v(0.3, 0.2, -0.1);
        let s = 1e-6;
        let d = (exp(&(u + w * s)) - exp(&(u - w * s))) / (2.0 * s) * exp(&u).transpose();
        let dexp_w = vee(&d);
        let back = dexp_inv_rk4(&u, &dexp_w);
        assert!((back - w).norm() < 1e-8, "{}", (back - w).norm());
    }
}
