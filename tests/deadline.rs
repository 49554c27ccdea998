//! The control tick's missed deadlines, put down to their cause, against a real `skyhose
//! serve` process flying the emulated team (tests/data/air-site.toml) that the test makes
//! late on purpose, in the two ways a control thread is late that are not its own work:
//! - the whole process stopped (SIGSTOP, then SIGCONT 150 ms later), as a virtual machine's
//!   stalled CPU stops it: its misses are "not scheduled", for about as long as it stood;
//! - its CPU shared with more busy loops than leave it the tenth of a CPU it needs: its
//!   misses are "CPU contention".

mod common;

use std::process::{Child, Command};
use std::time::{Duration, Instant};

fn serve(base: u16) -> (Child, String) {
    let config = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/air-site.toml");
    common::spawn_serve(&["--config", config, "--gcs-port-base", &base.to_string(), "--duration", "40"])
}

fn status(addr: &str) -> serde_json::Value {
    let body = common::http_get(addr, "/api/v1/status");
    serde_json::from_str(&body).unwrap_or_else(|e| panic!("{e}: {body}"))
}

fn count(s: &serde_json::Value, cause: &str) -> u64 {
    s["deadline_miss_causes"][cause].as_u64().unwrap_or_else(|| panic!("no {cause} in {}", s["deadline_miss_causes"]))
}

/// Waits until the team flies under the LQR with a few hundred ticks run.
fn flying(addr: &str) {
    let until = Instant::now() + Duration::from_secs(30);
    while Instant::now() < until {
        let s = status(addr);
        if s["team"]["mode"] == "flying" && s["ticks"].as_u64() > Some(300) {
            return;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    panic!("the team did not fly: {}", status(addr)["team"]);
}

fn signal(child: &Child, sig: &str) {
    assert!(Command::new("kill").args([sig, &child.id().to_string()]).status().unwrap().success());
}

#[test]
fn a_stopped_process_misses_its_deadline_for_not_being_scheduled() {
    let (mut child, addr) = serve(49000 + (std::process::id() % 400) as u16 * 2);
    flying(&addr);
    let before = status(&addr);
    let stop = Duration::from_millis(150);
    signal(&child, "-STOP");
    let t0 = Instant::now();
    std::thread::sleep(stop);
    signal(&child, "-CONT");
    let stood = t0.elapsed();
    std::thread::sleep(Duration::from_millis(500));
    let after = status(&addr);
    let _ = child.kill();
    let _ = child.wait();

    let new = count(&after, "not_scheduled") - count(&before, "not_scheduled");
    assert!(new >= 1, "no miss put down to not being scheduled: {}", after["deadline_miss_causes"]);
    // The stall's miss: late by about the time the process stood, nearly all of it asleep.
    let t_before = before["t"].as_f64().unwrap();
    let recent = after["deadline_miss_causes"]["recent"].as_array().unwrap();
    let miss = recent
        .iter()
        .filter(|m| m["t"].as_f64().unwrap() > t_before)
        .max_by(|a, b| a["late_ms"].as_f64().unwrap().total_cmp(&b["late_ms"].as_f64().unwrap()))
        .expect("the stall's miss is listed");
    let late = miss["late_ms"].as_f64().unwrap();
    let asleep = miss["not_scheduled_ms"].as_f64().unwrap();
    let stood_ms = stood.as_secs_f64() * 1e3;
    eprintln!("stood {stood_ms:.1} ms; the miss: {miss}");
    assert_eq!(miss["cause"], "not_scheduled", "{miss}");
    // Stopped at any phase of a 10-ms period, the tick due next waits for the rest.
    assert!(late > stood_ms - 12.0 && late < stood_ms + 30.0, "late {late} ms, stood {stood_ms} ms");
    assert!(asleep > 0.8 * late && asleep <= late + 1.0, "asleep {asleep} of {late} ms");
    assert!(miss["own_work_ms"].as_f64().unwrap() < 5.0 && miss["queued_ms"].as_f64().unwrap() < 5.0, "{miss}");
}

#[test]
fn a_crowded_cpu_makes_misses_of_cpu_contention() {
    let (mut child, addr) = serve(50000 + (std::process::id() % 400) as u16 * 2);
    flying(&addr);
    let pid = child.id().to_string();
    // Every thread of the service on CPU 0, with 16 busy loops: a fair share of a seventeenth
    // of the CPU is less than the tenth the control loop needs (1 ms of work each 10 ms).
    assert!(Command::new("taskset").args(["-a", "-p", "-c", "0", &pid]).output().unwrap().status.success());
    let before = status(&addr);
    let hogs: Vec<Child> = (0..16)
        .map(|_| Command::new("taskset").args(["-c", "0", "sh", "-c", "while :; do :; done"]).spawn().unwrap())
        .collect();
    std::thread::sleep(Duration::from_secs(3));
    for mut h in hogs {
        let _ = h.kill();
        let _ = h.wait();
    }
    std::thread::sleep(Duration::from_millis(500));
    let after = status(&addr);
    let _ = child.kill();
    let _ = child.wait();

    let d = |cause| count(&after, cause) - count(&before, cause);
    let (contention, asleep, own) = (d("cpu_contention"), d("not_scheduled"), d("own_work"));
    eprintln!("misses in 3 s: contention {contention}, not scheduled {asleep}, own work {own}");
    assert!(contention >= 10, "contention {contention}: {}", after["deadline_miss_causes"]);
    // A tick's own work is about 1 ms; stalls of the machine may add a few of the others.
    assert!(contention > 4 * (asleep + own), "contention {contention}, not scheduled {asleep}, own work {own}");
}
