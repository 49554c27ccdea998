//! `skyhose rehearse` end to end: the same seeds give the same flights bit for bit whatever
//! the threads or the shards (the records but for their wall time, and the reports whole);
//! shards merged give the unsharded report; a flight rerun alone is the same flight; the
//! thresholds turn a report into go or no-go; bad inputs are named.

use std::path::{Path, PathBuf};
use std::process::Command;

use skyhose::rehearsal::{FlightRecord, Outcome, Report};

const BIN: &str = env!("CARGO_BIN_EXE_skyhose");
// Offset-free: the conditions below include a gust, which the emulated accelerometer feels;
// the filter without disturbance states diverges on some of those draws (measured: 10 of 16
// complete, against 15 of 16 offset-free), and this test is about reproducibility.
const CONFIG: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/bench-air-offset-free.toml");
const MISSION: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/missions/faults.json");

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("skyhose-rehearse-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn rehearse(args: &[&str]) -> (bool, String) {
    let o = Command::new(BIN).arg("rehearse").args(args).output().unwrap();
    let text = String::from_utf8_lossy(&o.stdout).to_string() + &String::from_utf8_lossy(&o.stderr);
    (o.status.success(), text)
}

fn records(path: &Path) -> Vec<FlightRecord> {
    std::fs::read_to_string(path).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

fn untimed(mut r: Vec<FlightRecord>) -> Vec<FlightRecord> {
    r.sort_by_key(|f| f.seed);
    r.into_iter().map(|f| FlightRecord { wall_seconds: 0.0, ..f }).collect()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn the_same_seeds_fly_the_same_whatever_the_threads_or_shards_and_merge_into_the_same_report() {
    let d = dir("determinism");
    let conditions = d.join("conditions.toml");
    // Conditions that vary every kind of draw, a gust included.
    std::fs::write(
        &conditions,
        "[sensors]\nnoise_scale = { uniform = [0.8, 1.5] }\nloss = { uniform = [0.0, 0.1] }\njitter = 0.01\n\
         [plant]\nhose_mass_scale = { normal = [1.0, 0.05] }\nthrust_effectiveness = { uniform = [0.92, 1.0] }\n\
         [gusts]\ncount = 1\npeak = { uniform = [0.0, 0.5] }\nduration = 2.0\n",
    )
    .unwrap();
    let common = ["--config", CONFIG, "--mission", MISSION, "--conditions", s(&conditions), "--seeds", "6"];
    let run = |name: &str, extra: &[&str]| {
        let (out, report) = (d.join(format!("{name}.jsonl")), d.join(format!("{name}.json")));
        let mut args: Vec<&str> = common.to_vec();
        args.extend_from_slice(&["--out", s(&out), "--report", s(&report)]);
        args.extend_from_slice(extra);
        let (ok, text) = rehearse(&args);
        assert!(ok, "{name}: {text}");
        (records(&out), std::fs::read_to_string(&report).unwrap(), text)
    };
    let (one, one_report, text) = run("one", &["--jobs", "1"]);
    eprintln!("{text}");
    let (two, two_report, _) = run("two", &["--jobs", "2"]);
    assert_eq!(one.len(), 6);
    assert_eq!(untimed(one.clone()), untimed(two), "one thread and two fly the same flights");
    assert_eq!(one_report, two_report, "and report the same");
    // Four shards, merged.
    let mut shard_files = Vec::new();
    for i in 0..4 {
        let out = d.join(format!("shard{i}.jsonl"));
        let shard = format!("{i}/4");
        let mut args: Vec<&str> = common.to_vec();
        args.extend_from_slice(&["--shard", &shard, "--jobs", "1", "--out", s(&out)]);
        let (ok, text) = rehearse(&args);
        assert!(ok, "shard {i}: {text}");
        shard_files.push(out);
    }
    let merged = d.join("merged.json");
    let mut args = vec!["merge"];
    args.extend(shard_files.iter().map(|p| s(p)));
    args.extend_from_slice(&["--conditions", s(&conditions), "--report", s(&merged), "--seeds", "6"]);
    let (ok, text) = rehearse(&args);
    assert!(ok, "merge: {text}");
    assert_eq!(std::fs::read_to_string(&merged).unwrap(), one_report, "the merged report is the unsharded one");
    let sharded: Vec<FlightRecord> = shard_files.iter().flat_map(|f| records(f)).collect();
    assert_eq!(untimed(sharded), untimed(one.clone()));
    // A merge that overlaps or falls short is refused.
    let (ok, text) = rehearse(&["merge", s(&shard_files[0]), s(&shard_files[0])]);
    assert!(!ok && text.contains("appears twice"), "{text}");
    let (ok, text) = rehearse(&["merge", s(&shard_files[0]), "--seeds", "6"]);
    assert!(!ok && text.contains("--seeds 6"), "{text}");
    // The worst flight, rerun alone, is the same flight.
    let report: Report = serde_json::from_str(&one_report).unwrap();
    let worst = report.worst[0].seed;
    let alone = d.join("alone.jsonl");
    let seed = worst.to_string();
    let mut args: Vec<&str> = common[..6].to_vec();
    args.extend_from_slice(&["--seed", &seed, "--out", s(&alone)]);
    let (ok, text) = rehearse(&args);
    assert!(ok, "{text}");
    let again = untimed(records(&alone));
    assert_eq!(again.as_slice(), &untimed(one.clone())[one.iter().position(|f| f.seed == worst).unwrap()..][..1]);
    // The flights differ from seed to seed, and the mission flies.
    assert!(one.windows(2).all(|w| w[0].conditions != w[1].conditions));
    // Over 32 seeds of these conditions 28 flights complete (30 before the service filter's
    // vertical disturbance), the others end in a safety response: most of these six fly it
    // whole, and none flies without a defined end.
    let completed: Vec<_> = one.iter().filter(|f| f.outcome == Outcome::Completed).collect();
    assert!(completed.len() >= 5, "{one:?}");
    assert!(one.iter().all(|f| f.outcome == Outcome::Completed || !f.failsafes.is_empty()), "{one:?}");
    assert!(completed.iter().all(|f| f.worst_x0_error.is_some_and(|e| e > 1e-4 && e < 0.5)), "{one:?}");
    assert!(completed.iter().all(|f| (f.flown - 14.0).abs() < 0.05), "the whole mission flown");
}

#[test]
fn thresholds_decide_go_and_bad_inputs_are_named() {
    let d = dir("verdict");
    let strict = d.join("strict.toml");
    std::fs::write(&strict, "[thresholds]\nmax_p95_error = 0.0001\n").unwrap();
    let lenient = d.join("lenient.toml");
    std::fs::write(&lenient, "[thresholds]\nmax_p95_error = 1.0\nmax_worst_error = 1.0\n").unwrap();
    let fly = |c: &Path| {
        let report = d.join("r.json");
        let (ok, text) = rehearse(&[
            "--config",
            CONFIG,
            "--mission",
            MISSION,
            "--conditions",
            s(c),
            "--seeds",
            "2",
            "--report",
            s(&report),
        ]);
        assert!(ok, "{text}");
        let r: Report = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
        (r, text)
    };
    let (r, text) = fly(&strict);
    assert!(!r.verdict.go && r.verdict.missed[0].contains("p95 error"), "{:?}", r.verdict);
    assert!(text.contains("NO-GO"), "{text}");
    let (r, text) = fly(&lenient);
    assert!(r.verdict.go && text.contains("GO"), "{:?}: {text}", r.verdict);
    // The HTML page: self-contained, with its figures.
    let html = d.join("r.html");
    let (ok, text) = rehearse(&["--config", CONFIG, "--mission", MISSION, "--seeds", "2", "--report", s(&html)]);
    assert!(ok, "{text}");
    let page = std::fs::read_to_string(&html).unwrap();
    assert!(page.matches("<svg").count() >= 3 && !page.contains("<script") && !page.contains("https://"));
    // Bad inputs, named.
    let bad = d.join("bad.toml");
    std::fs::write(&bad, "[plant]\nmotor_lag = { uniform = [0.03, 0.01] }\n").unwrap();
    let (ok, text) = rehearse(&["--config", CONFIG, "--mission", MISSION, "--conditions", s(&bad)]);
    assert!(!ok && text.contains("plant.motor_lag") && text.contains("0.03"), "{text}");
    let mission = d.join("m.json");
    std::fs::write(&mission, r#"{"steps": [{"kind": "hold", "duration": -1}]}"#).unwrap();
    let (ok, text) = rehearse(&["--config", CONFIG, "--mission", s(&mission)]);
    assert!(!ok && text.contains("duration"), "{text}");
    let (ok, text) = rehearse(&["--config", CONFIG, "--mission", MISSION, "--shard", "4/4"]);
    assert!(!ok && text.contains("4/4"), "{text}");
}

mod common;

fn request(addr: &str, method: &str, path: &str, body: &str) -> (u16, serde_json::Value) {
    use std::io::{Read, Write};
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    let req = format!(
        "{method} {path} HTTP/1.1\r\nHost: t\r\nAuthorization: Bearer test-token-0123456789\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    );
    s.write_all(req.as_bytes()).unwrap();
    let mut out = String::new();
    s.read_to_string(&mut out).unwrap();
    let status = out[9..12].parse().unwrap();
    let json = out.split("\r\n\r\n").nth(1).and_then(|b| serde_json::from_str(b).ok()).unwrap_or_default();
    (status, json)
}

/// Rehearses stored mission `id` over the API and waits for its report.
fn rehearsed(addr: &str, id: u64) -> serde_json::Value {
    let (code, job) = request(addr, "POST", &format!("/api/v1/missions/{id}/rehearse"), "");
    assert_eq!(code, 200, "{job}");
    let rid = job["id"].as_u64().unwrap();
    // Rehearsals run at nice 10: on a loaded machine they take longer.
    for _ in 0..3000 {
        let (code, j) = request(addr, "GET", &format!("/api/v1/rehearsals/{rid}"), "");
        assert_eq!(code, 200, "{j}");
        if j["state"] == "done" {
            return j;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    panic!("rehearsal {rid} did not finish in 300 s");
}

#[test]
fn over_the_api_a_mission_rehearses_on_the_live_configuration_and_starts_only_on_a_go() {
    let config = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/rehearse-site.toml");
    let base = (47400 + (std::process::id() % 300) as u16 * 2).to_string();
    let (mut serve, addr) = common::spawn_serve(&["--config", config, "--gcs-port-base", &base, "--duration", "400"]);
    // The site's conditions put a 2 m/s² gust 8 s into every mission: the short one is done
    // by then, the long one flies through it.
    let gentle = r#"{"steps": [{"kind": "hold", "duration": 2}, {"kind": "move", "formation": {"offset": [0.3, 0, 0]}, "duration": 4}]}"#;
    let long = r#"{"steps": [{"kind": "hold", "duration": 2}, {"kind": "move", "formation": {"offset": [0.3, 0, 0]}, "duration": 4}, {"kind": "hold", "duration": 6}]}"#;
    let (code, g) = request(&addr, "POST", "/api/v1/missions", gentle);
    assert_eq!(code, 200, "{g}");
    let (code, h) = request(&addr, "POST", "/api/v1/missions", long);
    assert_eq!(code, 200, "{h}");
    let (gid, hid) = (g["id"].as_u64().unwrap(), h["id"].as_u64().unwrap());
    // Not rehearsed: refused, and the reason says what to do.
    let (code, e) = request(&addr, "POST", &format!("/api/v1/missions/{gid}/start"), "");
    assert!(code == 409 && e["message"].as_str().unwrap().contains("no finished rehearsal"), "{code} {e}");
    // Bad bodies and ids are named.
    let (code, e) = request(&addr, "POST", &format!("/api/v1/missions/{gid}/rehearse"), r#"{"seeds": 0}"#);
    assert!(code == 400 && e["message"].as_str().unwrap().contains("seeds = 0"), "{code} {e}");
    let (code, _) = request(&addr, "GET", "/api/v1/rehearsals/99", "");
    assert_eq!(code, 404);
    // The long mission rehearses to a no-go and stays refused.
    let r = rehearsed(&addr, hid);
    eprintln!("long: {}", r["report"]["verdict"]);
    assert_eq!(r["seeds"], 4);
    assert_eq!(r["report"]["verdict"]["go"], false, "{}", r["report"]);
    let (code, e) = request(&addr, "POST", &format!("/api/v1/missions/{hid}/start"), "");
    assert!(code == 409 && e["message"].as_str().unwrap().contains("no-go"), "{code} {e}");
    // The gentle one rehearses to a go, and starts.
    let r = rehearsed(&addr, gid);
    eprintln!("gentle: {} {}", r["report"]["verdict"], r["report"]["x0_error"]);
    assert_eq!((r["flown"].as_u64(), r["report"]["flights"].as_u64()), (Some(4), Some(4)));
    assert_eq!(r["report"]["verdict"]["go"], true, "{}", r["report"]);
    let (code, m) = request(&addr, "POST", &format!("/api/v1/missions/{gid}/start"), "");
    assert_eq!(code, 200, "{m}");
    assert_eq!(m["state"], "running");
    let (code, list) = request(&addr, "GET", "/api/v1/rehearsals", "");
    assert!(code == 200 && list.as_array().unwrap().len() == 2, "{list}");
    let _ = serve.kill();
    let _ = serve.wait();
}
