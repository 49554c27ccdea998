//! The REST API over a running `skyhose serve --config configs/default.toml` (the emulated
//! fleet): the status document follows the live fleet (vehicles, modes, the hose estimate);
//! unknown paths are JSON errors.

mod common;

use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::Duration;

/// A plain HTTP/1.1 GET: (status code, body).
fn get(addr: &str, path: &str) -> (u16, String) {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    write!(s, "GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n").unwrap();
    let mut raw = String::new();
    s.read_to_string(&mut raw).unwrap();
    let code = raw.split_whitespace().nth(1).and_then(|c| c.parse().ok()).unwrap_or(0);
    let body = raw.split("\r\n\r\n").nth(1).unwrap_or("").to_string();
    (code, body)
}

#[test]
fn the_status_document_follows_the_emulated_fleet() {
    // The shipped default (what `skyhose serve` runs without arguments), on free ports.
    let config = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/default.toml");
    let base = 40000 + (std::process::id() % 1000) as u16 * 2;
    let base = base.to_string();
    let (mut child, addr) =
        common::spawn_serve(&["--config", config, "--duration", "6", "--api", "127.0.0.1:0", "--gcs-port-base", &base]);
    let (code, body) = get(&addr, "/api/v1/health");
    assert_eq!(code, 200, "{body}");
    std::thread::sleep(Duration::from_millis(3500));
    let (code, body) = get(&addr, "/api/v1/status");
    assert_eq!(code, 200, "{body}");
    let doc: serde_json::Value = serde_json::from_str(&body).unwrap();
    eprintln!("status at {} s: {}", doc["t"], &body[..body.len().min(600)]);
    assert!(doc["t"].as_f64().unwrap() > 3.0 && doc["ticks"].as_u64().unwrap() > 250);
    assert!(doc["deadline_misses"].is_u64(), "deadline misses are exposed");
    let vehicles = doc["vehicles"].as_array().unwrap();
    assert_eq!(vehicles.len(), 2);
    for (j, v) in vehicles.iter().enumerate() {
        assert_eq!(v["sysid"], j as u64 + 1);
        // The default fleet waits on the ground, disarmed, for a mission.
        assert_eq!(
            (v["mode"].as_str(), v["armed"].as_bool(), v["offboard"].as_bool()),
            (Some("POSCTL"), Some(false), Some(false))
        );
        assert!(v["rate"].as_f64().unwrap() > 100.0 && !v["silent"].as_bool().unwrap(), "{v}");
        let q: f64 = v["attitude"].as_array().unwrap().iter().map(|c| c.as_f64().unwrap().powi(2)).sum();
        assert!((q - 1.0).abs() < 1e-9);
    }
    assert_eq!(doc["team"]["mode"], "idle");
    let estimate = &doc["estimate"];
    assert_eq!(estimate["points"].as_array().unwrap().len(), 11, "x_0..x_10");
    assert!(estimate["x0_error"].as_f64().unwrap() < 5.0);
    let (code, body) = get(&addr, "/api/v1/nope");
    let err: serde_json::Value = serde_json::from_str(&body).unwrap();
    assert_eq!((code, err["code"].as_str()), (404, Some("not_found")), "{body}");
    assert!(err["message"].as_str().unwrap().contains("/api/v1/nope"));
    let _ = child.wait();
}
