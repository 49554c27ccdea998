//! The MAVLink codec: every handled message round-trips through real MAVLink 2 frames into
//! model-frame domain types; bad input is an error, never a panic.
#![allow(non_snake_case)]

use mavlink::MavHeader;
use mavlink::dialects::common::{AttitudeTargetTypemask, MavMessage};
use nalgebra::Vector3;
use proptest::prelude::*;
use skyhose::estimate::Observation;
use skyhose::link::codec::*;
use skyhose::math::so3;

fn header(sys: u32) -> MavHeader {
    MavHeader { system_id: sys, component_id: 1, sequence: 7 }
}

fn through_wire(msg: &MavMessage) -> MavMessage {
    let bytes = to_frame(header(3), msg);
    assert_eq!(bytes[0], 0xFD, "MAVLink 2 magic");
    let (h, back) = from_frame(&bytes).unwrap();
    assert_eq!((h.system_id, h.component_id, h.sequence), (3, 1, 7));
    back
}

#[test]
fn attitude_quaternion_round_trips_into_model_frames() {
    let R = so3::exp(&Vector3::new(0.2, -0.1, 1.3));
    let W = Vector3::new(0.3, -0.2, 0.1);
    let t = decode(&through_wire(&attitude_quaternion(12.5, &R, &W))).unwrap();
    let Telemetry::Attitude { t, R: R2, Omega } = t else { panic!("{t:?}") };
    assert!((t - 12.5).abs() < 1e-9);
    assert!((R2 - R).norm() < 1e-6 && (Omega - W).norm() < 1e-6);
}

#[test]
fn local_position_round_trips_and_converts_ned_to_enu() {
    let (x, v) = (Vector3::new(1.0, 2.0, 3.0), Vector3::new(-0.5, 0.25, 1.0));
    let msg = local_position(3.0, &x, &v);
    let MavMessage::LOCAL_POSITION_NED(raw) = &msg else { panic!() };
    // East 1, north 2, up 3 is NED (2, 1, −3).
    assert_eq!((raw.x, raw.y, raw.z), (2.0, 1.0, -3.0));
    let Telemetry::LocalPosition { position, velocity, .. } = decode(&through_wire(&msg)).unwrap() else { panic!() };
    assert!((position - x).norm() < 1e-6 && (velocity - v).norm() < 1e-6);
}

#[test]
fn the_accelerometer_of_a_level_hovering_vehicle_reads_up_in_flu() {
    let msg = highres_imu(1.0, &Vector3::new(0.0, 0.0, 9.81), &Vector3::zeros());
    let MavMessage::HIGHRES_IMU(raw) = &msg else { panic!() };
    assert!((raw.zacc + 9.81).abs() < 1e-6, "PX4 reports −g on FRD z at rest");
    let Telemetry::Imu { specific_force, .. } = decode(&through_wire(&msg)).unwrap() else { panic!() };
    assert!((specific_force - Vector3::new(0.0, 0.0, 9.81)).norm() < 1e-6);
    let m = measurements(&Telemetry::Imu { t: 1.0, specific_force, gyro: Vector3::zeros() }, 1, 0.5);
    assert_eq!(m.len(), 1);
    assert!(matches!(m[0].observation, Observation::SpecificForce(_)) && m[0].quad == 1 && m[0].t == 0.5);
}

#[test]
fn heartbeats_carry_mode_and_armed_state() {
    let t = decode(&through_wire(&px4_heartbeat(PX4_MAIN_MODE_OFFBOARD, 0, true))).unwrap();
    assert_eq!(t, Telemetry::Heartbeat { custom_mode: 6 << 16, armed: true });
    let t = decode(&through_wire(&px4_heartbeat(3, 0, false))).unwrap();
    assert_eq!(t, Telemetry::Heartbeat { custom_mode: 3 << 16, armed: false });
}

#[test]
fn attitude_targets_have_the_px4_mask_target_and_a_unit_quaternion() {
    let R = so3::exp(&Vector3::new(0.1, 0.05, -0.4));
    for (omega, mask) in [
        (None, AttitudeTargetTypemask::from_bits_truncate(7)),
        (Some(Vector3::new(0.1, 0.2, 0.3)), AttitudeTargetTypemask::empty()),
    ] {
        let msg = through_wire(&attitude_target(&AttitudeSetpoint { R, Omega: omega, thrust: 0.62 }, 2, 1000));
        let MavMessage::SET_ATTITUDE_TARGET(sp) = msg else { panic!() };
        assert_eq!((sp.target_system, sp.type_mask), (2, mask));
        let n: f32 = sp.q.iter().map(|c| c * c).sum();
        assert!((n - 1.0).abs() < 1e-6);
        assert!((sp.thrust - 0.62).abs() < 1e-6 && (sp.thrust_body[2] + 0.62).abs() < 1e-6, "extension fields survive");
        let back = skyhose::link::frames::attitude_from_mavlink(sp.q).unwrap();
        assert!((back - R).norm() < 1e-6);
        if let Some(w) = omega {
            // FLU (0.1, 0.2, 0.3) is FRD (0.1, −0.2, −0.3).
            assert!((sp.body_pitch_rate + w.y as f32).abs() < 1e-6 && (sp.body_yaw_rate + w.z as f32).abs() < 1e-6);
        }
    }
}

