//! Ctrl-C (SIGINT) mid-flight: `serve` leaves every vehicle holding on its own (the hold
//! request acknowledged), then closes its logs complete.

use std::process::{Command, Stdio};
use std::time::Duration;

#[test]
fn sigint_leaves_the_team_holding_and_the_logs_complete() {
    let scenario = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/scenarios/setpoint-2quad.toml");
    let base = 44000 + (std::process::id() % 1000) as u16 * 2;
    let dir = std::env::temp_dir().join(format!("skyhose-sigint-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (tlog, journal) = (dir.join("f.tlog"), dir.join("f.jsonl"));
    let child = Command::new(env!("CARGO_BIN_EXE_skyhose"))
        .args(["serve", "--scenario", scenario, "--emulate", "--gcs-port-base", &base.to_string()])
        .arg("--tlog")
        .arg(&tlog)
        .arg("--journal")
        .arg(&journal)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_secs(4));
    let status = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(status.success());
    let out = child.wait_with_output().unwrap();
    let said = String::from_utf8_lossy(&out.stdout);
    eprintln!("{said}");
    assert!(out.status.success(), "{said}{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(said.matches("left holding (acknowledged)").count(), 2, "{said}");
    // Both logs complete: every journal line parses, the last events are the hold's outcomes.
    let text = std::fs::read_to_string(&journal).unwrap();
    let lines: Vec<serde_json::Value> = text.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let holds = lines
        .iter()
        .filter(|l| l["event"] == "command" && l["detail"].as_str().is_some_and(|d| d.contains("DO_SET_MODE")))
        .count();
    assert!(holds >= 4, "mode request and hold, per vehicle: {holds}");
    assert!(lines.iter().filter(|l| l["kind"] == "tick").count() > 300);
    let bytes = std::fs::read(&tlog).unwrap();
    assert!(bytes.len() > 100_000, "{} bytes", bytes.len());
    // The last record is whole: walk the records (8-byte stamp, then a MAVLink 2 frame).
    let mut at = 0;
    while at < bytes.len() {
        assert!(at + 8 + 12 <= bytes.len() && bytes[at + 8] == 0xFD, "record at {at}");
        let len = bytes[at + 9] as usize;
        let signed = bytes[at + 10] & 1 == 1;
        at += 8 + 10 + len + 2 + if signed { 13 } else { 0 };
    }
    assert_eq!(at, bytes.len(), "no torn record");
    let _ = std::fs::remove_dir_all(&dir);
}
