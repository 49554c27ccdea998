//! Fuzzing on stable (no nightly here, so cargo-fuzz's coverage-guided runs live in `fuzz/`
//! for long runs; see `fuzz/README.md`): every kept input of `fuzz/corpus/<target>/` goes
//! through its target, then seeded mutations of them (byte flips, inserts, deletes,
//! duplicated and spliced chunks; for MAVLink half of them with the checksum made right
//! again, so that the decoder's field handling is reached, not only its CRC check). The
//! targets: MAVLink datagrams → domain types → the flight manager; configuration files;
//! missions; the API's request bodies through the real router. A panic is saved to
//! `target/fuzz-crashes/` and fails the test. `SKYHOSE_FUZZ_SECONDS=600` runs each target
//! for that long instead of a fixed number of mutations.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;

use skyhose::math::rng::Rng;

/// Mutations per target in the test command's short run.
const SHORT_RUN: usize = 3000;

fn corpus(target: &str) -> Vec<Vec<u8>> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fuzz/corpus").join(target);
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    files.sort();
    let seeds: Vec<Vec<u8>> = files.iter().map(|f| std::fs::read(f).unwrap()).collect();
    assert!(!seeds.is_empty(), "{}: an empty corpus", dir.display());
    seeds
}

fn below(rng: &mut Rng, n: usize) -> usize {
    ((rng.uniform() * n as f64) as usize).min(n.saturating_sub(1))
}

/// One mutant of a seed: 1 to 8 random edits.
fn mutate(rng: &mut Rng, seeds: &[Vec<u8>]) -> Vec<u8> {
    let mut d = seeds[below(rng, seeds.len())].clone();
    for _ in 0..1 + below(rng, 8) {
        let at = below(rng, d.len().max(1));
        match below(rng, 7) {
            0 if !d.is_empty() => d[at] ^= 1 << below(rng, 8),
            1 if !d.is_empty() => d[at] = (rng.uniform() * 256.0) as u8,
            2 => d.insert(at.min(d.len()), (rng.uniform() * 256.0) as u8),
            3 if !d.is_empty() => {
                d.remove(at);
            }
            4 if !d.is_empty() => {
                let end = (at + 1 + below(rng, 16)).min(d.len());
                let chunk = d[at..end].to_vec();
                let to = below(rng, d.len() + 1);
                d.splice(to..to, chunk);
            }
            5 => {
                let other = &seeds[below(rng, seeds.len())];
                let from = below(rng, other.len().max(1));
                d.truncate(at);
                d.extend_from_slice(&other[from.min(other.len())..]);
            }
            _ if !d.is_empty() => {
                // An "interesting" value: 0, −1, max, or a NaN's bytes.
                let special: [&[u8]; 4] = [&[0], &[0xff], &[0x7f, 0xff], &[0x00, 0x00, 0xc0, 0x7f]];
                let s = special[below(rng, special.len())];
                for (k, b) in s.iter().enumerate() {
                    if at + k < d.len() {
                        d[at + k] = *b;
                    }
                }
            }
            _ => {}
        }
    }
    d
}

/// X.25 (MCRF4XX), MAVLink's checksum.
fn crc_x25(bytes: &[u8]) -> u16 {
    let mut crc: u16 = 0xffff;
    for &b in bytes {
        let mut t = b ^ (crc & 0xff) as u8;
        t ^= t << 4;
        crc = (crc >> 8) ^ (u16::from(t) << 8) ^ (u16::from(t) << 3) ^ (u16::from(t) >> 4);
    }
    crc
}

/// Makes a MAVLink 2 frame's checksum right again for its (mutated) header and payload.
fn refix_crc(frame: &mut [u8]) {
    if frame.len() < 12 || frame[0] != 0xfd {
        return;
    }
    let len = usize::from(frame[1]);
    if frame.len() < 10 + len + 2 {
        return;
    }
    let id = u32::from(frame[7]) | u32::from(frame[8]) << 8 | u32::from(frame[9]) << 16;
    let extra = <mavlink::dialects::common::MavMessage as mavlink::Message>::extra_crc(id);
    let mut covered = frame[1..10 + len].to_vec();
    covered.push(extra);
    let crc = crc_x25(&covered);
    frame[10 + len] = (crc & 0xff) as u8;
    frame[11 + len] = (crc >> 8) as u8;
}

