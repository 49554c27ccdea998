//! Forwarding for observers: `[[forward]]` endpoints get every vehicle's traffic unchanged,
//! with its own sysid, and the service's GCS heartbeat; an observer's commands are refused
//! (COMMAND_ACK DENIED, counted) unless the endpoint allows them; parameter reads pass, so a
//! ground station loads the list. pymavlink is the observer, as QGroundControl would be.

mod common;

use std::process::Command;

/// Serves the emulated team (flying from the start) with one forwarding endpoint for 12 s;
/// the observer's findings and the status at its end.
fn observe(allow_commands: bool, port: u16) -> (serde_json::Value, serde_json::Value) {
    let py = common::python().expect("checked by the caller");
    let (mut serve, addr) = serve_forwarding(&format!("udp:127.0.0.1:{port}"), allow_commands, port);
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/peers/observer.py");
    let out = Command::new(py).arg(script).arg(port.to_string()).arg("10").output().unwrap();
    let status: serde_json::Value = serde_json::from_str(&common::http_get(&addr, "/api/v1/status")).unwrap();
    let _ = serve.kill();
    let _ = serve.wait();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let seen: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    eprintln!("observer saw: {seen}\nforwarding: {}\nteam: {}", status["forwarding"], status["team"]);
    (seen, status)
}

