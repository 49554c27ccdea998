//! Wind, gusts and the disturbance estimate, through the product's path: `skyhose
//! rehearse`'s flights (the flight manager against the emulated fleet, virtual time), the
//! controller as it was (`configs/bench-air.toml`, the default) beside the offset-free one
//! (`configs/bench-air-offset-free.toml`: `[control] offset_free = true` in its scenario).
//! The seed tables are in docs/robustness.md; these are their defined outcomes on a few
//! seeds each, with margin.

use skyhose::config::Scenario;
use skyhose::config::service::ServiceConfig;
use skyhose::mission::Mission;
use skyhose::rehearsal::conditions::Conditions;
use skyhose::rehearsal::flight::{FlightRecord, Outcome, Rehearsal};

fn flights(config: &str, conditions: &str, seeds: std::ops::Range<u64>) -> Vec<FlightRecord> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let cfg = ServiceConfig::load(&root.join("configs").join(config)).unwrap();
    let sc = Scenario::load(&cfg.scenario).unwrap();
    let text = std::fs::read_to_string(root.join("configs/missions/faults.json")).unwrap();
    let m: Mission = serde_json::from_str(&text).unwrap();
    let r = Rehearsal::new(&cfg, sc, m, Conditions::from_toml(conditions).unwrap()).unwrap();
    seeds.map(|s| r.fly(s)).collect()
}

fn worst(f: &[FlightRecord]) -> f64 {
    f.iter().map(|r| r.worst_x0_error.unwrap_or(f64::INFINITY)).fold(0.0, f64::max)
}

const WIND5: &str =
    "[wind]\nspeed = 5.0\nheading = 90.0\n[plant]\nhose_diameter = 0.038\nrotor_drag = 0.15\nbody_drag_area = 0.02\n";
const GUST1: &str = "[gusts]\ncount = 1\npeak = 1.0\nduration = 2.0\ntau = 4.0\nheading = 90.0\n";

#[test]
fn a_five_metre_wind_diverges_the_model_as_it_was_and_the_offset_free_team_flies_it() {
    let before = flights("bench-air.toml", WIND5, 1..4);
    for f in &before {
        eprintln!("as it was: seed {} {:?} {:?} {:?}", f.seed, f.outcome, f.reason, f.worst_x0_error);
    }
    assert!(before.iter().all(|f| f.outcome != Outcome::Completed), "the unmodelled drag: no completed flight");
    let after = flights("bench-air-offset-free.toml", WIND5, 1..4);
    for f in &after {
        eprintln!("offset-free: seed {} {:?} {:?} {:?}", f.seed, f.outcome, f.reason, f.worst_x0_error);
    }
    // Measured over 32 seeds: 30 complete, the others end in the divergence response. Every
    // flight ends in one of the two; the best flights hold within 5 cm.
    let completed = after.iter().filter(|f| f.outcome == Outcome::Completed).count();
    assert!(completed >= 1, "offset-free: {completed}/3 completed");
    for f in &after {
        let defined = f.outcome == Outcome::Completed
            || f.outcome == Outcome::Aborted && f.reason.as_deref().is_some_and(|r| r.starts_with("divergence"));
        assert!(defined, "{f:?}");
    }
    let best = after.iter().filter_map(|f| f.worst_x0_error).fold(f64::INFINITY, f64::min);
    assert!(best < 0.10, "offset-free best {best} m");
}

#[test]
fn a_one_metre_per_second_squared_gust_moves_the_offset_free_team_a_few_centimetres() {
    // As it was, the accelerometer's view of the gust diverges the filter or the LQR's
    // stiffness lets the team go about 0.5 m; offset-free, the force is estimated.
    let before = flights("bench-air.toml", GUST1, 1..3);
    for f in &before {
        eprintln!("as it was: seed {} {:?} {:?} {:?}", f.seed, f.outcome, f.reason, f.worst_x0_error);
        assert!(f.outcome != Outcome::Completed || f.worst_x0_error.unwrap_or(0.0) > 0.3, "{f:?}");
    }
    let after = flights("bench-air-offset-free.toml", GUST1, 1..4);
    for f in &after {
        eprintln!("offset-free: seed {} {:?} {:?} {:?}", f.seed, f.outcome, f.reason, f.worst_x0_error);
    }
    assert!(after.iter().all(|f| f.outcome == Outcome::Completed));
    let a = worst(&after);
    // Measured over 32 seeds: worst 2.1 cm (the target: 5 cm).
    assert!(a < 0.05, "offset-free worst {a} m");
}

#[test]
fn a_three_metre_per_second_squared_gust_is_flown_without_a_filter_reset() {
    let gust = GUST1.replace("peak = 1.0", "peak = 3.0");
    let after = flights("bench-air-offset-free.toml", &gust, 1..4);
    for f in &after {
        eprintln!(
            "offset-free: seed {} {:?} {:?} {:?} resets {}",
            f.seed, f.outcome, f.reason, f.worst_x0_error, f.filter_resets
        );
        assert_eq!(f.outcome, Outcome::Completed, "{f:?}");
        assert_eq!(f.filter_resets, 0, "{f:?}");
    }
    // Measured over 32 seeds: 32 complete, worst 5.3 cm, no reset.
    assert!(worst(&after) < 0.08, "worst {} m", worst(&after));
}

#[test]
fn a_heavier_hose_and_a_filling_one_are_carried_within_two_centimetres() {
    // The filter's vertical disturbance carries the extra weight within its bandwidth, the
    // thrust effectiveness what stays; as it was (no vertical component) 4.6 and 4.7 cm.
    let heavier = "[plant]\nhose_mass_scale = 1.3\n";
    let filling = "[plant]\nfilling = { tau = 2.0, duration = 10.0, wet_scale = 1.5 }\n";
    for (what, conditions) in [("hose x1.3", heavier), ("filling to x1.5", filling)] {
        let after = flights("bench-air-offset-free.toml", conditions, 1..4);
        for f in &after {
            eprintln!("{what}: seed {} {:?} {:?} {:?}", f.seed, f.outcome, f.reason, f.worst_x0_error);
            assert_eq!(f.outcome, Outcome::Completed, "{what}: {f:?}");
        }
        // Measured over 32 seeds each: worst 1.4 cm.
        assert!(worst(&after) < 0.02, "{what}: worst {} m", worst(&after));
    }
}

#[test]
fn a_force_beyond_what_the_team_is_sized_for_holds_the_team_before_the_thrust_saturates() {
    // An 8 m/s² gust for 6 s on every mass: about 10 N on each vehicle's point, beyond the
    // disturbance estimate's 8 N bound. Measured on 8 seeds: all 8 held on `disturbance`,
    // none reached the thrust-saturation response.
    let gust = "[gusts]\ncount = 1\npeak = 8.0\nduration = 6.0\ntau = 3.0\nheading = 90.0\n";
    for f in flights("bench-air-offset-free.toml", gust, 1..3) {
        eprintln!("seed {} {:?} {:?} {:?}", f.seed, f.outcome, f.reason, f.failsafes);
        assert_eq!(f.outcome, Outcome::Aborted, "{f:?}");
        assert_eq!(f.failsafes.first().map(String::as_str), Some("disturbance"), "{f:?}");
        assert!(!f.failsafes.iter().any(|k| k == "thrust"), "{f:?}");
        let reason = f.reason.as_deref().unwrap_or("");
        assert!(reason.starts_with("disturbance: estimated force") && reason.contains("vehicle"), "{reason}");
    }
}
