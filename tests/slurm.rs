//! A rehearsal campaign as a real Slurm job array: a one-node cluster set up by
//! tests/slurm/cluster.sh (Debian's slurm-wlm and munge, which scripts/test.sh installs),
//! four array tasks each flying its shard (`--shard $SLURM_ARRAY_TASK_ID/4`), and the merged
//! report byte for byte the single process's.

use std::path::{Path, PathBuf};
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_skyhose");
const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// Stops the cluster however the test ends.
struct Cluster(PathBuf);

impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = Command::new("sh").arg(format!("{ROOT}/tests/slurm/cluster.sh")).arg("stop").arg(&self.0).status();
    }
}

fn installed() -> bool {
    ["sbatch", "slurmctld", "munged"].iter().all(|b| {
        Command::new("sh")
            .arg("-c")
            .arg(format!("command -v {b} || test -x /usr/sbin/{b}"))
            .output()
            .is_ok_and(|o| o.status.success())
    })
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn a_four_task_job_array_flies_the_campaign_and_merges_into_the_single_process_report() {
    if !installed() {
        assert!(
            std::env::var_os("SKYHOSE_REQUIRE_PEERS").is_none(),
            "Slurm is not installed (apt-get install slurm-wlm munge; scripts/test.sh does)"
        );
        eprintln!("skipped: Slurm is not installed (apt-get install slurm-wlm munge)");
        return;
    }
    let dir = std::env::temp_dir().join(format!("skyhose-slurm-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let up = Command::new("sh").arg(format!("{ROOT}/tests/slurm/cluster.sh")).arg("start").arg(&dir).output().unwrap();
    let _cluster = Cluster(dir.clone());
    assert!(
        up.status.success(),
        "the cluster did not start: {}{}",
        String::from_utf8_lossy(&up.stdout),
        String::from_utf8_lossy(&up.stderr)
    );
    let conf = dir.join("slurm.conf");
    let (config, mission) = (format!("{ROOT}/configs/bench-air.toml"), format!("{ROOT}/configs/missions/faults.json"));
    let seeds = "8";
    let job = dir.join("job.sh");
    std::fs::write(
        &job,
        format!(
            "#!/bin/sh\nexec {BIN} rehearse --config {config} --mission {mission} --seeds {seeds} --jobs 1 \
             --shard \"$SLURM_ARRAY_TASK_ID/4\" --out {}/flights-$SLURM_ARRAY_TASK_ID.jsonl\n",
            dir.display()
        ),
    )
    .unwrap();
    let out = Command::new("sbatch")
        .env("SLURM_CONF", &conf)
        .args(["--array=0-3", "--wait", "--chdir", s(&dir), "--output", &format!("{}/task-%a.txt", dir.display())])
        .arg(&job)
        .output()
        .unwrap();
    let logs: String =
        (0..4).map(|i| std::fs::read_to_string(dir.join(format!("task-{i}.txt"))).unwrap_or_default()).collect();
    assert!(
        out.status.success(),
        "sbatch: {}{}\n{logs}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    eprintln!("{}{logs}", String::from_utf8_lossy(&out.stdout));
    let shards: Vec<String> = (0..4).map(|i| format!("{}/flights-{i}.jsonl", dir.display())).collect();
    let merged = dir.join("merged.json");
    let mut args = vec!["rehearse".to_string(), "merge".into()];
    args.extend(shards.iter().cloned());
    args.extend(["--seeds".into(), seeds.into(), "--report".into(), s(&merged).into()]);
    let m = Command::new(BIN).args(&args).output().unwrap();
    assert!(m.status.success(), "merge: {}", String::from_utf8_lossy(&m.stderr));
    let single = dir.join("single.json");
    let one = Command::new(BIN)
        .args(["rehearse", "--config", &config, "--mission", &mission, "--seeds", seeds, "--report", s(&single)])
        .output()
        .unwrap();
    assert!(one.status.success(), "single: {}", String::from_utf8_lossy(&one.stderr));
    let (a, b) = (std::fs::read_to_string(&merged).unwrap(), std::fs::read_to_string(&single).unwrap());
    assert_eq!(a, b, "the array's merged report is the single process's");
    for (i, f) in shards.iter().enumerate() {
        let lines = std::fs::read_to_string(f).unwrap().lines().count();
        assert_eq!(lines, 2, "task {i} flew its two seeds");
    }
}
