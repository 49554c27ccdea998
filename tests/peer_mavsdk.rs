//! MAVSDK 4 (PyPI `mavsdk`: the C++ library through its Python binding, no server process)
//! against `skyhose emulate`, for each emulated autopilot profile, connecting as it does to
//! PX4 SITL or ArduPilot SITL: telemetry (position, attitude, velocity, battery, flight mode,
//! health, armed), its param plugin reading and setting values, arm, take-off, hold, its own
//! offboard example (one attitude + thrust setpoint, `offboard.start()` at once), stop, land.
//! The PX4 vehicle flies PX4's own loops (`--loops native`: its attitude and rate loops,
//! mixer and motors), so the peer sees that profile's own behaviour, not our geometric
//! loop's. The ArduPilot vehicle flies the geometric loop: on its native loops its heading
//! wanders during the take-off with the hose attached (up to 11° over 14 s alone, and by
//! 75° before MAVSDK's offboard step in this flow), so the Euler roll MAVSDK reads is not
//! the tilt commanded (docs/autopilot-profiles.md).

mod common;

use std::process::{Command, Stdio};

fn fly(profile: &str, loops: &str, port: u16) -> serde_json::Value {
    let py = common::python().expect("checked by the caller");
    let scenario = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/scenarios/setpoint-2quad.toml");
    let mut emulator = Command::new(env!("CARGO_BIN_EXE_skyhose"))
        .args(["emulate", "--scenario", scenario, "--start", "ground", "--duration", "70"])
        .args(["--gcs-port-base", &port.to_string(), "--profile", profile, "--loops", loops])
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/peers/mavsdk_fly.py");
    let out = Command::new(py).arg(script).arg(port.to_string()).arg(profile).output().unwrap();
    let _ = emulator.kill();
    let _ = emulator.wait();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    eprintln!("MAVSDK against the emulated {profile} vehicle saw: {doc}");
    doc
}

/// What both profiles must show MAVSDK.
fn check_common(doc: &serde_json::Value) {
    let failed: Vec<_> = doc["steps"].as_array().unwrap().iter().filter(|s| s[1] != "ok").collect();
    assert!(failed.is_empty(), "every MAVSDK call succeeds: {failed:?}");
    let tel = &doc["telemetry"];
    assert_eq!((tel["armed"].as_bool(), tel["relative_altitude_m"].as_f64()), (Some(false), Some(0.0)), "{tel}");
    assert!(tel["yaw_deg"].as_f64().is_some_and(f64::is_finite), "attitude read: {tel}");
    assert!(tel["battery_remaining_percent"].as_f64().unwrap() > 90.0);
    assert_eq!(tel["health"]["is_armable"], true, "{tel}");
    // Every parameter of the emulated vehicle's table: its profile's, the loops' gains included.
    let profile: skyhose::link::profile::Profile = doc["profile"].as_str().unwrap().parse().unwrap();
    let table = skyhose::emulator::params::ParamTable::defaults(profile, 1).len();
    assert_eq!(doc["all_params"].as_u64(), Some(table as u64), "the full list loads");
    assert_eq!(doc["armed_after_arm"], true);
    assert_eq!(doc["climbed"], true, "take-off to 0.6 m: {}", doc["altitude_after_takeoff"]);
    assert_eq!(doc["mode_in_hold"], "HOLD");
    assert_eq!((doc["mode_in_offboard"].as_str(), doc["offboard_active"].as_bool()), (Some("OFFBOARD"), Some(true)));
    let roll = doc["roll_in_offboard_deg"].as_f64().unwrap();
    assert!((roll - 5.0).abs() < 1.5, "the vehicle follows MAVSDK's 5° roll setpoint: {roll}°");
    assert_eq!(doc["disarmed_after_land"], true);
    assert!(doc["altitude_at_end"].as_f64().unwrap() < 0.1);
}

#[test]
fn mavsdk_flies_an_emulated_px4_vehicle_as_it_flies_px4_sitl() {
    if common::python().is_none() {
        return;
    }
    let doc = fly("px4", "native", 42000 + (std::process::id() % 1000) as u16 * 4);
    check_common(&doc);
    assert_eq!(doc["telemetry"]["flight_mode"], "POSCTL");
    assert_eq!(doc["mode_in_takeoff"], "TAKEOFF");
    let (before, after) = (doc["param_before"].as_f64().unwrap(), doc["param_after"].as_f64().unwrap());
    assert_eq!(before, 1.0, "COM_OF_LOSS_T's default, a REAL32");
    assert!((after - 0.8).abs() < 1e-6, "set through the param plugin: {after}");
    assert_eq!(doc["param_int"], 0, "COM_OBL_RC_ACT, an INT32 in PX4's bytewise encoding");
}

#[test]
fn mavsdk_flies_an_emulated_ardupilot_vehicle_as_it_flies_ardupilot_sitl() {
    if common::python().is_none() {
        return;
    }
    let doc = fly("ardupilot", "geometric", 42002 + (std::process::id() % 1000) as u16 * 4);
    check_common(&doc);
    assert_eq!(doc["telemetry"]["flight_mode"], "STABILIZED", "ArduCopter STABILIZE");
    assert_eq!((doc["param_before"].as_i64(), doc["param_after"].as_i64()), (Some(0), Some(8)), "GUID_OPTIONS, C-cast");
    assert_eq!(doc["param_float"], 3.0, "GUID_TIMEOUT");
    assert_eq!(doc["mode_in_land"], "LAND");
}