/// `serve` of the emulated team (flying from the start) with one forwarding endpoint `url`.
fn serve_forwarding(url: &str, allow_commands: bool, port: u16) -> (std::process::Child, String) {
    let dir = std::env::temp_dir().join(format!("skyhose-forward-{}-{port}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scenario = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/scenarios/setpoint-2quad.toml");
    let config = dir.join("service.toml");
    std::fs::write(
        &config,
        format!(
            "scenario = \"{scenario}\"\n[fleet]\nemulate = true\ngcs_port_base = {}\n[control]\nengage = true\n\
             [api]\nlisten = \"127.0.0.1:0\"\n\
             [safety]\ngeofence_min = [-6.0, -6.0, -2.5]\ngeofence_max = [6.0, 6.0, 4.0]\nground = -2.5\nmin_separation = 0.15\n[[forward]]\nurl = \"{url}\"\nallow_commands = {allow_commands}\n",
            port + 10
        ),
    )
    .unwrap();
    common::spawn_serve(&["--config", config.to_str().unwrap(), "--duration", "14"])
}

#[test]
fn an_observer_sees_every_vehicle_and_its_commands_are_refused() {
    if common::python().is_none() {
        return;
    }
    let (seen, status) = observe(false, 43000 + (std::process::id() % 500) as u16 * 40);
    let systems = &seen["systems"];
    for sysid in ["1", "2"] {
        let v = &systems[sysid];
        assert_eq!((v["type"].as_u64(), v["autopilot"].as_u64()), (Some(2), Some(12)), "vehicle {sysid}: {v}");
        assert!(v["heartbeats"].as_u64().unwrap() >= 5, "{v}");
        // OFFBOARD while the service flies the team; PX4's own hold (LOITER) if a flight
        // failsafe held it (seen under a loaded machine: 2 of 6 live air starts held on
        // tilt or separation, with the dual-mode cascade or without; not this test's point).
        let flying = status["team"]["mode"] == "flying";
        let expected: &[&str] = if flying { &["OFFBOARD"] } else { &["OFFBOARD", "LOITER"] };
        assert!(expected.iter().any(|m| v["mode"] == *m), "its mode as the vehicle reports it: {v}");
    }
    assert_eq!(systems["255"]["type"], 6, "the service's GCS heartbeat (MAV_TYPE_GCS)");
    assert_eq!(seen["disarm_ack"]["result"], 2, "the observer's force-disarm: MAV_RESULT_DENIED");
    assert_eq!(seen["disarm_ack"]["from"], 1, "answered as vehicle 1");
    assert!(systems["1"]["armed"].as_bool().unwrap(), "vehicle 1 still armed");
    assert!(seen["param_set_echo"].is_null(), "the parameter write was refused");
    let params = seen["param_values"]["1"].as_object().expect("the parameter list loads through the service");
    let table = skyhose::emulator::params::ParamTable::defaults(skyhose::link::profile::Profile::Px4, 1).len();
    assert_eq!(params.len(), table, "every parameter of the vehicle's table: {params:?}");
    let f = &status["forwarding"][0];
    assert!(f["forwarded"].as_u64().unwrap() > 1000 && f["refused"].as_u64() == Some(2), "{f}");
    assert!(f["passed"].as_u64().unwrap() >= 1, "{f}");
    assert!(status["vehicles"].as_array().unwrap().iter().all(|v| v["armed"] == true));
}

#[test]
fn an_endpoint_that_allows_commands_passes_them_on() {
    if common::python().is_none() {
        return;
    }
    let (seen, status) = observe(true, 43020 + (std::process::id() % 500) as u16 * 40);
    let echo = seen["param_set_echo"].as_f64().expect("the vehicle answers the write");
    assert!((echo - 0.45).abs() < 1e-6, "{echo}");
    assert_eq!(status["forwarding"][0]["refused"], 0);
}

#[test]
fn a_tcp_observer_gets_every_vehicle_and_the_gcs_heartbeat() {
    use std::io::Read;
    let port = 43040 + (std::process::id() % 500) as u16 * 40;
    let (mut serve, _addr) = serve_forwarding(&format!("tcpin:127.0.0.1:{port}"), false, port);
    let mut stream = None;
    for _ in 0..50 {
        if let Ok(s) = std::net::TcpStream::connect(("127.0.0.1", port)) {
            stream = Some(s);
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    let mut s = stream.expect("the tcpin endpoint listens");
    s.set_read_timeout(Some(std::time::Duration::from_millis(200))).unwrap();
    let (mut bytes, mut buf) = (Vec::new(), [0u8; 4096]);
    let until = std::time::Instant::now() + std::time::Duration::from_secs(3);
    while std::time::Instant::now() < until {
        if let Ok(n) = s.read(&mut buf) {
            bytes.extend_from_slice(&buf[..n]);
        }
    }
    let _ = serve.kill();
    let _ = serve.wait();
    let mut reader = mavlink::MavlinkReader::new(&bytes[..]);
    let mut heartbeats = std::collections::BTreeMap::new();
    let mut frames = 0;
    while let Ok((h, msg)) = reader.read_message::<mavlink::dialects::common::MavMessage>(mavlink::MavlinkVersion::V2) {
        frames += 1;
        if let mavlink::dialects::common::MavMessage::HEARTBEAT(_) = msg {
            *heartbeats.entry(h.system_id).or_insert(0) += 1;
        }
    }
    eprintln!("{frames} frames over TCP; heartbeats per sysid {heartbeats:?}");
    assert!(frames > 300, "{frames} frames");
    assert!([1, 2, 255].iter().all(|s| heartbeats.get(s).is_some_and(|k| *k >= 2)), "{heartbeats:?}");
}

/// MAVProxy (the real one, from PyPI, headless) as the observer QGroundControl would be: on
/// the forwarded UDP port it detects both vehicles and reports their mode, as it does for PX4
/// SITL, while the service flies them.
#[test]
fn mavproxy_on_the_forwarded_port_detects_every_vehicle_and_its_mode() {
    use std::io::Read;
    let Some(py) = common::python() else { return };
    let mavproxy = std::path::Path::new(&py).with_file_name("mavproxy.py");
    if !mavproxy.exists() {
        assert!(std::env::var("SKYHOSE_REQUIRE_PEERS").is_err(), "{} is missing", mavproxy.display());
        return;
    }
    let port = 43060 + (std::process::id() % 500) as u16 * 40;
    let state = std::env::temp_dir().join(format!("skyhose-forward-mavproxy-{}", std::process::id()));
    std::fs::create_dir_all(&state).unwrap();
    // MAVProxy listens first, as QGroundControl does on 14550.
    let mut proxy = std::process::Command::new(&py)
        .arg(&mavproxy)
        .arg(format!("--master=udpin:127.0.0.1:{port}"))
        .args(["--daemon", "--aircraft=observer", "--state-basedir"])
        .arg(&state)
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let (mut serve, _addr) = serve_forwarding(&format!("udp:127.0.0.1:{port}"), false, port);
    std::thread::sleep(std::time::Duration::from_secs(6));
    let _ = proxy.kill();
    let _ = proxy.wait();
    let _ = serve.kill();
    let _ = serve.wait();
    let mut out = String::new();
    proxy.stdout.take().unwrap().read_to_string(&mut out).unwrap();
    let _ = std::fs::remove_dir_all(&state);
    eprintln!("MAVProxy on the forwarded port said:\n{out}");
    for line in ["Detected vehicle 1:1 on link 0", "Detected vehicle 2:1 on link 0", "OFFBOARD"] {
        assert!(out.contains(line), "MAVProxy did not report {line:?}");
    }
}
