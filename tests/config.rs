//! Configuration: every shipped file loads; every class of bad input is a clear error that
//! names the field and the value, never a panic.

mod common;

use std::path::Path;

use skyhose::config::{ConfigError, Scenario};

fn all_toml_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            all_toml_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "toml") {
            out.push(path);
        }
    }
}

#[test]
fn every_shipped_config_loads() {
    let mut files = Vec::new();
    all_toml_files(&Path::new(env!("CARGO_MANIFEST_DIR")).join("configs"), &mut files);
    assert!(files.len() >= 3, "{files:?}");
    for f in files {
        if f.to_string_lossy().contains("scenarios") {
            let sc = Scenario::load(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
            assert!(sc.initial.is_finite());
        }
    }
}

#[test]
fn shipped_scenarios_match_the_paper() {
    let sc = common::scenario("setpoint-2quad");
    let p = &sc.system;
    assert_eq!((p.n(), p.n_q()), (10, 2));
    assert_eq!(p.quads().iter().map(|q| q.index).collect::<Vec<_>>(), vec![0, 10]);
    assert!(p.lengths().iter().all(|&l| l == 0.1) && p.hose_masses().iter().all(|&m| m == 0.0909));
    let eq = sc.equilibrium.unwrap();
    assert!((eq.quads[1].position - nalgebra::Vector3::new(0.6, 0.0, 0.0)).norm() < 1e-12);
    let sc = common::scenario("setpoint-3quad");
    assert_eq!(sc.system.quads().iter().map(|q| q.index).collect::<Vec<_>>(), vec![0, 5, 10]);
    assert!(sc.system.lengths().iter().all(|&l| l == 0.2));
    let sc = common::scenario("trajectory-2quad");
    assert_eq!((sc.system.n(), sc.system.lengths()[0], sc.system.hose_masses()[0]), (5, 0.2, 0.1667));
    let eq = sc.equilibrium.unwrap();
    assert!((eq.T[0] - nalgebra::Vector3::new(2.74, 0.0, -3.27)).norm() < 1e-12);
}

const BASE: &str = r#"
name = "base"
[hose]
links = 4
length = 0.25
mass = 0.2
[[quadrotors]]
index = 0
position = [0.0, 0.0, 0.0]
[[quadrotors]]
index = 4
position = [0.6, 0.0, 0.0]
"#;

fn error_of(toml: &str) -> String {
    match Scenario::from_toml(toml) {
        Ok(_) => panic!("accepted:\n{toml}"),
        Err(e) => e.to_string(),
    }
}

fn expect(toml: &str, needles: &[&str]) -> ConfigError {
    let message = error_of(toml);
    for n in needles {
        assert!(message.contains(n), "message {message:?} lacks {n:?}");
    }
    Scenario::from_toml(toml).unwrap_err()
}

#[test]
fn the_base_config_is_valid() {
    Scenario::from_toml(BASE).unwrap();
}

#[test]
fn no_links() {
    let e = expect(&BASE.replace("links = 4", "links = 0"), &["n >= 1", "n = 0"]);
    assert!(matches!(e, ConfigError::Model(_)));
}

#[test]
fn wrong_number_of_masses() {
    let t = BASE.replace("mass = 0.2", "masses = [0.2, 0.2, 0.2]");
    expect(&t, &["masses", "expected 5", "got 3"]);
}

#[test]
fn non_positive_or_non_finite_length() {
    expect(&BASE.replace("length = 0.25", "lengths = [0.25, -0.1, 0.25, 0.25]"), &["lengths[1]", "-0.1", "> 0"]);
    expect(&BASE.replace("length = 0.25", "length = nan"), &["lengths[0]", "NaN"]);
}

#[test]
fn non_positive_or_non_finite_mass() {
    expect(&BASE.replace("mass = 0.2", "masses = [0.2, 0.2, 0.0, 0.2, 0.2]"), &["masses[2]", "= 0"]);
    expect(&BASE.replace("mass = 0.2", "mass = inf"), &["masses[0]", "inf"]);
}

#[test]
fn zero_start_mass_only_when_tethered() {
    let free = BASE.replace("mass = 0.2", "masses = [0.0, 0.2, 0.2, 0.2, 0.2]");
    let free = free.replace("index = 0\n", "index = 2\n");
    expect(&free, &["masses[0]", "tethered"]);
    let tethered = free
        .replace("[hose]", "[hose]\ntether = [0.0, 0.0, 0.0]")
        .replace("position = [0.0, 0.0, 0.0]", "position = [0.3, 0.0, 0.0]");
    Scenario::from_toml(&tethered).unwrap();
}

#[test]
fn non_positive_gravity() {
    expect(&format!("gravity = -9.81\n{BASE}"), &["gravity", "-9.81"]);
    expect(&format!("gravity = 0.0\n{BASE}"), &["gravity", "= 0"]);
}

#[test]
fn attachment_out_of_range() {
    expect(&BASE.replace("index = 4", "index = 7"), &["quadrotors[1].index", "7", "0..=4"]);
}

#[test]
fn duplicate_attachment() {
    expect(&BASE.replace("index = 4", "index = 0"), &["quadrotors[1].index", "= 0", "already"]);
}

#[test]
fn inertia_not_symmetric_positive_definite() {
    let with = |j: &str| BASE.replace("index = 4\n", &format!("index = 4\ninertia = {j}\n"));
    expect(&with("[0.05, -0.05, 0.1]"), &["quadrotors[1].inertia", "-0.05", "positive definite"]);
    expect(
        &with("[[0.05, 0.01, 0.0], [0.0, 0.05, 0.0], [0.0, 0.0, 0.1]]"),
        &["quadrotors[1].inertia", "0.01", "symmetric"],
    );
}

#[test]
fn non_positive_quadrotor_mass() {
    expect(&BASE.replace("index = 4\n", "index = 4\nmass = -0.85\n"), &["quadrotors[1].mass", "-0.85"]);
}

#[test]
fn no_quadrotor() {
    let t = "name = \"x\"\n[hose]\nlinks = 2\nlength = 0.1\nmass = 0.1\n[initial]\nkind = \"explicit\"\n[initial.state]\nx0 = [0.0, 0.0, 0.0]\nq = [[0.0, 0.0, -1.0], [0.0, 0.0, -1.0]]\n";
    expect(t, &["quadrotors", "at least one"]);
}

#[test]
fn unknown_key_and_wrong_type() {
    expect(&BASE.replace("links = 4", "links = 4\nstiffness = 3.0"), &["stiffness"]);
    expect(&BASE.replace("links = 4", "links = \"four\""), &["links", "four"]);
    expect("name = \"x\"\n[hose\n", &["TOML", "line"]);
}

#[test]
fn bad_sim_settings() {
    expect(&format!("{BASE}\n[sim]\ndt = 0.0\n"), &["sim.dt", "0.0", "> 0"]);
    expect(&format!("{BASE}\n[sim]\nduration = -1.0\n"), &["sim.duration", "-1.0"]);
}

#[test]
fn unreachable_and_coincident_formations() {
    expect(&BASE.replace("[0.6, 0.0, 0.0]", "[1.5, 0.0, 0.0]"), &["span 0..4", "1.5", "1.0"]);
    expect(&BASE.replace("[0.6, 0.0, 0.0]", "[0.0, 0.0, 0.0]"), &["span 0..4", "coincide"]);
    expect(&BASE.replace("position = [0.6, 0.0, 0.0]\n", ""), &["quadrotors[1].position", "missing"]);
    let single = BASE.replace("index = 0\n", "index = 3\n").replace("[0.0, 0.0, 0.0]", "[0.45, 0.0, 0.0]");
    expect(&single, &["span 3..4", "one link"]);
}

#[test]
fn both_forms_of_a_hose_field() {
    expect(
        &BASE.replace("length = 0.25", "length = 0.25\nlengths = [0.25, 0.25, 0.25, 0.25]"),
        &["hose.length", "not both"],
    );
}

#[test]
fn a_missing_file_names_the_path() {
    let e = Scenario::load(Path::new("/nonexistent/skyhose.toml")).unwrap_err();
    assert!(e.to_string().contains("/nonexistent/skyhose.toml"));
}

#[test]
fn trajectories_in_configs_are_validated() {
    let with = |t: &str| format!("{BASE}\n[trajectory]\n{t}\n");
    // A reachable transition loads and is sampled.
    let ok =
        Scenario::from_toml(&with("kind = \"transition\"\nto = [[1.0, 0.0, 0.5], [1.6, 0.0, 0.5]]\nduration = 4.0"))
            .unwrap();
    let traj = ok.trajectory.unwrap();
    let end = traj.sample(&ok.system, 5.0).unwrap();
    assert!((end.x[4] - nalgebra::Vector3::new(1.6, 0.0, 0.5)).norm() < 1e-12);
    expect(
        &with("kind = \"transition\"\nto = [[0.0, 0.0, 0.0], [3.0, 0.0, 0.0]]"),
        &["trajectory.to", "span 0..4", "3.0"],
    );
    expect(&with("kind = \"transition\"\nto = [[0.0, 0.0, 0.0]]"), &["trajectory.to", "expected 2"]);
    expect(
        &with("kind = \"transition\"\nto = [[1.0, 0.0, 0.5], [1.6, 0.0, 0.5]]\nshape = \"polynomial\"\nsmoothness = 3"),
        &["x0.x", "only 3", "needs 10"],
    );
    expect(
        &with("kind = \"transition\"\nto = [[1.0, 0.0, 0.5], [1.6, 0.0, 0.5]]\nduration = 0.0"),
        &["duration = 0", "> 0"],
    );
    expect(&with("kind = \"paper\"\nwiggle = 1"), &["wiggle"]);
    let three = BASE.replace(
        "index = 4\nposition = [0.6, 0.0, 0.0]",
        "index = 2\nposition = [0.3, 0.0, 0.0]\n[[quadrotors]]\nindex = 4\nposition = [0.6, 0.0, 0.0]",
    );
    expect(&format!("{three}\n[trajectory]\nkind = \"paper\"\n"), &["paper", "two quadrotors"]);
    let custom = "kind = \"custom\"\nx0 = [{ pieces = [{ start = 0.0, coefficients = [0.0, 1.0] }, { start = 1.0, coefficients = [1.0, 0.0] }] }, 0.0, 0.0]\ntensions = [[1.0, 0.0, -2.0]]";
    expect(&with(custom), &["x0.x", "only 0"]);
    let smooth = "kind = \"custom\"\nx0 = [[{ constant = 0.1 }, { sine = { amplitude = 0.2, frequency = 0.1 } }], 0.0, 0.0]\ntensions = [[1.0, 0.0, -2.0]]";
    Scenario::from_toml(&with(smooth)).unwrap();
    expect(
        &format!(
            "{BASE}\n[initial]\nkind = \"explicit\"\n[initial.state]\nx0 = [0.0, 0.0, 0.0]\nq = [[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]\n[trajectory]\nkind = \"hold\"\n"
        ),
        &["trajectory.kind", "needs an initial equilibrium"],
    );
}

#[test]
fn control_and_plant_sections_are_validated() {
    let sc = Scenario::from_toml(&format!(
        "{BASE}\n[control]\ncontroller = \"ff\"\nrate = 500.0\n[control.lqr]\nr = 0.5\n[plant]\nhose_mass_scale = 1.2\n"
    ))
    .unwrap();
    assert_eq!(sc.control.rate, 500.0);
    assert!((sc.plant.hose_masses()[1] - 1.2 * sc.system.hose_masses()[1]).abs() < 1e-15);
    assert!(sc.control.lqr.R.iter().all(|r| *r == 0.5));
    expect(&format!("{BASE}\n[control]\nrate = 300.0\n"), &["control.rate", "300", "divide"]);
    expect(&format!("{BASE}\n[control]\ncontroller = \"pid\"\n"), &["pid"]);
    expect(&format!("{BASE}\n[control.lqr]\nq = [1.0, 2.0]\n"), &["control.lqr.q", "needs 42"]);
    expect(&format!("{BASE}\n[control.ff]\nk_x = -2.0\n"), &["control.ff.k_x", "-2"]);
    expect(&format!("{BASE}\n[plant]\nlink_length_scale = 0.0\n"), &["plant.link_length_scale", "> 0"]);
    expect(&format!("{BASE}\n[control]\nthrust_factor = nan\n"), &["control.thrust_factor", "NaN"]);
}
