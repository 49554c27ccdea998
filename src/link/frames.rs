//! Frame conversion at the MAVLink edge, in one tested place.
//!
//! The model's world frame is ENU (x east, y north, z up; gravity along −z) and its body frames
//! are FLU (x forward, y left, z up, so that thrust is along +z = R e3). MAVLink's local frame
//! is NED (x north, y east, z down) and its body frames FRD. A MAVLink attitude quaternion
//! (w, x, y, z) is the Hamilton quaternion of R_NED←FRD (body vectors to world vectors, as
//! PX4 uses it).
//!
//! With C = [[0,1,0],[1,0,0],[0,0,−1]] (NED ↔ ENU, its own inverse) and
//! D = diag(1, −1, −1) (FRD ↔ FLU, its own inverse): p_ENU = C p_NED, ω_FLU = D ω_FRD and
//! R_ENU←FLU = C R_NED←FRD D.
#![allow(non_snake_case)]

use nalgebra::{Matrix3, Vector3};

use crate::math::so3;

/// NED ↔ ENU (an involution).
pub const C: Matrix3<f64> = Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0);
/// FRD ↔ FLU (an involution).
pub const D: Matrix3<f64> = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);

/// A world-frame vector (position, velocity, acceleration) NED → ENU.
pub fn ned_to_enu(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.y, v.x, -v.z)
}

/// A world-frame vector ENU → NED.
pub fn enu_to_ned(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.y, v.x, -v.z)
}

/// A body-frame vector (rates, specific force) FRD → FLU.
pub fn frd_to_flu(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.x, -v.y, -v.z)
}

/// A body-frame vector FLU → FRD.
pub fn flu_to_frd(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.x, -v.y, -v.z)
}

/// R_ENU←FLU from R_NED←FRD.
pub fn attitude_ned_to_enu(R_ned_frd: &Matrix3<f64>) -> Matrix3<f64> {
    C * R_ned_frd * D
}

/// R_NED←FRD from R_ENU←FLU.
pub fn attitude_enu_to_ned(R_enu_flu: &Matrix3<f64>) -> Matrix3<f64> {
    C * R_enu_flu * D
}

/// The model attitude of a MAVLink quaternion (w, x, y, z); `None` if not finite or zero.
pub fn attitude_from_mavlink(q: [f32; 4]) -> Option<Matrix3<f64>> {
    let q = q.map(f64::from);
    so3::rotation_from_wxyz(q).map(|R| attitude_ned_to_enu(&R))
}

/// The MAVLink quaternion (w ≥ 0) of a model attitude.
pub fn attitude_to_mavlink(R_enu_flu: &Matrix3<f64>) -> [f32; 4] {
    so3::quaternion_wxyz(&attitude_enu_to_ned(R_enu_flu)).map(|c| c as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_conversions_are_the_documented_matrices() {
        let v = Vector3::new(1.0, 2.0, 3.0);
        assert_eq!(ned_to_enu(&v), C * v);
        assert_eq!(frd_to_flu(&v), D * v);
        // North is the model's +y, down is −z; forward stays x, right becomes −y.
        assert_eq!(ned_to_enu(&Vector3::new(1.0, 0.0, 0.0)), Vector3::new(0.0, 1.0, 0.0));
        assert_eq!(ned_to_enu(&Vector3::new(0.0, 0.0, 1.0)), Vector3::new(0.0, 0.0, -1.0));
        // Level, nose north in NED (identity) is level, nose north in ENU: body x along +y.
        let R = attitude_ned_to_enu(&Matrix3::identity());
        assert_eq!(R * Vector3::x(), Vector3::y());
        assert_eq!(R * Vector3::z(), Vector3::z(), "thrust (body up) points up");
        assert!((R.determinant() - 1.0).abs() < 1e-15);
    }
}
