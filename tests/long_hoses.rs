//! Issue 20's scenarios for real hoses: 10, 30 and 50 m of charged 38 mm fire hose (1.2
//! kg/m) in 20, 60 and 100 links of 0.5 m under 4, 6 and 8 heavy-lift quadrotors. Each has
//! a hanging equilibrium whose forces balance (the vehicles' thrusts carry the whole weight,
//! hose and vehicles, and cancel sideways), and each vehicle hovers with room to control:
//! at most 75 % of its maximum thrust, inside the mission validator's 90 %.

mod common;

#[test]
fn the_long_hose_scenarios_hang_in_balance_with_thrust_to_spare() {
    for (name, n, n_q, hose_kg) in
        [("hose-10m-4quad", 20, 4, 12.0), ("hose-30m-6quad", 60, 6, 36.0), ("hose-50m-8quad", 100, 8, 60.0)]
    {
        let sc = common::scenario(name);
        let p = &sc.system;
        assert_eq!((p.n(), p.n_q()), (n, n_q), "{name}");
        let hose: f64 = p.hose_masses().iter().sum();
        assert!((hose - hose_kg).abs() < 0.01 * hose_kg, "{name}: {hose} kg of hose");
        let eq = sc.equilibrium.clone().unwrap_or_else(|| panic!("{name}: no hanging equilibrium"));
        let weight = (hose + p.quads().iter().map(|q| q.mass).sum::<f64>()) * p.g();
        let lift: nalgebra::Vector3<f64> = eq.quads.iter().map(|q| q.thrust_vector).sum();
        let fractions: Vec<f64> =
            eq.quads.iter().zip(&sc.control.limits.max_thrust).map(|(r, max)| r.f / max).collect();
        let sag = eq.quads.iter().map(|q| q.position.z).fold(f64::INFINITY, f64::min)
            - eq.x.iter().map(|x| x.z).fold(f64::INFINITY, f64::min);
        eprintln!(
            "{name}: {hose:.1} kg of hose, lift {:.1} N for {weight:.1} N, sideways {:.2e} N; hover thrust {:?} of the maximum; sag {sag:.2} m",
            lift.z,
            lift.xy().norm(),
            fractions.iter().map(|f| (f * 1000.0).round() / 1000.0).collect::<Vec<_>>()
        );
        assert!((lift.z - weight).abs() < 1e-6 * weight, "{name}: the thrusts carry the weight");
        assert!(lift.xy().norm() < 1e-6 * weight, "{name}: and cancel sideways");
        assert!(fractions.iter().all(|&f| f > 0.3 && f <= 0.75), "{name}: {fractions:?}");
        assert!(sag > 0.3 && sag < 3.0, "{name}: the hose sags {sag} m below the lowest vehicle");
    }
}

/// One flight of seed 1 of a long-hose service configuration and its mission through the
/// service's flight manager on the emulated fleet in virtual time, with its wall time, and
/// the configuration's ground clearance.
fn fly(config: &str, mission: &str) -> (skyhose::rehearsal::FlightRecord, f64, f64) {
    use skyhose::config::Scenario;
    use skyhose::config::service::ServiceConfig;
    use skyhose::rehearsal::{Conditions, Rehearsal};
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let cfg = ServiceConfig::load(&root.join(config)).unwrap();
    let mission: skyhose::mission::Mission =
        serde_json::from_str(&std::fs::read_to_string(root.join(mission)).unwrap()).unwrap();
    let sc = Scenario::load(&cfg.scenario).unwrap();
    let started = std::time::Instant::now();
    let r = Rehearsal::new(&cfg, sc, mission, Conditions::default()).unwrap().fly(1);
    eprintln!(
        "{config}: {:?} in {:.1} s of wall time; worst |x0 - x0d| {:?} m, worst hose point {:?} m, \
         lowest point {:?} m above the ground (clearance {} m), peak thrust {:?}; \
         take-off estimate lent {} times, {} covariance jobs",
        r.outcome,
        started.elapsed().as_secs_f64(),
        r.worst_x0_error,
        r.worst_point_error,
        r.lowest_point,
        cfg.limits.ground_clearance,
        r.peak_thrust,
        r.estimates_lent,
        r.covariance_jobs,
    );
    (r, started.elapsed().as_secs_f64(), cfg.limits.ground_clearance)
}

/// The 10 m hose under four vehicles flies its mission through the service's flight
/// manager on the emulated fleet in virtual time (configs/hose-10m-4quad.toml with
/// configs/missions/long-hose-10m.json: take off, hold, 5 m in 15 s by the long-hose
/// planner, hold, land): completed, the hose's points near their desired shape, its lowest
/// point above the configured clearance; its 20 links estimated on the dense filter here,
/// then on the two-rate one. (The 50 m hose takes minutes: its figures are in
/// docs/performance.md.)
#[test]
fn the_10_m_hose_flies_its_mission_through_the_service_on_the_planner() {
    use skyhose::rehearsal::Outcome;
    let (r, _, clearance) = fly("configs/hose-10m-4quad.toml", "configs/missions/long-hose-10m.json");
    assert_eq!(r.outcome, Outcome::Completed, "{:?}", r.reason);
    assert!(r.worst_x0_error.unwrap() < 0.05, "{:?}", r.worst_x0_error);
    assert!(r.worst_point_error.unwrap() < 0.15, "{:?}", r.worst_point_error);
    assert!(r.lowest_point.unwrap() > clearance && r.clearance_margin.unwrap() > 0.0, "{:?}", r.lowest_point);
    assert_eq!(r.estimates_lent, 0, "20 links keep up on the control thread");
    assert!(r.covariance_jobs > 0, "the two-rate filter flew");
}

/// The 30 m hose under six vehicles (60 links) flies its mission the same way, its
/// take-off's dense estimate lent beside the loop an interval behind (about 10 times a
/// second for [`skyhose::service::flight::TAKEOFF_CONVERGE`] seconds), then on the
/// two-rate filter. Over 32 seeds its worst hose point was 11.1 cm at most
/// (docs/performance.md).
#[test]
fn the_30_m_hose_flies_its_mission_with_its_take_off_estimate_beside_the_loop() {
    use skyhose::rehearsal::Outcome;
    let (r, _, clearance) = fly("configs/hose-30m-6quad.toml", "configs/missions/long-hose-30m.json");
    assert_eq!(r.outcome, Outcome::Completed, "{:?}", r.reason);
    assert!(r.worst_x0_error.unwrap() < 0.05, "{:?}", r.worst_x0_error);
    assert!(r.worst_point_error.unwrap() < 0.2, "{:?}", r.worst_point_error);
    assert!(r.lowest_point.unwrap() > clearance && r.clearance_margin.unwrap() > 0.0, "{:?}", r.lowest_point);
    let converging = skyhose::service::flight::TAKEOFF_CONVERGE / skyhose::service::core::DENSE_TELEMETRY_INTERVAL;
    assert!(r.estimates_lent as f64 >= 0.8 * converging, "lent {} times", r.estimates_lent);
    assert!(r.covariance_jobs > 0, "the two-rate filter flew");
}
