//! `skyhose rehearse` end to end: the same seeds give the same flights bit for bit whatever
//! the threads or the shards (the records but for their wall time, and the reports whole);
//! shards merged give the unsharded report; a flight rerun alone is the same flight; the
//! thresholds turn a report into go or no-go; bad inputs are named.

use std::path::{Path, PathBuf};
use std::process::Command;

use skyhose::rehearsal::{FlightRecord, Outcome, Report};

const BIN: &str = env!("CARGO_BIN_EXE_skyhose");
const CONFIG: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/bench-air.toml");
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
    assert!(one.iter().all(|f| f.outcome == Outcome::Completed), "{one:?}");
    assert!(one.iter().all(|f| f.worst_x0_error.is_some_and(|e| e > 1e-4 && e < 0.5)), "{one:?}");
    assert!(one.iter().all(|f| (f.flown - 14.0).abs() < 0.05), "the whole mission flown");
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
