//! Offset-free action for the hose tracking laws: the force ΔF_j each quadrotor adds to its
//! desired thrust vector F_jd so that what the model does not know is cancelled, ΔF_j = −d̂_j
//! with d̂_j the hose filter's estimate of the external force on vehicle j (module
//! `estimate::disturbance`; a random walk, so the estimate is the integral action). The
//! desired hose state, and so the force the vehicle feels from it, stays the plan's: the
//! vehicle's equilibrium is re-planned, not the hose's.
#![allow(non_snake_case)]

use nalgebra::Vector3;

/// The thrust vector F' = F + ΔF as a thrust and an attitude: f' = |F'| and R' = Q R, Q the
/// smallest rotation taking F/|F| to F'/|F'| (the body rates of a constant Q are unchanged,
/// Ṙ' = R' Ω̂). None when F or F' vanishes.
pub fn shifted_attitude(
    f: f64,
    R: &nalgebra::Matrix3<f64>,
    delta: &Vector3<f64>,
) -> Option<(f64, nalgebra::Matrix3<f64>)> {
    let F = R.column(2) * f;
    let G = F + delta;
    let (a, b) = (F.norm(), G.norm());
    if !(a > 1e-9 && b > 1e-9 && b.is_finite()) {
        return None;
    }
    let Q = nalgebra::Rotation3::rotation_between(&F, &G).map_or_else(nalgebra::Matrix3::identity, |r| *r.matrix());
    Some((b, Q * R))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;

    #[test]
    fn the_shifted_thrust_vector_is_the_sum() {
        let R = nalgebra::Rotation3::from_euler_angles(0.1, -0.2, 0.7).into_inner();
        let delta = Vector3::new(0.5, -0.3, 1.2);
        let (f, R2) = shifted_attitude(10.0, &R, &delta).unwrap();
        let want = R.column(2) * 10.0 + delta;
        assert!((R2.column(2) * f - want).norm() < 1e-12);
        assert!((R2.transpose() * R2 - Matrix3::identity()).norm() < 1e-12, "a rotation");
        assert!(shifted_attitude(1.0, &R, &(-R.column(2).into_owned())).is_none());
    }
}
