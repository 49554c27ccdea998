//! The `skyhose` binary: `sim` writes the documented trace; bad input is a clear error.

use std::path::PathBuf;
use std::process::Command;

fn skyhose() -> Command {
    Command::new(env!("CARGO_BIN_EXE_skyhose"))
}

fn scenario(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("configs/scenarios").join(format!("{name}.toml"))
}

#[test]
fn sim_writes_the_documented_csv() {
    let out = std::env::temp_dir().join(format!("skyhose-cli-{}.csv", std::process::id()));
    let status = skyhose()
        .args(["sim", "--scenario"])
        .arg(scenario("setpoint-3quad"))
        .args(["--duration", "0.5", "--dt", "0.001", "--sample-every", "100", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(status.status.success(), "{}", String::from_utf8_lossy(&status.stderr));
    let text = std::fs::read_to_string(&out).unwrap();
    std::fs::remove_file(&out).ok();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    // t + 2 × 3 × 11 points + 3 quadrotors × 7 + energy + constraint_err
    assert_eq!(header.len(), 1 + 66 + 21 + 2);
    assert_eq!(header[0], "t");
    assert_eq!(&header[1..4], ["x0_x", "x0_y", "x0_z"]);
    assert!(header.contains(&"v10_z") && header.contains(&"R2_w") && header.contains(&"Omega2_z"));
    assert_eq!(&header[header.len() - 2..], ["energy", "constraint_err"]);
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    assert_eq!(rows.len(), 6, "t = 0, 0.1, ..., 0.5");
    assert!((rows[5][0] - 0.5).abs() < 1e-12);
    for r in &rows {
        assert_eq!(r.len(), header.len());
        assert!(r[header.len() - 1] < 1e-12, "constraint error {}", r[header.len() - 1]);
    }
}

#[test]
fn help_explains_every_option() {
    let out = skyhose().args(["sim", "--help"]).output().unwrap();
    let help = String::from_utf8(out.stdout).unwrap();
    for opt in ["--scenario", "--duration", "--dt", "--out", "--dynamics", "--reference", "--sample-every"] {
        assert!(help.contains(opt), "{opt} missing from:\n{help}");
    }
}

#[test]
fn bad_input_is_a_clear_error_not_a_panic() {
    let out = skyhose().args(["sim", "--scenario", "/nonexistent.toml"]).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/nonexistent.toml") && !err.contains("panicked"), "{err}");
    let out =
        skyhose().args(["sim", "--scenario"]).arg(scenario("setpoint-2quad")).args(["--dt", "-1"]).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("--dt") && err.contains("-1"), "{err}");
}
