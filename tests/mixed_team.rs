//! A mixed team flown live from the service configuration alone (`[[fleet.vehicle]]`,
//! configs/mixed-team.toml): a PX4 0.85 kg and an ArduPilot 1.5 kg emulated vehicle, each
//! on its own autopilot's loops and protocol. The service takes them over in the air after
//! the estimate settles, identifies both loops, and flies a mission on the redesigned
//! cascade; what it identified is each vehicle's own.

mod common;

use std::io::{Read, Write};
use std::time::{Duration, Instant};

const TOKEN: &str = "mixed-team-token-0123456789";

fn post(addr: &str, path: &str, body: &str) -> (u16, String) {
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    write!(
        s,
        "POST {path} HTTP/1.1\r\nHost: {addr}\r\nAuthorization: Bearer {TOKEN}\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    )
    .unwrap();
    let mut raw = String::new();
    let _ = s.read_to_string(&mut raw);
    let code = raw.split_whitespace().nth(1).and_then(|c| c.parse().ok()).unwrap_or(0);
    (code, raw.split("\r\n\r\n").nth(1).unwrap_or("").to_string())
}

fn status(addr: &str) -> serde_json::Value {
    serde_json::from_str(&common::http_get(addr, "/api/v1/status")).unwrap_or_default()
}

/// Polls the status until `done` holds or `limit` passes; the last status.
fn wait(addr: &str, limit: Duration, done: impl Fn(&serde_json::Value) -> bool) -> serde_json::Value {
    let until = Instant::now() + limit;
    loop {
        let st = status(addr);
        if done(&st) || Instant::now() > until {
            return st;
        }
        std::thread::sleep(Duration::from_millis(250));
    }
}

#[test]
fn a_px4_and_an_ardupilot_vehicle_from_the_config_fly_one_hose_on_their_own_loops() {
    let config = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/mixed-team.toml");
    let journal = std::env::temp_dir().join(format!("skyhose-mixed-{}.jsonl", std::process::id()));
    let port = (45000 + (std::process::id() % 400) * 4).to_string();
    let (mut serve, addr) = common::spawn_serve(&[
        "--config",
        config,
        "--api",
        "127.0.0.1:0",
        "--token",
        TOKEN,
        "--gcs-port-base",
        &port,
        "--journal",
        journal.to_str().unwrap(),
        "--duration",
        "90",
    ]);
    let st = wait(&addr, Duration::from_secs(30), |s| {
        s["team"]["mode"] == "flying"
            && s["vehicles"].as_array().is_some_and(|v| v.iter().all(|v| v["offboard"] == true))
    });
    let modes: Vec<_> = st["vehicles"].as_array().unwrap().iter().map(|v| v["mode"].clone()).collect();
    let reason = st["team"]["reason"].as_str().unwrap_or("").to_string();
    let mission =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/missions/faults.json")).unwrap();
    let (code, body) = post(&addr, "/api/v1/missions", &mission);
    let id = serde_json::from_str::<serde_json::Value>(&body).ok().and_then(|m| m["id"].as_u64()).unwrap_or(1);
    let (start, _) = post(&addr, &format!("/api/v1/missions/{id}/start"), "");
    let record = |addr: &str| -> serde_json::Value {
        serde_json::from_str(&common::http_get(addr, &format!("/api/v1/missions/{id}"))).unwrap_or_default()
    };
    let until = Instant::now() + Duration::from_secs(60);
    let mut ended = record(&addr);
    while ended["state"].as_str().is_none_or(|m| m == "validated" || m == "running") && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(250));
        ended = record(&addr);
    }
    let st_end = status(&addr);
    let _ = serve.kill();
    let _ = serve.wait();
    let events = std::fs::read_to_string(&journal).unwrap_or_default();
    let _ = std::fs::remove_file(&journal);
    assert!(reason.contains("settled on the vehicles' own hold"), "taken over after settling: {reason}");
    assert_eq!(modes, ["OFFBOARD", "GUIDED_NOGPS"], "each vehicle in its own autopilot's mode for setpoints");
    assert!((code, start) == (201, 200) || (code, start) == (200, 200), "mission {code} {body}, start {start}");
    assert_eq!(ended["state"], "completed", "{ended}");
    let loops: Vec<_> = st_end["vehicles"].as_array().unwrap().iter().map(|v| v["attitude_loop"].clone()).collect();
    eprintln!("attitude loops {loops:?}; tracking {}", st_end["tracking"]);
    assert!(loops.iter().all(|l| l.is_object()), "both vehicles identified: {loops:?}");
    let took = events.lines().find(|l| l.contains("fits and design took")).unwrap_or("");
    eprintln!("{took}");
    assert!(!took.is_empty(), "the redesign beside the loop is journalled");
}

#[test]
fn a_rehearsal_of_the_mixed_configuration_flies_its_own_vehicles() {
    use skyhose::config::Scenario;
    use skyhose::config::service::ServiceConfig;
    use skyhose::rehearsal::{Conditions, Rehearsal};
    let path = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/mixed-team.toml"));
    let cfg = ServiceConfig::load(path).unwrap();
    let mission: skyhose::mission::Mission = serde_json::from_str(
        &std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/missions/faults.json")).unwrap(),
    )
    .unwrap();
    let fly = |cfg: &ServiceConfig| {
        let sc = Scenario::load(&cfg.scenario).unwrap();
        Rehearsal::new(cfg, sc, mission.clone(), Conditions::default()).unwrap().fly(1)
    };
    let mixed = fly(&cfg);
    let plain = fly(&ServiceConfig { emulated_vehicles: Vec::new(), ..cfg.clone() });
    let tau = |r: &skyhose::rehearsal::FlightRecord, j: usize| r.identified[j].map_or(f64::NAN, |f| f.x.tau);
    eprintln!(
        "identified τ_x: configured vehicles {:.3} / {:.3} s, without them {:.3} / {:.3} s",
        tau(&mixed, 0),
        tau(&mixed, 1),
        tau(&plain, 0),
        tau(&plain, 1)
    );
    assert_eq!(mixed.outcome, skyhose::rehearsal::Outcome::Completed, "{:?}", mixed.reason);
    // The ArduPilot vehicle answers slower than the PX4 one, and neither is the geometric
    // loop both fly without their entries.
    assert!(tau(&mixed, 1) > 1.1 * tau(&mixed, 0), "the ArduPilot vehicle is its own");
    assert!((tau(&mixed, 1) - tau(&plain, 1)).abs() > 0.1 * tau(&plain, 1), "the configuration's vehicles flew");
}
