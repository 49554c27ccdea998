//! NED/FRD ↔ ENU/FLU round trips and consistency (property tests).
#![allow(non_snake_case)]

use nalgebra::Vector3;
use proptest::prelude::*;
use skyhose::link::frames::*;
use skyhose::math::so3;

fn vec3() -> impl Strategy<Value = Vector3<f64>> {
    (-1e3..1e3f64, -1e3..1e3f64, -1e3..1e3f64).prop_map(|(x, y, z)| Vector3::new(x, y, z))
}

fn rotvec() -> impl Strategy<Value = Vector3<f64>> {
    (-3.0..3.0f64, -3.0..3.0f64, -3.0..3.0f64).prop_map(|(x, y, z)| Vector3::new(x, y, z))
}

proptest! {
    #[test]
    fn world_and_body_vectors_round_trip(v in vec3()) {
        prop_assert_eq!(enu_to_ned(&ned_to_enu(&v)), v);
        prop_assert_eq!(flu_to_frd(&frd_to_flu(&v)), v);
        prop_assert!((ned_to_enu(&v).norm() - v.norm()).abs() < 1e-12);
    }

    #[test]
    fn attitudes_round_trip_and_rotate_consistently(t in rotvec(), v in vec3()) {
        let R_ned = so3::exp(&t);
        let R_enu = attitude_ned_to_enu(&R_ned);
        prop_assert!(so3::orthogonality_error(&R_enu) < 1e-12);
        prop_assert!((R_enu.determinant() - 1.0).abs() < 1e-12);
        prop_assert!((attitude_enu_to_ned(&R_enu) - R_ned).norm() < 1e-12);
        // A body vector mapped to the world agrees in both frames.
        let world_ned = R_ned * v;
        let world_enu = R_enu * frd_to_flu(&v);
        prop_assert!((ned_to_enu(&world_ned) - world_enu).norm() < 1e-9);
    }

    #[test]
    fn mavlink_quaternions_round_trip(t in rotvec()) {
        let R = so3::exp(&t);
        let q = attitude_to_mavlink(&R);
        prop_assert!(q[0] >= 0.0);
        let back = attitude_from_mavlink(q).unwrap();
        prop_assert!((back - R).norm() < 1e-6, "f32 quaternion precision");
    }
}

#[test]
fn bad_quaternions_are_refused() {
    assert!(attitude_from_mavlink([0.0; 4]).is_none());
    assert!(attitude_from_mavlink([f32::NAN, 0.0, 0.0, 1.0]).is_none());
}
