//! MAVProxy (the real one, from PyPI, headless) as the ground station of `skyhose emulate`:
//! it must find both emulated vehicles and report their mode and armed state, as it does for
//! PX4 SITL.

mod common;

use std::io::Read;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[test]
fn mavproxy_detects_both_emulated_vehicles_and_reports_mode_and_armed_state() {
    let Some(py) = common::python() else { return };
    let mavproxy = std::path::Path::new(&py).with_file_name("mavproxy.py");
    if !mavproxy.exists() {
        assert!(std::env::var("SKYHOSE_REQUIRE_PEERS").is_err(), "{} is missing", mavproxy.display());
        eprintln!("skipping: no MAVProxy beside {py}");
        return;
    }
    let base = 34000 + (std::process::id() % 2000) as u16 * 2;
    let state = std::env::temp_dir().join(format!("skyhose-mavproxy-{}", std::process::id()));
    std::fs::create_dir_all(&state).unwrap();
    let mut proxy = Command::new(&py)
        .arg(&mavproxy)
        .arg(format!("--master=udpin:127.0.0.1:{base}"))
        .arg(format!("--master=udpin:127.0.0.1:{}", base + 1))
        .args(["--daemon", "--aircraft=skyhose", "--state-basedir"])
        .arg(&state)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500)); // MAVProxy listens before the vehicles talk
    let scenario = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/scenarios/setpoint-2quad.toml");
    let mut emulator = Command::new(env!("CARGO_BIN_EXE_skyhose"))
        .args(["emulate", "--scenario", scenario, "--duration", "6", "--gcs-port-base", &base.to_string()])
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    let _ = emulator.wait();
    std::thread::sleep(Duration::from_millis(500));
    let _ = proxy.kill();
    let _ = proxy.wait();
    let mut out = String::new();
    proxy.stdout.take().unwrap().read_to_string(&mut out).unwrap();
    let _ = std::fs::remove_dir_all(&state);
    eprintln!("MAVProxy said (after {:.1} s):\n{out}", start.elapsed().as_secs_f64());
    for line in ["Detected vehicle 1:1 on link 0", "Detected vehicle 2:1 on link 1", "ARMED", "Mode POSCTL"] {
        assert!(out.contains(line), "MAVProxy did not report {line:?}");
    }
    assert!(!out.contains("fence breach"), "SYS_STATUS health bits as PX4's");
}