/// Runs `target` on the corpus, then on mutants, catching panics; returns (inputs run,
/// crashes saved).
fn fuzz(name: &str, mut target: impl FnMut(&[u8]), fix_crc: bool, seed: u64) -> (usize, Vec<PathBuf>) {
    let seeds = corpus(name);
    let crashes_dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/fuzz-crashes");
    let mut crashes = Vec::new();
    let mut run = |data: &[u8], k: usize, crashes: &mut Vec<PathBuf>| {
        if catch_unwind(AssertUnwindSafe(|| target(data))).is_err() {
            std::fs::create_dir_all(&crashes_dir).unwrap();
            let f = crashes_dir.join(format!("{name}-{k}.bin"));
            std::fs::write(&f, data).unwrap();
            crashes.push(f);
        }
    };
    for (k, s) in seeds.iter().enumerate() {
        run(s, k, &mut crashes);
    }
    let mut rng = Rng::new(seed);
    let deadline = std::env::var("SKYHOSE_FUZZ_SECONDS")
        .ok()
        .and_then(|s| s.parse::<f64>().ok())
        .map(|s| std::time::Instant::now() + std::time::Duration::from_secs_f64(s));
    let mut k = 0;
    while deadline.map_or(k < SHORT_RUN, |d| std::time::Instant::now() < d) {
        let mut m = mutate(&mut rng, &seeds);
        if fix_crc && k % 2 == 0 {
            refix_crc(&mut m);
        }
        run(&m, seeds.len() + k, &mut crashes);
        k += 1;
    }
    eprintln!("{name}: {} corpus inputs and {k} mutants, {} crashes", seeds.len(), crashes.len());
    (seeds.len() + k, crashes)
}

#[test]
fn mavlink_datagrams_never_panic_the_flight_manager() {
    // The target's own asserts (the status serialises) stay panics: those are findings.
    let mut t = skyhose::fuzzing::MavlinkTarget::default();
    let (_, crashes) = fuzz("mavlink", |d| t.run(d), true, 1);
    assert!(crashes.is_empty(), "{crashes:?}");
}

#[test]
fn configuration_files_never_panic_the_parsers() {
    let (_, crashes) = fuzz("config", skyhose::fuzzing::config, false, 2);
    assert!(crashes.is_empty(), "{crashes:?}");
}

#[test]
fn missions_never_panic_validation() {
    let mut t = skyhose::fuzzing::MissionTarget::default();
    let (_, crashes) = fuzz("mission", |d| t.run(d), false, 3);
    assert!(crashes.is_empty(), "{crashes:?}");
}

/// The API's bodies through the real router (no sockets), its commands answered by a
/// flight manager: every answer is one of the documented statuses with a JSON error body,
/// never a 5xx other than 503 and never a panic.
#[test]
fn api_bodies_get_documented_answers() {
    use axum::body::Body;
    use axum::http::Request;
    use tower::ServiceExt;

    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    let (cmd_tx, mut cmd_rx) = tokio::sync::mpsc::channel::<skyhose::service::serve::ApiRequest>(4);
    let (_status_tx, status_rx) = tokio::sync::watch::channel(skyhose::api::Published::default());
    let state = skyhose::api::ApiState {
        status: status_rx,
        commands: Some(cmd_tx),
        token: std::sync::Arc::from("fuzz-token"),
        config: std::sync::Arc::new(serde_json::json!({})),
        replay: None,
        limits: Default::default(),
        readers: Default::default(),
        rehearsals: None,
    };
    let app = skyhose::api::router(state);
    let mut fm = skyhose::fuzzing::MissionTarget::default();
    let paths = ["/api/v1/missions/validate", "/api/v1/missions", "/api/v1/commands/takeoff", "/api/v1/replay/seek"];
    let mut statuses = std::collections::BTreeMap::new();
    let (_, crashes) = fuzz(
        "api",
        |data| {
            let path = paths[usize::from(data.first().copied().unwrap_or(0)) % paths.len()];
            let body = data.get(1..).unwrap_or(&[]).to_vec();
            let req = Request::post(path)
                .header("authorization", "Bearer fuzz-token")
                .header("content-type", "application/json")
                .body(Body::from(body))
                .unwrap();
            let code = rt.block_on(async {
                let answer = app.clone().oneshot(req);
                tokio::pin!(answer);
                loop {
                    tokio::select! {
                        r = &mut answer => break r.unwrap(),
                        Some(q) = cmd_rx.recv() => {
                            let _ = q.reply.send(fm.command(q.command));
                        }
                    }
                }
            });
            let status = code.status().as_u16();
            *statuses.entry(status).or_insert(0usize) += 1;
            if std::env::var("SKYHOSE_FUZZ_VERBOSE").is_ok() {
                let bytes = rt.block_on(axum::body::to_bytes(code.into_body(), 1 << 20)).unwrap();
                eprintln!("{path} {status} {}", String::from_utf8_lossy(&bytes));
                return;
            }
            assert!([200, 201, 400, 404, 409, 413, 422, 503].contains(&status), "{path}: {status}");
            if status >= 400 {
                let bytes = rt.block_on(axum::body::to_bytes(code.into_body(), 1 << 20)).unwrap();
                let v: serde_json::Value = serde_json::from_slice(&bytes).expect("errors are JSON");
                assert!(v["code"].is_string() && v["message"].is_string(), "{v}");
            }
        },
        false,
        4,
    );
    eprintln!("API answers: {statuses:?}");
    assert!(crashes.is_empty(), "{crashes:?}");
    assert!(
        statuses.contains_key(&200) && statuses.contains_key(&400),
        "both accepted and refused bodies: {statuses:?}"
    );
}

