//! Flight logs of a serve run: `--tlog FILE`, all MAVLink traffic as a .tlog that pymavlink
//! reads (both directions, every vehicle, monotonic Unix timestamps), and `--journal FILE`,
//! the structured log (each tick's estimate, desired state and commands; the events).

mod common;

use std::process::Command;

#[test]
fn a_serve_run_leaves_a_tlog_pymavlink_reads_and_a_journal_of_ticks_and_events() {
    let Some(py) = common::python() else { return };
    let scenario = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/scenarios/setpoint-2quad.toml");
    let base = 42000 + (std::process::id() % 1000) as u16 * 2;
    let tlog = std::env::temp_dir().join(format!("skyhose-{}.tlog", std::process::id()));
    let journal = std::env::temp_dir().join(format!("skyhose-{}.jsonl", std::process::id()));
    let start = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_secs_f64();
    let out = Command::new(env!("CARGO_BIN_EXE_skyhose"))
        .args(["serve", "--scenario", scenario, "--emulate", "--duration", "3", "--gcs-port-base", &base.to_string()])
        .arg("--tlog")
        .arg(&tlog)
        .arg("--journal")
        .arg(&journal)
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
    // The journal: one JSON object per line, ticks in time order, the handshake's events.
    let text = std::fs::read_to_string(&journal).unwrap();
    let _ = std::fs::remove_file(&journal);
    let lines: Vec<serde_json::Value> = text.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let ticks: Vec<&serde_json::Value> = lines.iter().filter(|l| l["kind"] == "tick").collect();
    let events: Vec<&serde_json::Value> = lines.iter().filter(|l| l["kind"] == "event").collect();
    eprintln!(
        "journal: {} ticks, events {:?}",
        ticks.len(),
        events.iter().map(|e| format!("{}:{}", e["event"], e["vehicle"])).collect::<Vec<_>>()
    );
    assert!(ticks.len() > 250, "100 Hz for ~3 s");
    assert!(ticks.windows(2).all(|w| w[1]["t"].as_f64() > w[0]["t"].as_f64()));
    let last = ticks.last().unwrap();
    assert_eq!(last["commands"].as_array().unwrap().len(), 2);
    assert!(last["x0_desired"].is_array() && last["x0"].as_array().unwrap().len() == 3);
    for j in 0..2u64 {
        assert!(events.iter().any(|e| e["event"] == "offboard" && e["vehicle"] == j), "vehicle {j} reached OFFBOARD");
        assert!(events.iter().any(|e| e["event"] == "command" && e["vehicle"] == j), "its mode request's outcome");
    }
}
