//! Missions over the API against real `skyhose serve` processes. With the emulated team
//! flying from the start (tests/data/air-site.toml): auth, malformed and oversize bodies,
//! invalid missions, the OpenAPI document, the live stream, examples/mission.sh flying a
//! mission; a link cut holds the team within 0.5 s and lands it; estop disarms. From the
//! ground (configs/default.toml), examples/mission.py flies the demo (take-off, hold, move,
//! track, land) and the run is read back from the journal and, with pymavlink, the .tlog.

mod common;

use std::io::{Read, Write};
use std::net::TcpStream;
use std::process::{Child, Command};
use std::time::Duration;

const TOKEN: &str = "test-token-0123456789";

/// One HTTP/1.1 request: (status, body).
fn request(addr: &str, method: &str, path: &str, token: Option<&str>, body: &str) -> (u16, String) {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    let auth = token.map(|t| format!("Authorization: Bearer {t}\r\n")).unwrap_or_default();
    write!(s, "{method} {path} HTTP/1.1\r\nHost: {addr}\r\n{auth}Content-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}", body.len()).unwrap();
    let mut raw = String::new();
    let _ = s.read_to_string(&mut raw);
    let code = raw.split_whitespace().nth(1).and_then(|c| c.parse().ok()).unwrap_or(0);
    (code, raw.split("\r\n\r\n").nth(1).unwrap_or("").to_string())
}

fn json(body: &str) -> serde_json::Value {
    serde_json::from_str(body).unwrap_or_else(|e| panic!("{e}: {body}"))
}

/// Starts serve on the air site; returns the child and the API address.
fn serve(extra: &[&str], base: u16) -> (Child, String) {
    let config = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/air-site.toml");
    let base = base.to_string();
    let mut args = vec!["--config", config, "--gcs-port-base", &base];
    args.extend_from_slice(extra);
    common::spawn_serve(&args)
}

fn temp_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("skyhose-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn events(journal: &std::path::Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(journal).unwrap().lines().map(json).filter(|e| e["kind"] == "event").collect()
}

fn first(events: &[serde_json::Value], event: &str, detail: &str) -> Option<f64> {
    events
        .iter()
        .find(|e| e["event"] == event && e["detail"].as_str().unwrap_or("").contains(detail))
        .and_then(|e| e["t"].as_f64())
}