/// Writes the seed corpora (run once; the files are kept in the repository):
/// `cargo test --release --test fuzz -- --ignored write_seed_corpus`.
#[test]
#[ignore]
fn write_seed_corpus() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fuzz/corpus");
    let write = |target: &str, name: String, data: &[u8]| {
        let d = root.join(target);
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join(name), data).unwrap();
    };
    // MAVLink: a second of every stream the emulated fleet sends, and its command replies.
    let sc = skyhose::config::Scenario::load(
        &PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("configs/scenarios/setpoint-2quad.toml"),
    )
    .unwrap();
    let mut fleet = skyhose::emulator::Fleet::new(&sc.system, sc.initial.clone(), 1, 2.5);
    let mut seen = std::collections::BTreeSet::new();
    for _ in 0..1000 {
        for (j, msg) in fleet.telemetry() {
            let id = mavlink::Message::message_id(&msg);
            if seen.insert((j, id)) {
                let header = mavlink::MavHeader { system_id: 1 + j as u32, component_id: 1, sequence: 7 };
                let mut data = vec![j as u8];
                data.extend(skyhose::link::codec::to_frame(header, &msg));
                write("mavlink", format!("{j}-{id}.bin"), &data);
            }
        }
        fleet.step(1e-3);
    }
    for f in [
        "configs/default.toml",
        "configs/scenarios/setpoint-2quad.toml",
        "configs/scenarios/trajectory-2quad.toml",
        "configs/px4-fleet.example.toml",
        "tests/data/air-site.toml",
    ] {
        let text = std::fs::read(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(f)).unwrap();
        write("config", f.replace('/', "_"), &text);
    }
    let missions = [
        r#"{"name": "demo", "steps": [{"kind": "takeoff", "height": 2.5}, {"kind": "hold", "duration": 2}, {"kind": "move", "formation": {"offset": [1, 0, 0]}, "duration": 8}, {"kind": "track", "trajectory": {"kind": "paper", "scale": 0.25, "speed": 0.5}, "duration": 16, "ramp": 4}, {"kind": "land"}]}"#,
        r#"{"steps": [{"kind": "hold", "formation": {"x0": [0, 0, 0]}, "duration": 3}, {"kind": "track", "trajectory": {"kind": "sines", "axes": [[{"amplitude": 0.2, "frequency": 0.1, "phase": 0}], [], []]}, "duration": 10}]}"#,
        r#"{"steps": [{"kind": "move", "formation": {"x0": [0.5, 0.2, 0.1]}, "duration": 6}, {"kind": "land"}]}"#,
    ];
    for (k, m) in missions.iter().enumerate() {
        write("mission", format!("{k}.json"), m.as_bytes());
        let mut api = vec![k as u8];
        api.extend_from_slice(m.as_bytes());
        write("api", format!("mission-{k}.bin"), &api);
    }
    write("api", "takeoff.bin".into(), b"\x02{\"height\": 2.5}");
    write("api", "seek.bin".into(), b"\x03{\"t\": 1.5}");
}
