//! `skyhose serve --tlog FILE` writes all MAVLink traffic as a .tlog that pymavlink reads:
//! both directions, every vehicle, monotonic Unix timestamps.

mod common;

use std::process::Command;

#[test]
fn pymavlink_reads_the_tlog_of_a_serve_run() {
    let Some(py) = common::python() else { return };
    let scenario = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/scenarios/setpoint-2quad.toml");
    let base = 42000 + (std::process::id() % 1000) as u16 * 2;
    let tlog = std::env::temp_dir().join(format!("skyhose-{}.tlog", std::process::id()));
    let start = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_secs_f64();
    let out = Command::new(env!("CARGO_BIN_EXE_skyhose"))
        .args(["serve", "--scenario", scenario, "--emulate", "--duration", "3", "--gcs-port-base", &base.to_string()])
        .arg("--tlog")
        .arg(&tlog)
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{said}");
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/peers/tlog.py");
    let read = Command::new(&py).arg(script).arg(&tlog).output().unwrap();
    let _ = std::fs::remove_file(&tlog);
    assert!(read.status.success(), "{}", String::from_utf8_lossy(&read.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&read.stdout).unwrap();
    eprintln!("{said}\npymavlink read: {doc}");
    let c = |k: &str| doc["counts"][k].as_u64().unwrap_or(0);
    for sysid in [1, 2] {
        assert!(c(&format!("{sysid}:HEARTBEAT")) >= 2, "vehicle {sysid}'s heartbeats");
        assert!(c(&format!("{sysid}:ATTITUDE_QUATERNION")) > 100 && c(&format!("{sysid}:HIGHRES_IMU")) > 100);
    }
    assert!(c("255:HEARTBEAT") >= 4, "ours, to both vehicles");
    assert!(c("255:SET_ATTITUDE_TARGET") > 400, "our setpoints, 100 Hz to each vehicle");
    assert!(c("255:COMMAND_LONG") >= 2 && c("1:COMMAND_ACK") >= 1, "the handshake");
    assert_eq!(c("BAD_DATA"), 0);
    assert!(doc["monotonic"].as_bool().unwrap());
    let first = doc["first"].as_f64().unwrap();
    assert!((first - start).abs() < 5.0, "Unix time: {first} vs {start}");
    assert!(said.contains("tlog: ") && said.contains(" frames in "), "{said}");
}