#[test]
fn the_api_guards_its_commands_describes_itself_streams_and_flies_a_curl_mission() {
    let journal = temp_dir("mission-api").join("run.jsonl");
    let base = 42000 + (std::process::id() % 500) as u16 * 2;
    let (mut child, addr) = serve(&["--duration", "40", "--journal", journal.to_str().unwrap()], base);
    let demo = r#"{"steps": [{"kind": "hold", "duration": 1}]}"#;
    // Commands need the token; bodies must be JSON of the right shape and not too big.
    let (code, body) = request(&addr, "POST", "/api/v1/missions", None, demo);
    assert_eq!((code, json(&body)["code"].as_str()), (401, Some("unauthorized")), "{body}");
    let (code, _) = request(&addr, "POST", "/api/v1/missions", Some("wrong-token-000000000"), demo);
    assert_eq!(code, 401);
    let (code, body) = request(&addr, "POST", "/api/v1/missions/validate", Some(TOKEN), "{\"steps\": [");
    assert_eq!((code, json(&body)["code"].as_str()), (400, Some("bad_request")), "{body}");
    assert!(json(&body)["message"].as_str().unwrap().contains("EOF"), "{body}");
    let (code, body) =
        request(&addr, "POST", "/api/v1/missions/validate", Some(TOKEN), r#"{"steps": [{"kind": "hover"}]}"#);
    assert!(code == 400 && body.contains("hover"), "{code} {body}");
    let huge = format!("{{\"name\": \"{}\", \"steps\": []}}", "x".repeat(100_000));
    let (code, body) = request(&addr, "POST", "/api/v1/missions", Some(TOKEN), &huge);
    assert_eq!((code, json(&body)["code"].as_str()), (413, Some("payload_too_large")), "{body}");
    // An invalid mission is refused, naming the step and the reason.
    let up = r#"{"steps": [{"kind": "move", "formation": {"offset": [0, 0, 30]}, "duration": 200}]}"#;
    let (code, body) = request(&addr, "POST", "/api/v1/missions", Some(TOKEN), up);
    let e = json(&body);
    assert_eq!((code, e["code"].as_str()), (422, Some("mission_invalid")), "{body}");
    assert!(e["message"].as_str().unwrap().starts_with("step 0 (move): geofence = point"), "{body}");
    assert_eq!(e["details"]["field"], "geofence");
    // The OpenAPI document comes from the code and lists the endpoints.
    let (code, body) = request(&addr, "GET", "/api/v1/openapi.json", None, "");
    let doc = json(&body);
    assert_eq!(code, 200);
    for path in [
        "/api/v1/status",
        "/api/v1/missions",
        "/api/v1/missions/{id}/{action}",
        "/api/v1/commands/{command}",
        "/api/v1/stream",
    ] {
        assert!(doc["paths"][path].is_object(), "{path} missing from the OpenAPI document");
    }
    assert!(
        doc["components"]["schemas"]["Step"].is_object() && doc["components"]["securitySchemes"]["bearer"].is_object()
    );
    // The live stream: status events at 20 Hz or more.
    let mut s = TcpStream::connect(&addr).unwrap();
    write!(s, "GET /api/v1/stream HTTP/1.1\r\nHost: {addr}\r\n\r\n").unwrap();
    s.set_read_timeout(Some(Duration::from_millis(100))).unwrap();
    let (start, mut raw, mut buf) = (std::time::Instant::now(), Vec::new(), [0u8; 65536]);
    while start.elapsed() < Duration::from_secs(2) {
        if let Ok(n) = s.read(&mut buf) {
            raw.extend_from_slice(&buf[..n]);
        }
    }
    let n_events = String::from_utf8_lossy(&raw).matches("event: status").count();
    eprintln!("stream: {n_events} status events in 2 s");
    assert!(n_events >= 40, "{n_events} events in 2 s");
    drop(s);
    // examples/mission.sh (curl) flies a short mission; examples/mission.py the demo, landing.
    let url = format!("http://{addr}");
    let sh = Command::new("sh")
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/mission.sh"))
        .env("URL", &url)
        .env("TOKEN", TOKEN)
        .env("MISSION", concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/short-mission.json"))
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&sh.stdout);
    eprintln!("mission.sh:\n{out}");
    assert!(sh.status.success() && out.contains("completed"), "{out}");
    let (_, body) = request(&addr, "GET", "/api/v1/missions", None, "");
    assert_eq!(json(&body)[0]["state"], "completed");
    // Reads are served from the published status: what a command did is readable as soon
    // as its answer is in (a mission created, then at once read back and listed).
    let short = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/short-mission.json")).unwrap();
    let (code, body) = request(&addr, "POST", "/api/v1/missions", Some(TOKEN), &short);
    assert_eq!(code, 200, "{body}");
    let id = json(&body)["id"].as_u64().unwrap();
    let (code, body) = request(&addr, "GET", &format!("/api/v1/missions/{id}"), None, "");
    assert_eq!((code, json(&body)["state"].as_str()), (200, Some("validated")), "{body}");
    let (_, body) = request(&addr, "GET", "/api/v1/missions", None, "");
    assert_eq!(json(&body).as_array().map(Vec::len), Some(id as usize), "{body}");
    let (code, body) = request(&addr, "GET", &format!("/api/v1/missions/{}", id + 1), None, "");
    assert_eq!((code, json(&body)["code"].as_str()), (404, Some("not_found")), "{body}");
    let _ = child.kill();
    let _ = child.wait();
    assert!(first(&events(&journal), "mission", "mission 1 Completed").is_some());
}

#[test]
fn the_demo_takes_off_flies_hold_move_track_lands_and_the_run_reads_back() {
    // examples/mission.py's demo from configs/default.toml, the README's run: the team on
    // the ground, take off to 2.5 m, hold, move 1 m, track the paper's trajectory scaled to
    // a quarter (and slowed to half), land.
    let Some(py) = common::python() else { return };
    let dir = temp_dir("mission-demo");
    let (journal, tlog) = (dir.join("demo.jsonl"), dir.join("demo.tlog"));
    let base = (44000 + (std::process::id() % 500) as u16 * 2).to_string();
    let config = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/default.toml");
    let (mut child, addr) = common::spawn_serve(&[
        "--config",
        config,
        "--api",
        "127.0.0.1:0",
        "--token",
        TOKEN,
        "--gcs-port-base",
        &base,
        "--duration",
        "120",
        "--journal",
        journal.to_str().unwrap(),
        "--tlog",
        tlog.to_str().unwrap(),
    ]);
    std::thread::sleep(Duration::from_secs(2));
    // Before take-off: the hose lies on the ground the vehicles stand on, flagged so, not the
    // filter's hanging shape below the ground.
    let lying = |st: &serde_json::Value| {
        let e = &st["estimate"];
        let z: Vec<f64> = e["points"].as_array().unwrap().iter().map(|p| p[2].as_f64().unwrap()).collect();
        let stand: Vec<f64> =
            st["vehicles"].as_array().unwrap().iter().map(|v| v["position"][2].as_f64().unwrap()).collect();
        let lowest = z.iter().copied().fold(f64::INFINITY, f64::min);
        let ground = stand.iter().copied().fold(f64::INFINITY, f64::min);
        (e["on_ground"].as_bool(), lowest - ground)
    };
    let (_, body) = request(&addr, "GET", "/api/v1/status", None, "");
    let (on_ground, below) = lying(&json(&body));
    assert_eq!(on_ground, Some(true), "before take-off");
    assert!(below > -1e-6, "no hose point below the vehicles' ground: {below} m");
    let url = format!("http://{addr}");
    let run = Command::new(&py)
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/mission.py"))
        .args(["--url", &url, "--token", TOKEN, "--timeout", "110"])
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&run.stdout);
    eprintln!("mission.py:\n{out}{}", String::from_utf8_lossy(&run.stderr));
    assert!(run.status.success() && out.contains("mission 1 completed (landed)"), "{out}");
    let worst: f64 =
        out.rsplit("after the first step: ").next().unwrap().trim_end_matches(" m\n").trim().parse().unwrap();
    // Measured 0.084–0.097 m (the lag through the 1 m move; the estimate, not the truth).
    assert!(worst < 0.2, "estimated |x0 - x0d| {worst} m during move and track");
    let (_, body) = request(&addr, "GET", "/api/v1/status", None, "");
    let st = json(&body);
    assert_eq!(st["team"]["mode"], "idle");
    assert!(st["vehicles"].as_array().unwrap().iter().all(|v| v["armed"] == false));
    let (on_ground, below) = lying(&st);
    assert!(on_ground == Some(true) && below > -1e-6, "after landing: on the ground again ({below} m)");
    let _ = child.kill();
    let _ = child.wait();
    // The run read back: the journal's mission events, the tlog through pymavlink.
    let ev = events(&journal);
    for (what, detail) in [
        ("mission", "mission 1 started"),
        ("takeoff", "every vehicle within"),
        ("team_mode", "Flying: take-off complete"),
        ("team_mode", "Landing"),
        ("mission", "mission 1 Completed"),
        ("team_mode", "Idle"),
    ] {
        assert!(first(&ev, what, detail).is_some(), "journal lacks {what} {detail}");
    }
    let ticks = std::fs::read_to_string(&journal).unwrap().lines().filter(|l| l.contains("\"kind\":\"tick\"")).count();
    assert!(ticks > 3000, "{ticks} ticks journaled");
    // `skyhose replay` serves the recorded run to the API as if live (20× here), read-only.
    let (mut replay, raddr) = common::spawn_api(&[
        "replay",
        journal.to_str().unwrap(),
        "--api",
        "127.0.0.1:0",
        "--speed",
        "20",
        "--linger",
        "3",
    ]);
    let mut seen = std::collections::BTreeSet::new();
    for _ in 0..30 {
        let (code, body) = request(&raddr, "GET", "/api/v1/status", None, "");
        assert_eq!(code, 200, "{body}");
        seen.insert(json(&body)["team"]["mode"].as_str().unwrap_or("").to_string());
        std::thread::sleep(Duration::from_millis(100));
    }
    eprintln!("replayed team modes: {seen:?}");
    assert!(seen.contains("flying") && seen.contains("landing"), "{seen:?}");
    let (code, body) = request(&raddr, "POST", "/api/v1/commands/land", Some(TOKEN), "");
    assert_eq!((code, json(&body)["code"].as_str()), (503, Some("unavailable")), "{body}");
    let (code, _) = request(&raddr, "GET", "/api/v1/tracking", None, "");
    assert_eq!(code, 200);
    let _ = replay.kill();
    let _ = replay.wait();
    let read =
        Command::new(&py).arg(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/peers/tlog.py")).arg(&tlog).output().unwrap();
    let summary = String::from_utf8_lossy(&read.stdout);
    eprintln!("tlog via pymavlink: {summary}");
    let doc = json(&summary);
    assert!(doc["counts"]["255:SET_ATTITUDE_TARGET"].as_u64().unwrap() > 4000, "{summary}");
    assert!(doc["counts"]["255:COMMAND_LONG"].as_u64().unwrap() >= 6 && doc["monotonic"] == true, "{summary}");
}

#[test]
fn a_link_cut_holds_the_team_within_half_a_second_then_lands_and_estop_disarms() {
    let dir = temp_dir("mission-safety");
    let journal = dir.join("cut.jsonl");
    let base = 43000 + (std::process::id() % 500) as u16 * 2;
    let (mut child, _addr) =
        serve(&["--duration", "14", "--emulate-cut", "1:6", "--journal", journal.to_str().unwrap()], base);
    let _ = child.wait();
    let ev = events(&journal);
    let lost = first(&ev, "link_lost", "").expect("the cut was seen");
    let hold = first(&ev, "team_mode", "Holding: link lost: vehicle 1").expect("the team held");
    let land = first(&ev, "team_mode", "Landing: link not back").expect("then landed");
    eprintln!("cut at ~6 s: link lost at {lost:.3} s, team hold at {hold:.3} s, landing at {land:.3} s");
    assert!(lost > 6.0 && lost - 6.0 < 0.5 && hold - lost < 0.05, "{lost} {hold}");
    assert!((land - hold - 2.0).abs() < 0.1, "lands after land_after_link_loss = 2 s: {land} vs {hold}");
    let held = ev.iter().any(|e| {
        e["event"] == "command"
            && e["vehicle"] == 0
            && e["t"].as_f64().unwrap() >= hold
            && e["detail"].as_str().unwrap().contains("DO_SET_MODE")
            && e["detail"].as_str().unwrap().contains("ACCEPTED")
    });
    assert!(held, "vehicle 0 accepted the hold");

    // Emergency stop: every vehicle force-disarmed.
    let (mut child, addr) = serve(&["--duration", "8"], base + 10);
    std::thread::sleep(Duration::from_secs(4));
    let (code, body) = request(&addr, "POST", "/api/v1/commands/estop", Some(TOKEN), "");
    assert_eq!(code, 200, "{body}");
    std::thread::sleep(Duration::from_millis(1500));
    let (_, body) = request(&addr, "GET", "/api/v1/status", None, "");
    let st = json(&body);
    assert_eq!(st["team"]["mode"], "estopped");
    for v in st["vehicles"].as_array().unwrap() {
        assert_eq!(v["armed"], false, "{v}");
    }
    let _ = child.wait();
}

#[test]
fn sigint_mid_mission_leaves_the_team_holding_and_both_logs_complete() {
    let dir = temp_dir("mission-sigint");
    let (journal, tlog) = (dir.join("m.jsonl"), dir.join("m.tlog"));
    let base = 45000 + (std::process::id() % 500) as u16 * 2;
    let (child, addr) = serve(&["--journal", journal.to_str().unwrap(), "--tlog", tlog.to_str().unwrap()], base);
    let long = r#"{"steps": [{"kind": "hold", "duration": 1}, {"kind": "move", "formation": {"offset": [0.5, 0, 0]}, "duration": 20}, {"kind": "land"}]}"#;
    std::thread::sleep(Duration::from_secs(2));
    let (code, body) = request(&addr, "POST", "/api/v1/missions", Some(TOKEN), long);
    assert_eq!(code, 200, "{body}");
    let (code, body) = request(&addr, "POST", "/api/v1/missions/1/start", Some(TOKEN), "");
    assert_eq!(code, 200, "{body}");
    std::thread::sleep(Duration::from_secs(4));
    let (_, body) = request(&addr, "GET", "/api/v1/status", None, "");
    assert_eq!(json(&body)["mission"]["state"], "running", "{body}");
    assert!(Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap().success());
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success());
    // The journal is whole (every line parses) and ends with the hold the stop asked for.
    let text = std::fs::read_to_string(&journal).unwrap();
    let lines: Vec<serde_json::Value> = text.lines().map(json).collect();
    let stopped = lines.iter().position(|l| l["event"] == "stopped").expect("the stop is journaled");
    assert!(lines[stopped]["detail"].as_str().unwrap().contains("Flying; hold requested: true"), "{}", lines[stopped]);
    let stop_t = lines[stopped]["t"].as_f64().unwrap();
    for j in 0..2 {
        let held = lines.iter().any(|l| {
            l["event"] == "command"
                && l["vehicle"] == j
                && l["t"].as_f64().unwrap() >= stop_t - 2.0
                && l["detail"].as_str().unwrap().contains("DO_SET_MODE")
        });
        assert!(held, "vehicle {j} acknowledged the hold");
    }
    assert!(lines.iter().filter(|l| l["kind"] == "status").count() > 60, "status snapshots at 20 Hz");
    // The tlog: whole records to the end.
    let bytes = std::fs::read(&tlog).unwrap();
    let mut at = 0;
    while at < bytes.len() {
        assert!(at + 8 + 12 <= bytes.len() && bytes[at + 8] == 0xFD, "record at {at}");
        let len = bytes[at + 9] as usize;
        let signed = bytes[at + 10] & 1 == 1;
        at += 8 + 10 + len + 2 + if signed { 13 } else { 0 };
    }
    assert_eq!(at, bytes.len(), "no torn record");
}
