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

fn json(args: &[&str]) -> serde_json::Value {
    let out = skyhose().args(args).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

fn vec3(v: &serde_json::Value) -> [f64; 3] {
    let a = v.as_array().unwrap();
    [0, 1, 2].map(|i| a[i].as_f64().unwrap())
}

#[test]
fn equilibrium_prints_the_documented_json() {
    let path = scenario("setpoint-3quad");
    let doc = json(&["equilibrium", "--scenario", path.to_str().unwrap()]);
    let (x, q, t) = (doc["x"].as_array().unwrap(), doc["q"].as_array().unwrap(), doc["T"].as_array().unwrap());
    assert_eq!((x.len(), q.len(), t.len()), (11, 10, 10));
    for i in 1..=10 {
        // x_i = x_{i-1} + l q_i with l = 0.2, and T_i is along q_i.
        let (a, b, qi, ti) = (vec3(&x[i - 1]), vec3(&x[i]), vec3(&q[i - 1]), vec3(&t[i - 1]));
        for c in 0..3 {
            assert!((b[c] - a[c] - 0.2 * qi[c]).abs() < 1e-12);
        }
        let tau = ti[0] * qi[0] + ti[1] * qi[1] + ti[2] * qi[2];
        assert!(tau > 0.0 && (0..3).all(|c| (ti[c] - tau * qi[c]).abs() < 1e-9));
    }
    let quads = doc["quads"].as_array().unwrap();
    assert_eq!(quads.iter().map(|q| q["index"].as_u64().unwrap()).collect::<Vec<_>>(), vec![0, 5, 10]);
    for quad in quads {
        let r = quad["R"].as_array().unwrap();
        let b3 = [0, 1, 2].map(|row| r[row].as_array().unwrap()[2].as_f64().unwrap());
        let (f, tv) = (quad["f"].as_f64().unwrap(), vec3(&quad["thrust_vector"]));
        assert!((0..3).all(|c| (f * b3[c] - tv[c]).abs() < 1e-9), "thrust_vector = f R e3");
    }
}

#[test]
fn plan_writes_every_state_and_input() {
    let out = std::env::temp_dir().join(format!("skyhose-plan-{}.json", std::process::id()));
    let path = scenario("trajectory-2quad");
    let run = skyhose()
        .args(["plan", "--scenario", path.to_str().unwrap(), "--times", "0:0.5:2", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    std::fs::remove_file(&out).ok();
    let samples = doc.as_array().unwrap();
    assert_eq!(samples.len(), 5);
    for (i, s) in samples.iter().enumerate() {
        assert!((s["t"].as_f64().unwrap() - 0.5 * i as f64).abs() < 1e-12);
        for key in ["x", "v", "a"] {
            assert_eq!(s[key].as_array().unwrap().len(), 6, "{key}");
        }
        for key in ["q", "omega", "omega_dot", "T"] {
            assert_eq!(s[key].as_array().unwrap().len(), 5, "{key}");
        }
        let t = s["t"].as_f64().unwrap();
        // x_0 is the paper's flat output.
        let x0 = vec3(&s["x"][0]);
        let w = 2.0 * std::f64::consts::PI;
        let want = [2.0 * (1.0 - (w * 0.25 * t).cos()), 2.5 * (w * 0.2 * t).sin(), 1.5 * (w * t / 7.0).cos()];
        assert!((0..3).all(|c| (x0[c] - want[c]).abs() < 1e-12), "{x0:?} vs {want:?}");
        for quad in s["quads"].as_array().unwrap() {
            assert!(quad["f"].as_f64().unwrap() > 0.0);
            for key in ["R", "Omega", "M"] {
                assert!(!quad[key].is_null(), "{key}");
            }
        }
    }
    let bad = skyhose()
        .args(["plan", "--scenario", path.to_str().unwrap(), "--times", "1:0:0", "--out", "/tmp/x"])
        .output()
        .unwrap();
    assert!(!bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("--times"));
}

#[test]
fn sim_with_controllers_writes_figures_and_summary() {
    let dir = std::env::temp_dir().join(format!("skyhose-fig-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (plot, summary, trace) = (dir.join("f.svg"), dir.join("s.json"), dir.join("t.csv"));
    let out = skyhose()
        .args(["sim", "--scenario"])
        .arg(scenario("setpoint-2quad"))
        .args(["--controller", "lqr,ff", "--duration", "2", "--plot"])
        .arg(&plot)
        .arg("--summary")
        .arg(&summary)
        .arg("--out")
        .arg(&trace)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    let flights = doc.as_array().unwrap();
    assert_eq!(flights.iter().map(|f| f["controller"].as_str().unwrap()).collect::<Vec<_>>(), ["lqr", "ff"]);
    for f in flights {
        for key in ["final_x0_error", "peak_x0_error", "final_psi_q", "peak_psi_R", "wall_time", "peak_thrust"] {
            assert!(!f[key].is_null(), "{key}");
        }
        assert_eq!(f["outcome"], "completed");
        assert!((f["duration"].as_f64().unwrap() - 2.0).abs() < 1e-9);
    }
    for svg in [plot.clone(), dir.join("f-snapshots.svg")] {
        let text = std::fs::read_to_string(&svg).unwrap();
        assert!(text.starts_with("<svg") && text.contains("<polyline"), "{}", svg.display());
    }
    let rows = std::fs::read_to_string(&trace).unwrap().lines().count();
    assert_eq!(rows, 1 + 201, "header + t = 0, 0.01, ..., 2.0 (sim.sample_every = 10 steps of 1 ms)");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn linearize_exports_full_and_reduced_systems() {
    let out = std::env::temp_dir().join(format!("skyhose-lin-{}.json", std::process::id()));
    let run = skyhose()
        .args(["linearize", "--scenario"])
        .arg(scenario("trajectory-2quad"))
        .args(["--t", "1.0", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    std::fs::remove_file(&out).ok();
    let names: Vec<&str> = doc["state"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
    assert_eq!(names.len(), 6 + 6 * 5 + 6 * 2);
    assert_eq!(
        (names[0], names[3], names[18], names[21], names[36], names[42]),
        ("dx0_x", "xi1_x", "dv0_x", "dw1_x", "eta0_x", "dOmega0_x")
    );
    let dims = |key: &str| {
        let m = doc[key].as_array().unwrap();
        (m.len(), m[0].as_array().unwrap().len())
    };
    assert_eq!((dims("A"), dims("B"), dims("C")), ((48, 48), (48, 8), (10, 48)));
    let reduced = &doc["reduced"];
    assert_eq!(reduced["state"].as_array().unwrap().len(), 6 + 4 * 5 + 6 * 2);
    assert_eq!(reduced["A"].as_array().unwrap().len(), 38);
    assert_eq!(reduced["state"][3], "zeta1_1");
}

#[test]
fn emulate_and_serve_refuse_a_port_base_that_runs_past_65535() {
    for cmd in ["emulate", "serve"] {
        let out = skyhose()
            .args([cmd, "--scenario"])
            .arg(scenario("setpoint-3quad"))
            .args(["--gcs-port-base", "65534", "--duration", "1"])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{cmd}: {err}");
        assert!(err.contains("65535") && err.contains("port-base"), "{cmd}: {err}");
    }
}

/// `skyhose serve --scenario NAME --vehicles FILE ARGS…`: (success, stdout, stderr).
fn serve_with(name: &str, vehicles: &std::path::Path, args: &[&str]) -> (bool, String, String) {
    let out = skyhose()
        .args(["serve", "--scenario"])
        .arg(scenario(name))
        .arg("--vehicles")
        .arg(vehicles)
        .args(args)
        .output()
        .unwrap();
    let text = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
    (out.status.success(), text(&out.stdout), text(&out.stderr))
}

#[test]
fn serve_takes_a_vehicles_file_and_names_the_bad_field_of_one() {
    let example = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/px4-fleet.example.toml");
    let text = std::fs::read_to_string(example).unwrap();
    let dir = std::env::temp_dir().join(format!("skyhose-vehicles-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // The example on free loopback ports, flown against the emulated fleet for 3 s.
    let base = 38000 + (std::process::id() % 1000) as u16 * 2;
    let good = dir.join("good.toml");
    let local = text
        .replace("0.0.0.0:14540", &format!("127.0.0.1:{base}"))
        .replace("0.0.0.0:14541", &format!("127.0.0.1:{}", base + 1));
    std::fs::write(&good, local).unwrap();
    let (ok, said, err) = serve_with("setpoint-2quad", &good, &["--emulate", "--duration", "3"]);
    assert!(ok, "{said}{err}");
    let expected = format!("sysid 2 on udp 127.0.0.1:{}", base + 1);
    assert!(said.contains(&expected) && said.contains("mode Some(\"OFFBOARD\")"), "{said}");
    // A duplicated sysid is refused, naming the field and the value.
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, text.replace("sysid = 2", "sysid = 1")).unwrap();
    let (ok, _, err) = serve_with("setpoint-2quad", &bad, &["--duration", "1"]);
    assert!(!ok && err.contains("vehicle[1].sysid = 1"), "{err}");
    // Two vehicles listed for a three-quadrotor scenario.
    let (ok, _, err) = serve_with("setpoint-3quad", &good, &["--duration", "1"]);
    assert!(!ok && err.contains("2 vehicles listed"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn replay_refuses_a_journal_line_that_is_not_json_naming_the_line() {
    let path = std::env::temp_dir().join(format!("skyhose-bad-journal-{}.jsonl", std::process::id()));
    std::fs::write(&path, "{\"kind\":\"tick\",\"t\":0.0}\n{not json\n").unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_skyhose")).arg("replay").arg(&path).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("line 2: not a journal entry"), "{err}");
    std::fs::write(&path, "{\"kind\":\"tick\",\"t\":0.0}\n").unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_skyhose")).arg("replay").arg(&path).output().unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("no status snapshots"));
    let _ = std::fs::remove_file(&path);
}

/// `skyhose bench scale` measures a cell and prints its row: the exact path and the dense
/// filter for a short hose, the planner and the two-rate filter from 20 links.
#[test]
fn bench_scale_prints_a_row_per_cell() {
    let out = skyhose().args(["bench", "scale", "--n", "10,20", "--vehicles", "2", "--ticks", "3"]).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}{}", String::from_utf8_lossy(&out.stderr));
    assert!(text.contains("| n | vehicles | n_x | estimator | tick p50 ms"), "{text}");
    let row =
        |n: &str| text.lines().find(|l| l.starts_with(&format!("| {n} | 2 |"))).unwrap_or_else(|| panic!("{text}"));
    assert!(row("10").contains("flatness (exact)") && row("10").contains("| dense |"), "{text}");
    assert!(row("20").contains("planner (closed at order 16)") && row("20").contains("| two-rate |"), "{text}");
}
