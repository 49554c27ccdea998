//! pymavlink as a ground station against `skyhose emulate`: heartbeat, arming, the offboard
//! handshake on one fresh setpoint, every command answered (those outside the dialect with
//! UNSUPPORTED), and ATTITUDE_QUATERNION following SET_ATTITUDE_TARGET.

mod common;

use std::process::{Command, Stdio};

use common::python;

#[test]
fn pymavlink_arms_switches_to_offboard_and_steers_an_emulated_vehicle() {
    let Some(py) = python() else { return };
    let base = 30000 + (std::process::id() % 2000) as u16 * 2;
    let scenario = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/scenarios/setpoint-2quad.toml");
    let mut emulator = Command::new(env!("CARGO_BIN_EXE_skyhose"))
        .args(["emulate", "--scenario", scenario, "--duration", "8", "--gcs-port-base", &base.to_string()])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/peers/gcs.py");
    let out = Command::new(py).arg(script).arg(base.to_string()).output().unwrap();
    let _ = emulator.kill();
    let _ = emulator.wait();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    eprintln!("{doc}");
    assert_eq!(
        (doc["type"].as_u64(), doc["autopilot"].as_u64(), doc["sysid"].as_u64()),
        (Some(2), Some(12), Some(1)),
        "quadrotor, PX4, sysid 1"
    );
    assert_eq!(doc["arm_ack"], 0, "MAV_RESULT_ACCEPTED");
    assert_eq!(doc["unknown_long_ack"], 3, "COMMAND_LONG 31999: MAV_RESULT_UNSUPPORTED, id echoed");
    assert_eq!(doc["unknown_int_ack"], 3, "COMMAND_INT 42424: MAV_RESULT_UNSUPPORTED, id echoed");
    assert_eq!(doc["reposition_int_ack"], 3, "COMMAND_INT DO_REPOSITION (in the dialect): unsupported here");
    assert_eq!(doc["mode_ack"], 0, "OFFBOARD accepted on the first setpoint (PX4's freshness rule)");
    let hb = &doc["last_heartbeat"];
    assert_eq!((hb["custom_mode"].as_u64().unwrap() >> 16) & 0xff, 6, "OFFBOARD main mode");
    assert!(hb["base_mode"].as_u64().unwrap() & 128 != 0, "armed");
    let q: Vec<f64> = doc["commanded_q"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    let got: Vec<f64> = doc["last_q"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    let dot: f64 = q.iter().zip(&got).map(|(a, b)| a * b).sum();
    let angle = 2.0 * dot.abs().min(1.0).acos();
    assert!(angle < 0.02, "attitude {angle} rad from the setpoint");
}
