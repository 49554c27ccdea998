//! What an anonymous reader can cost: a flood of live-stream connections that never read is
//! held to the stream cap (the rest 503 with Retry-After), the stalled ones are closed, the
//! service's memory stays bounded and its control loop keeps its deadlines; reads need the
//! token when configured so (by default, when the API listens beyond loopback).

mod common;

use std::io::{Read, Write};
use std::net::TcpStream;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The two tests each run a service; one at a time, so neither's CPU is charged to the other.
static ONE_SERVICE: Mutex<()> = Mutex::new(());

fn rss_kib(pid: u32) -> u64 {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    s.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next()?.parse().ok())
        .unwrap_or(0)
}

fn config(dir: &std::path::Path, api: &str, offset: u16) -> std::path::PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let scenario = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/scenarios/setpoint-2quad.toml");
    let path = dir.join("service.toml");
    let port = 44000 + (std::process::id() % 500) as u16 * 8 + offset;
    std::fs::write(
        &path,
        format!(
            "scenario = \"{scenario}\"\n[fleet]\nemulate = true\ngcs_port_base = {port}\n[control]\nengage = true\n\
             [api]\nlisten = \"127.0.0.1:0\"\ntoken = \"reader-test-token-0123456789\"\n{api}\n\
             [safety]\ngeofence_min = [-6.0, -6.0, -2.5]\ngeofence_max = [6.0, 6.0, 4.0]\nground = -2.5\nmin_separation = 0.15\n"
        ),
    )
    .unwrap();
    path
}

/// The status line and headers of `GET path` (with `auth`), reading at most a little.
fn head(addr: &str, path: &str, auth: Option<&str>) -> String {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let auth = auth.map(|t| format!("Authorization: Bearer {t}\r\n")).unwrap_or_default();
    write!(s, "GET {path} HTTP/1.1\r\nHost: {addr}\r\n{auth}Connection: close\r\n\r\n").unwrap();
    let mut buf = [0u8; 1024];
    let n = s.read(&mut buf).unwrap_or(0);
    String::from_utf8_lossy(&buf[..n]).into_owned()
}

#[test]
fn a_flood_of_unread_streams_is_capped_dropped_counted_and_costs_bounded_memory() {
    let _one = ONE_SERVICE.lock().unwrap_or_else(|e| e.into_inner());
    let dir = std::env::temp_dir().join(format!("skyhose-readers-{}", std::process::id()));
    let cfg = config(&dir, "max_streams = 32\nstall_seconds = 3", 0);
    let (mut serve, addr) = common::spawn_serve(&["--config", cfg.to_str().unwrap(), "--duration", "40"]);
    std::thread::sleep(Duration::from_secs(3));
    let pid = serve.id();
    let rss0 = rss_kib(pid);
    // 400 clients ask for the stream and never read it.
    let mut flood = Vec::new();
    let (mut ok, mut refused, mut retry_after) = (0, 0, 0);
    for _ in 0..400 {
        let mut s = TcpStream::connect(&addr).unwrap();
        write!(s, "GET /api/v1/stream HTTP/1.1\r\nHost: {addr}\r\n\r\n").unwrap();
        flood.push(s);
    }
    // Each answer's first bytes (the status line) arrive before the client stops reading.
    for s in &mut flood {
        s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
        let mut buf = [0u8; 512];
        let n = s.read(&mut buf).unwrap_or(0);
        let text = String::from_utf8_lossy(&buf[..n]);
        if text.starts_with("HTTP/1.1 200") {
            ok += 1;
        } else if text.starts_with("HTTP/1.1 503") {
            refused += 1;
            retry_after += usize::from(text.to_ascii_lowercase().contains("retry-after: 5"));
        }
    }
    let mut peak = 0;
    let until = Instant::now() + Duration::from_secs(12);
    while Instant::now() < until {
        peak = peak.max(rss_kib(pid));
        std::thread::sleep(Duration::from_millis(200));
    }
    let st: serde_json::Value = serde_json::from_str(&common::http_get(&addr, "/api/v1/status")).unwrap();
    let r = &st["readers"];
    eprintln!(
        "accepted {ok}, refused {refused} ({retry_after} with Retry-After); RSS {rss0} → peak {peak} KiB; readers {r}; deadline misses {} ({})",
        st["deadline_misses"], st["deadline_miss_causes"]
    );
    let _ = serve.kill();
    let _ = serve.wait();
    drop(flood);
    assert_eq!((ok, refused, retry_after), (32, 368, 368), "the cap holds; the rest are told to retry");
    assert_eq!(r["streams_refused"], 368, "{r}");
    assert!(r["stalled"].as_u64().unwrap() >= 32, "every unread stream closed once stalled: {r}");
    assert_eq!(r["streams"], 0, "their places are free again: {r}");
    assert!(peak < rss0 + 64 * 1024, "memory stays within 64 MiB of its start: {rss0} → {peak} KiB");
    // What the flood could cause: the control thread waiting for a CPU the readers hold, or
    // its own work slowed. A virtual CPU stalled by the host ("not scheduled": neither
    // running nor runnable) is the machine's; on a shared VM it came to 23-59 misses, in
    // bursts of ~11 ms, at this commit and the one before alike. Inside such a burst a few
    // misses read as contention too (11 of 130 on CI at cb04772, all within 2 s of host
    // stalls), so the bound is 2 % of the ticks: an unbounded flood (400 streams serialised
    // at the stream's rate) costs far more than that.
    let causes = &st["deadline_miss_causes"];
    let ours = ["own_work", "cpu_contention", "unknown"].iter().map(|k| causes[k].as_u64().unwrap()).sum::<u64>();
    let ticks = st["ticks"].as_u64().unwrap();
    assert!(
        ours <= (ticks / 50).max(5),
        "the control loop keeps its deadlines: {ours} misses of its own or from contention in {ticks} ticks: {causes}"
    );
    assert_eq!(st["team"]["mode"], "flying");
}

