//! pymavlink as an independent peer: frames it builds decode into the right model-frame
//! values, and frames we build decode in pymavlink. The README test command installs
//! pymavlink (scripts/test.sh sets SKYHOSE_PYTHON and SKYHOSE_REQUIRE_PEERS).
#![allow(non_snake_case)]

mod common;

use std::process::Command;

use mavlink::MavHeader;
use nalgebra::Vector3;
use skyhose::link::codec::*;

const SCRIPT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/peers/golden.py");

use common::python;

fn run(py: &str, args: &[&str]) -> String {
    let out = Command::new(py).arg(SCRIPT).args(args).output().expect("python runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

fn hex(s: &str) -> Vec<u8> {
    (0..s.len()).step_by(2).map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap()).collect()
}

#[test]
fn frames_from_pymavlink_decode_into_model_frames() {
    let Some(py) = python() else { return };
    let frames: Vec<Vec<u8>> = run(&py, &["encode"]).lines().map(hex).collect();
    assert_eq!(frames.len(), 4);
    let decoded: Vec<Telemetry> = frames
        .iter()
        .map(|f| {
            let (h, m) = from_frame(f).expect("pymavlink's frame parses");
            assert_eq!((h.system_id, h.component_id), (3, 1));
            decode(&m).unwrap()
        })
        .collect();
    // Yaw 45° about NED down: the nose points north-east, which is (0.707, 0.707, 0) in ENU.
    let Telemetry::Attitude { t, R, Omega } = &decoded[0] else { panic!("{:?}", decoded[0]) };
    assert!((t - 12.5).abs() < 1e-9);
    let s = 0.5f64.sqrt();
    assert!((R * Vector3::x() - Vector3::new(s, s, 0.0)).norm() < 1e-6, "{}", R * Vector3::x());
    assert!((R * Vector3::z() - Vector3::z()).norm() < 1e-6);
    assert!((Omega - Vector3::new(0.1, 0.2, -0.3)).norm() < 1e-6, "FRD (0.1, -0.2, 0.3) is FLU (0.1, 0.2, -0.3)");
    let Telemetry::LocalPosition { position, velocity, .. } = &decoded[1] else { panic!() };
    assert!((position - Vector3::new(1.0, 2.0, 3.0)).norm() < 1e-6);
    assert!((velocity - Vector3::new(-0.5, 0.25, 1.0)).norm() < 1e-6);
    let Telemetry::Imu { specific_force, gyro, .. } = &decoded[2] else { panic!() };
    assert!((specific_force - Vector3::new(0.0, 0.0, 9.81)).norm() < 1e-5);
    assert!((gyro - Vector3::new(0.01, -0.02, -0.03)).norm() < 1e-6);
    assert_eq!(decoded[3], Telemetry::Heartbeat { custom_mode: u32::from(PX4_MAIN_MODE_OFFBOARD) << 16, armed: true });
}

#[test]
fn pymavlink_decodes_our_attitude_targets() {
    let Some(py) = python() else { return };
    let R = skyhose::math::so3::exp(&Vector3::new(0.0, 0.0, 0.7));
    let msg = attitude_target(&AttitudeSetpoint { R, Omega: None, thrust: 0.55 }, 2, 4321);
    let frame = to_frame(MavHeader { system_id: 255, component_id: 190, sequence: 1 }, &msg);
    let text: String = frame.iter().map(|b| format!("{b:02x}")).collect();
    let doc: serde_json::Value = serde_json::from_str(&run(&py, &["decode", &text])).unwrap();
    assert_eq!(doc["_type"], "SET_ATTITUDE_TARGET");
    assert_eq!(doc["_sys"], 255);
    assert_eq!(doc["target_system"], 2);
    assert_eq!(doc["type_mask"], 7);
    assert_eq!(doc["time_boot_ms"], 4321);
    assert!((doc["thrust"].as_f64().unwrap() - 0.55).abs() < 1e-6);
    let q: Vec<f64> = doc["q"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert!((q.iter().map(|c| c * c).sum::<f64>() - 1.0).abs() < 1e-6);
    // Nose 0.7 rad counter-clockwise from east (ENU) is a NED heading of π/2 − 0.7 clockwise
    // from north: q = (cos ψ/2, 0, 0, sin ψ/2) with ψ = π/2 − 0.7.
    let half = (std::f64::consts::FRAC_PI_2 - 0.7) / 2.0;
    assert!((q[0] - half.cos()).abs() < 1e-6 && (q[3] - half.sin()).abs() < 1e-6, "{q:?}");
}
