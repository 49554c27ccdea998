//! `skyhose serve --profile ardupilot` against pymavlink posing as ArduPilot Copter vehicles:
//! the service asks each for GUIDED_NOGPS (custom mode 20) with DO_SET_MODE, sends the GCS
//! heartbeat, and streams SET_ATTITUDE_TARGET (attitude + normalised thrust, unit quaternion).

mod common;

use std::process::{Command, Stdio};

/// `serve --profile ardupilot` for 6 s against the fake fleet whose parameters are
/// `params`: what the vehicles saw, and serve's stdout and stderr.
fn fly(py: &str, params: &str, port_offset: u16) -> (serde_json::Value, String, String) {
    let sc = common::scenario("setpoint-2quad");
    let d = sc.trajectory.as_ref().unwrap().sample(&sc.system, 0.0).unwrap();
    let x = d.state().positions(&sc.system);
    let mut pose_args = Vec::new();
    for (j, q) in sc.system.quads().iter().enumerate() {
        let p = skyhose::link::frames::enu_to_ned(&x[q.index]);
        let quat = skyhose::link::frames::attitude_to_mavlink(&d.quads[j].R);
        pose_args.extend([p.x, p.y, p.z].map(|v| v.to_string()));
        pose_args.extend(quat.map(|v| v.to_string()));
    }
    let base = 36000 + (std::process::id() % 1000) as u16 * 4 + port_offset;
    let scenario = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/scenarios/setpoint-2quad.toml");
    let serve = Command::new(env!("CARGO_BIN_EXE_skyhose"))
        .args(["serve", "--scenario", scenario, "--duration", "6", "--profile", "ardupilot"])
        .args(["--gcs-port-base", &base.to_string()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(300));
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/peers/ardupilot.py");
    let out = Command::new(py)
        .arg(script)
        .arg(base.to_string())
        .arg("5")
        .args(&pose_args)
        .env("SKYHOSE_AP_PARAMS", params)
        .output()
        .unwrap();
    let served = serve.wait_with_output().unwrap();
    let (stdout, stderr) = (String::from_utf8_lossy(&served.stdout), String::from_utf8_lossy(&served.stderr));
    eprintln!("serve said:\n{stdout}\n{stderr}");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let seen: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    eprintln!("the fake vehicles saw: {seen}");
    (seen, stdout.into_owned(), stderr.into_owned())
}

#[test]
fn serve_refuses_ardupilot_vehicles_that_would_take_thrust_as_a_climb_rate() {
    let Some(py) = common::python() else { return };
    let (seen, _, stderr) = fly(&py, "GUID_OPTIONS=0,FS_GCS_ENABLE=5", 2);
    assert!(stderr.contains("vehicle 0 (sysid 1): GUID_OPTIONS = 0: bit 3 (8) is clear"), "the refusal names it");
    for v in seen.as_array().unwrap() {
        assert!(v["param_reads"].as_array().unwrap().iter().any(|p| p == "GUID_OPTIONS"), "read: {v}");
        let modes: Vec<f64> = v["mode_requests"].as_array().unwrap().iter().map(|r| r[1].as_f64().unwrap()).collect();
        assert!(!modes.contains(&20.0), "never asked for GUIDED_NOGPS: {v}");
        assert!(modes.contains(&5.0), "the team is put on hold (LOITER): {v}");
    }
}

#[test]
fn serve_puts_ardupilot_vehicles_in_guided_nogps_and_streams_setpoints() {
    let Some(py) = common::python() else { return };
    let (seen, stdout, stderr) = fly(&py, "GUID_OPTIONS=8,FS_GCS_ENABLE=5", 0);
    assert!(stderr.contains("GUID_OPTIONS = 8"), "the ArduPilot requirement is said at start");
    for v in seen.as_array().unwrap() {
        let first = &v["mode_requests"][0];
        assert_eq!((first[0].as_f64(), first[1].as_f64()), (Some(1.0), Some(20.0)), "GUIDED_NOGPS: {v}");
        assert!(v["gcs_heartbeats"].as_u64().unwrap() >= 3, "{v}");
        assert!(v["setpoints"].as_u64().unwrap() > 100 && v["unit_q"].as_bool().unwrap(), "{v}");
        assert_eq!(v["masks"], serde_json::json!([7]), "attitude + thrust, rates ignored");
        let range: Vec<f64> = v["thrust_range"].as_array().unwrap().iter().map(|t| t.as_f64().unwrap()).collect();
        // Normalised thrust (the fake vehicles hold still whatever is commanded, so the
        // service's estimate drifts and its commands may reach the limits, never beyond).
        assert!(range[0] >= 0.0 && range[1] <= 1.0 && range[1] > 0.0, "normalised thrust {range:?}");
    }
    // Serve reports the mode it read back: GUIDED_NOGPS, or LOITER once the estimate of
    // vehicles that do not move has diverged three times and the team was put on hold (the
    // fake vehicles then report the mode asked for: 5, LOITER).
    let held =
        seen.as_array().unwrap().iter().all(|v| v["mode_requests"].as_array().unwrap().iter().any(|r| r[1] == 5.0));
    let read_back = if held { "mode Some(\"LOITER\")" } else { "mode Some(\"GUIDED_NOGPS\")" };
    assert!(stdout.contains(read_back), "serve reports the mode it read back ({read_back}): {stdout}");
}