#[test]
fn reads_need_the_token_when_configured_so() {
    let _one = ONE_SERVICE.lock().unwrap_or_else(|e| e.into_inner());
    let dir = std::env::temp_dir().join(format!("skyhose-readers-token-{}", std::process::id()));
    let cfg = config(&dir, "reads_need_token = true", 4);
    let (mut serve, addr) = common::spawn_serve(&["--config", cfg.to_str().unwrap(), "--duration", "20"]);
    let token = "reader-test-token-0123456789";
    std::thread::sleep(Duration::from_secs(2));
    let without = head(&addr, "/api/v1/status", None);
    let with = head(&addr, "/api/v1/status", Some(token));
    let stream = head(&addr, &format!("/api/v1/stream?token={token}"), None);
    let health = head(&addr, "/api/v1/health", None);
    let page = head(&addr, "/", None);
    // The count reaches the status with the next one the control loop publishes.
    std::thread::sleep(Duration::from_millis(500));
    let st: serde_json::Value = {
        let mut s = TcpStream::connect(&addr).unwrap();
        write!(
            s,
            "GET /api/v1/status HTTP/1.1\r\nHost: {addr}\r\nAuthorization: Bearer {token}\r\nConnection: close\r\n\r\n"
        )
        .unwrap();
        let mut raw = String::new();
        let _ = s.read_to_string(&mut raw);
        serde_json::from_str(raw.split("\r\n\r\n").nth(1).unwrap()).unwrap()
    };
    let _ = serve.kill();
    let _ = serve.wait();
    assert!(without.starts_with("HTTP/1.1 401") && without.contains("reads need the token"), "{without}");
    assert!(with.starts_with("HTTP/1.1 200"), "{with}");
    assert!(stream.starts_with("HTTP/1.1 200") && stream.contains("text/event-stream"), "{stream}");
    assert!(health.starts_with("HTTP/1.1 200") && page.starts_with("HTTP/1.1 200"), "{health}\n{page}");
    assert_eq!(
        (st["readers"]["reads_need_token"].as_bool(), st["readers"]["unauthorized_reads"].as_u64()),
        (Some(true), Some(1)),
        "{} at t = {} ({} ticks)",
        st["readers"],
        st["t"],
        st["ticks"]
    );
}