#[test]
fn non_finite_fields_are_errors_that_name_them() {
    let mut msg = local_position(0.0, &Vector3::zeros(), &Vector3::zeros());
    if let MavMessage::LOCAL_POSITION_NED(p) = &mut msg {
        p.vy = f32::NAN;
    }
    let e = decode(&msg).unwrap_err();
    assert!(e.to_string().contains("LOCAL_POSITION_NED.vy"), "{e}");
    let mut msg = attitude_quaternion(0.0, &nalgebra::Matrix3::identity(), &Vector3::zeros());
    if let MavMessage::ATTITUDE_QUATERNION(a) = &mut msg {
        (a.q1, a.q2, a.q3, a.q4) = (0.0, 0.0, 0.0, 0.0);
    }
    assert!(matches!(decode(&msg), Err(LinkError::BadQuaternion { .. })));
}

#[test]
fn corrupted_frames_are_refused() {
    let mut bytes = to_frame(header(1), &px4_heartbeat(3, 0, true));
    let last = bytes.len() - 1;
    bytes[last] ^= 0x55; // break the CRC
    assert!(from_frame(&bytes).is_err());
    assert!(from_frame(&[]).is_err());
    assert!(from_frame(&bytes[..5]).is_err());
}

proptest! {
    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
        let _ = from_frame(&bytes);
    }
}

#[test]
fn odometry_round_trips_with_body_frame_velocity_and_feeds_no_duplicate_measurement() {
    let R = so3::exp(&Vector3::new(0.1, 0.3, -2.0));
    let (x, v, W) = (Vector3::new(4.0, -1.0, 2.5), Vector3::new(1.0, 0.5, -0.2), Vector3::new(0.05, -0.1, 0.4));
    let msg = odometry(7.25, &x, &v, &R, &W);
    let MavMessage::ODOMETRY(raw) = &msg else { panic!() };
    // Velocity in BODY_FRD: the body's forward axis is R e1 (ENU), FRD x = FLU x.
    let forward = (R * Vector3::x()).dot(&v);
    assert!((f64::from(raw.vx) - forward).abs() < 1e-6, "{} vs {forward}", raw.vx);
    let t = decode(&through_wire(&msg)).unwrap();
    let Telemetry::Odometry { t: ts, position, velocity, R: R2, Omega } = t.clone() else { panic!("{t:?}") };
    assert!((ts - 7.25).abs() < 1e-9);
    assert!((position - x).norm() < 1e-5 && (velocity - v).norm() < 1e-5);
    assert!((R2 - R).norm() < 1e-6 && (Omega - W).norm() < 1e-6);
    assert!(measurements(&t, 0, 1.0).is_empty(), "LOCAL_POSITION_NED and ATTITUDE_QUATERNION carry it");
    // Other frames are refused with the reason, not misread.
    let MavMessage::ODOMETRY(mut raw) = msg else { panic!() };
    raw.child_frame_id = mavlink::dialects::common::MavFrame::MAV_FRAME_LOCAL_NED;
    let e = decode(&MavMessage::ODOMETRY(raw)).unwrap_err();
    assert!(e.to_string().contains("ODOMETRY"), "{e}");
}

#[test]
fn attitude_target_reports_and_timesync_answers_decode_and_feed_no_measurement() {
    let R = so3::exp(&Vector3::new(0.05, -0.02, 0.7));
    let report = skyhose::emulator::status::attitude_target_echo(2.5, &R, 0.42);
    let t = decode(&through_wire(&report)).unwrap();
    let Telemetry::AttitudeTarget { t: ts, R: R2, thrust } = t.clone() else { panic!("{t:?}") };
    assert!((ts - 2.5).abs() < 1e-9 && (R2 - R).norm() < 1e-6 && (thrust - 0.42).abs() < 1e-6);
    assert!(measurements(&t, 0, 2.5).is_empty(), "an input, not a measurement");
    let MavMessage::ATTITUDE_TARGET(mut raw) = report else { panic!() };
    raw.thrust = 1.5;
    assert!(decode(&MavMessage::ATTITUDE_TARGET(raw)).unwrap_err().to_string().contains("thrust"));
    let answer = MavMessage::TIMESYNC(mavlink::dialects::common::TIMESYNC_DATA {
        tc1: 5_000_000_000,
        ts1: 1_000_000_001,
        target_system: 255,
        target_component: 190,
    });
    assert_eq!(decode(&through_wire(&answer)).unwrap(), Telemetry::TimeSync { tc1: 5_000_000_000, ts1: 1_000_000_001 });
    let request =
        MavMessage::TIMESYNC(mavlink::dialects::common::TIMESYNC_DATA { tc1: 0, ts1: 7, ..Default::default() });
    assert_eq!(decode(&request).unwrap(), Telemetry::Other, "a request is not an answer");
}
