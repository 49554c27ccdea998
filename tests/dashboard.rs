//! The dashboard end to end in headless Chromium (Debian's, software rendering; driven by
//! playwright-core from tests/web/*.mjs) against a real `skyhose serve` whose emulated team
//! flies from the start (tests/data/air-site.toml): the 3-D canvas renders, live values
//! change, a mission started from the page with the token shows progress, the emergency stop
//! shows the failsafe state; then the recorded run on `skyhose replay`, seeked with the
//! page's slider. Screenshots go to target/web-artifacts/.

mod common;

use std::process::Command;

fn artifacts() -> std::path::PathBuf {
    let d = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("target/web-artifacts");
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs a browser script; returns its JSON figures (panics with them if it failed).
fn browse(modules: &str, script: &str, args: &[&str]) -> serde_json::Value {
    let run = Command::new("node")
        .arg(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/web").join(script))
        .args(args)
        .env("SKYHOSE_WEB_MODULES", modules)
        .output()
        .expect("node runs");
    let out = String::from_utf8_lossy(&run.stdout);
    eprintln!("{script}: {out}{}", String::from_utf8_lossy(&run.stderr));
    let last = out.lines().last().unwrap_or("{}");
    let doc: serde_json::Value = serde_json::from_str(last).unwrap_or_else(|e| panic!("{e}: {out}"));
    assert!(run.status.success() && doc["ok"] == true, "{script} failed: {doc}");
    doc
}

#[test]
fn the_dashboard_shows_the_team_runs_a_mission_estops_and_replays() {
    let Some(modules) = common::web_modules() else { return };
    let dir = std::env::temp_dir().join(format!("skyhose-dashboard-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let journal = dir.join("dashboard.jsonl");
    let base = (46000 + (std::process::id() % 500) as u16 * 2).to_string();
    let config = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/air-site.toml");
    let (mut serve, addr) = common::spawn_serve(&[
        "--config",
        config,
        "--gcs-port-base",
        &base,
        // Killed once the page's checks end (about 20 s in); on a machine loaded with a busy
        // loop on each core the browser's share of the CPU made them end past 54 s, and a
        // service that had stopped at 60 s could no longer show the emergency stop.
        "--duration",
        "180",
        "--journal",
        journal.to_str().unwrap(),
    ]);
    let out = artifacts();
    let live = browse(
        &modules,
        "dashboard.mjs",
        &[&format!("http://{addr}/"), "test-token-0123456789", out.to_str().unwrap()],
    );
    // The page's figures against the service's own answer.
    assert!(live["canvas"]["lit"].as_f64().unwrap() > 0.01 * live["canvas"]["total"].as_f64().unwrap());
    assert_eq!(live["estop"]["badge"], "estopped");
    let st: serde_json::Value =
        serde_json::from_str(&common::http_get(&addr, "/api/v1/status")).expect("status is JSON");
    assert_eq!(st["team"]["mode"], "estopped", "the service agrees with the page");
    let _ = serve.kill();
    let _ = serve.wait();

    let (mut replay, raddr) =
        common::spawn_api(&["replay", journal.to_str().unwrap(), "--api", "127.0.0.1:0", "--linger", "30"]);
    let replayed = browse(&modules, "replay.mjs", &[&format!("http://{raddr}/"), out.to_str().unwrap()]);
    assert!(replayed["range"][1].as_f64().unwrap() - replayed["range"][0].as_f64().unwrap() > 5.0, "{replayed}");
    let _ = replay.kill();
    let _ = replay.wait();
}

#[test]
fn before_take_off_the_dashboard_shows_the_hose_lying_on_the_ground() {
    let Some(modules) = common::web_modules() else { return };
    let base = (46600 + (std::process::id() % 500) as u16 * 2).to_string();
    let config = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/default.toml");
    let (mut serve, addr) = common::spawn_serve(&[
        "--config",
        config,
        "--api",
        "127.0.0.1:0",
        "--gcs-port-base",
        &base,
        "--duration",
        "40",
    ]);
    let out = artifacts();
    let seen = browse(&modules, "ground.mjs", &[&format!("http://{addr}/"), out.to_str().unwrap()]);
    let st: serde_json::Value = serde_json::from_str(&common::http_get(&addr, "/api/v1/status")).unwrap();
    let _ = serve.kill();
    let _ = serve.wait();
    assert_eq!(seen["on_ground"], true);
    assert_eq!((st["team"]["mode"].as_str(), st["estimate"]["on_ground"].as_bool()), (Some("idle"), Some(true)));
}

#[test]
fn the_mission_panel_rehearses_a_mission_shows_its_report_and_starts_it_on_a_go() {
    let Some(modules) = common::web_modules() else { return };
    let base = (52000 + (std::process::id() % 400) as u16 * 2).to_string();
    let config = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/rehearse-site.toml");
    let (mut serve, addr) = common::spawn_serve(&["--config", config, "--gcs-port-base", &base, "--duration", "400"]);
    let seen = browse(
        &modules,
        "rehearse.mjs",
        &[&format!("http://{addr}/"), "test-token-0123456789", artifacts().to_str().unwrap()],
    );
    // The page's report against the service's own.
    let list: serde_json::Value = serde_json::from_str(&common::http_get(&addr, "/api/v1/rehearsals")).unwrap();
    let report = &list[0]["report"];
    assert_eq!(report["verdict"]["go"], true, "{report}");
    let worst = format!("{:.3} m", report["x0_error"]["worst"].as_f64().unwrap());
    assert!(seen["rehearsal"].as_str().unwrap().contains(&worst), "{seen} vs {worst}");
    let st: serde_json::Value = serde_json::from_str(&common::http_get(&addr, "/api/v1/status")).unwrap();
    assert_eq!(st["mission"]["id"], list[0]["mission"], "the rehearsed mission is the one flying");
    let _ = serve.kill();
    let _ = serve.wait();
}
