//! The control tick's missed deadlines, put down to their cause, against a real `skyhose
//! serve` process flying the emulated team (tests/data/air-site.toml) that the test makes
//! late on purpose, in the two ways a control thread is late that are not its own work:
//! - the whole process stopped (SIGSTOP, then SIGCONT 150 ms later), as a virtual machine's
//!   stalled CPU stops it: its misses are "not scheduled", for about as long as it stood;
//! - its CPU shared with more busy loops than leave it the tenth of a CPU it needs: on the
//!   normal scheduler its misses are "CPU contention"; on SCHED_FIFO (the default, where the
//!   process may have it) there are none of those, counted once the loops spin (at most one
//!   allowed: the kernel's own sections that cannot be preempted).

mod common;

use std::process::{Child, Command};
use std::time::{Duration, Instant};

/// The two tests one at a time: the busy loops of one would make the other's misses.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serve(base: u16, realtime_priority: u8) -> (Child, String) {
    let config = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/air-site.toml");
    let (base, rt) = (base.to_string(), realtime_priority.to_string());
    common::spawn_serve(&["--config", config, "--gcs-port-base", &base, "--duration", "40", "--realtime-priority", &rt])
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
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let (mut child, addr) = serve(49000 + (std::process::id() % 400) as u16 * 2, 0);
    flying(&addr);
    let before = status(&addr);
    let stop = Duration::from_millis(150);
    // The process stood at least from the STOP's return to the CONT's start, and at most
    // from the STOP's start to the CONT's return (each `kill` is a process of its own, slow
    // to start on a loaded machine).
    let before_stop = Instant::now();
    signal(&child, "-STOP");
    let t0 = Instant::now();
    std::thread::sleep(stop);
    let stood_least = t0.elapsed();
    signal(&child, "-CONT");
    let stood_most = before_stop.elapsed();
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
    let (least, most) = (stood_least.as_secs_f64() * 1e3, stood_most.as_secs_f64() * 1e3);
    eprintln!("stood {least:.1} to {most:.1} ms; the miss: {miss}");
    assert_eq!(miss["cause"], "not_scheduled", "{miss}");
    // Stopped at any phase of a 10-ms period, the tick due next waits for the rest.
    assert!(late > least - 12.0 && late < most + 30.0, "late {late} ms, stood {least:.1} to {most:.1} ms");
    assert!(asleep > 0.8 * late && asleep <= late + 1.0, "asleep {asleep} of {late} ms");
    // Its own work is the tick's, with the backlog the stop left in the links' sockets (the
    // poll reads them all: 150 ms of two vehicles' telemetry, 0.5–6.4 ms measured).
    assert!(miss["own_work_ms"].as_f64().unwrap() < 15.0, "{miss}");
}

/// Misses in 3 s of 16 busy loops on the CPU that every thread of the service is put on:
/// (CPU contention, not scheduled, own work), and the control thread's real-time priority.
fn crowded(base: u16, realtime_priority: u8) -> ((u64, u64, u64), u8) {
    let (mut child, addr) = serve(base, realtime_priority);
    flying(&addr);
    let pid = child.id().to_string();
    // A fair share of a seventeenth of the CPU is less than the tenth the control loop needs
    // (1 ms of work each 10 ms).
    assert!(Command::new("taskset").args(["-a", "-p", "-c", "0", &pid]).output().unwrap().status.success());
    let hogs: Vec<Child> = (0..16)
        .map(|_| Command::new("taskset").args(["-c", "0", "sh", "-c", "while :; do :; done"]).spawn().unwrap())
        .collect();
    // Counted from once the loops spin: starting them is the kernel's work (fork, exec,
    // page faults), which on a kernel without full preemption may hold off any thread.
    std::thread::sleep(Duration::from_millis(500));
    let before = status(&addr);
    std::thread::sleep(Duration::from_secs(3));
    let after = status(&addr);
    for mut h in hogs {
        let _ = h.kill();
        let _ = h.wait();
    }
    let _ = child.kill();
    let _ = child.wait();
    let d = |cause| count(&after, cause) - count(&before, cause);
    let t_before = before["t"].as_f64().unwrap();
    for m in after["deadline_miss_causes"]["recent"].as_array().unwrap() {
        if realtime_priority > 0 && m["t"].as_f64().unwrap() > t_before && m["cause"] != "own_work" {
            eprintln!("  {m}");
        }
    }
    let rt = after["realtime_priority"].as_u64().expect("the status tells the control thread's priority") as u8;
    ((d("cpu_contention"), d("not_scheduled"), d("own_work")), rt)
}

#[test]
fn a_crowded_cpu_makes_misses_of_cpu_contention_on_the_normal_scheduler_and_none_on_sched_fifo() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let ((contention, asleep, own), rt) = crowded(50000 + (std::process::id() % 400) as u16 * 2, 0);
    eprintln!("normal scheduler, misses in 3 s: contention {contention}, not scheduled {asleep}, own work {own}");
    assert_eq!(rt, 0);
    assert!(contention >= 10, "contention {contention}");
    // A tick's own work is about 1 ms; stalls of the machine may add a few of the others.
    assert!(contention > 4 * (asleep + own), "contention {contention}, not scheduled {asleep}, own work {own}");

    // The default: SCHED_FIFO 50, where the service may have it (CAP_SYS_NICE or root).
    let ((contention, asleep, own), rt) = crowded(51000 + (std::process::id() % 400) as u16 * 2, 50);
    eprintln!("SCHED_FIFO {rt}, misses in 3 s: contention {contention}, not scheduled {asleep}, own work {own}");
    if rt == 0 {
        eprintln!("skipping the SCHED_FIFO half: this process may not have it (no CAP_SYS_NICE)");
        return;
    }
    assert_eq!(rt, 50);
    // A SCHED_FIFO thread waits for no busy loop. The kernel (not PREEMPT_RT) may still hold
    // it off in a section of its own that cannot be preempted: one such miss in 3 s was seen
    // once on a CI machine (before the count began after the loops' start), against more
    // than a hundred here on the normal scheduler.
    assert!(contention <= 1, "a SCHED_FIFO thread waits for no busy loop: {contention} misses of contention");
}
