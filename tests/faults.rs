//! Fault injection, scripted in virtual time: the flight manager flies the air-start team
//! (setpoint-2quad, default sensors) through hold 2 s, a 1 m move in 8 s, hold 4 s, against
//! an emulated fleet with a fault, and each fault ends in its defined outcome: the mission
//! completes with the true ‖x₀ − x₀d‖ within a bound, or the coordinated failsafe. The sweep
//! over severities prints the table docs/robustness.md records.

mod common;

use nalgebra::Vector3;
use skyhose::emulator::{Faults, Fleet, Gust, Reboot, VehicleClock};
use skyhose::estimate::telemetry::TelemetryConfig;
use skyhose::mission::Mission;
use skyhose::safety::Limits;
use skyhose::service::flight::{FlightManager, MissionState, TeamCommand, TeamMode};
use skyhose::service::virtual_mission::fly_manager;

/// When the mission starts, and how long the flight lasts \[s\] (plant time).
const START: f64 = 6.0;
const SECONDS: f64 = 24.0;

/// How one flight ended.
#[derive(Debug)]
struct Outcome {
    state: MissionState,
    reason: String,
    mode: TeamMode,
    /// Largest true ‖x₀ − x₀d‖ from 1 s into the mission to its end (or the failsafe) \[m\].
    worst: f64,
    /// Filter resets during the mission.
    resets: usize,
    /// When the team left `flying`, if it did \[s\].
    failsafe_at: Option<f64>,
    breach: Option<String>,
    /// The learnt thrust effectiveness per vehicle at the end.
    kappa: Vec<f64>,
}

/// The fault to inject.
#[derive(Default, Clone)]
struct Fault {
    faults: Faults,
    loss: f64,
    latency: Option<f64>,
    /// The plant's hose masses over the configured ones.
    hose_mass_scale: Option<f64>,
}

fn fly(fault: &Fault) -> Outcome {
    let sc = common::scenario("setpoint-2quad");
    let p = sc.system.clone();
    let plant = fault.hose_mass_scale.map_or(p.clone(), |s| p.scaled(s, 1.0));
    let mut fleet = Fleet::new(&plant, sc.initial.clone(), 1, skyhose::control::DEFAULT_THRUST_FACTOR);
    let telemetry = TelemetryConfig {
        loss: fault.loss,
        latency: fault.latency.unwrap_or(sc.telemetry.latency),
        ..sc.telemetry.clone()
    };
    fleet.set_sensors(telemetry);
    fleet.set_faults(fault.faults.clone());
    let core = skyhose::service::ControlCore::new(&sc).unwrap();
    let limits = Limits { land_after_link_loss: 3.0, ..Limits::unbounded() };
    let mut fm =
        FlightManager::new(core, vec![1, 2], Default::default(), sc.equilibrium.clone().unwrap(), limits, true);
    let mission: Mission = serde_json::from_str(
        r#"{"steps": [{"kind": "hold", "duration": 2},
            {"kind": "move", "formation": {"offset": [1, 0, 0]}, "duration": 8},
            {"kind": "hold", "duration": 4}]}"#,
    )
    .unwrap();
    let (mut started, mut worst, mut resets0, mut failsafe_at) = (false, 0.0f64, None, None);
    fly_manager(&mut fleet, &mut fm, 1, SECONDS, 1e-3, 10, |t, fm, fleet| {
        if !started && t >= START {
            fm.command(t, TeamCommand::Create(mission.clone())).unwrap();
            fm.command(t, TeamCommand::Start(1)).unwrap();
            started = true;
        }
        let running = fm.missions().first().is_some_and(|r| r.state == MissionState::Running);
        let flying = fm.mode().0 == TeamMode::Flying;
        if started && failsafe_at.is_none() && !flying {
            failsafe_at = Some(t);
        }
        if running && flying && t > START + 1.0 {
            resets0.get_or_insert(fm.core().filter().health(t).resets);
            if let Some(d) = fm.core().desired_x0(t) {
                worst = worst.max((fleet.state().x0 - d).norm());
            }
        }
    });
    let rec = &fm.missions()[0];
    let resets = fm.core().filter().health(SECONDS).resets - resets0.unwrap_or(0);
    Outcome {
        state: rec.state,
        reason: rec.reason.clone().unwrap_or_default(),
        mode: fm.mode().0,
        worst,
        resets,
        failsafe_at,
        breach: fm.breach().map(|b| format!("{} {}", b.kind, b.detail)),
        kappa: (0..2).map(|j| fm.core().thrust_effectiveness(j)).collect(),
    }
}

fn row(name: &str, severity: &str, o: &Outcome) -> String {
    let row = format!(
        "| {name} | {severity} | {:?} ({}) | {:?} | {:.3} | {} | {:.3}, {:.3} | {} |",
        o.state,
        o.reason,
        o.mode,
        o.worst,
        o.resets,
        o.kappa[0],
        o.kappa[1],
        o.breach.as_deref().unwrap_or("-")
    );
    eprintln!("{row}");
    row
}

fn completed_within(o: &Outcome, bound: f64) -> bool {
    o.state == MissionState::Completed && o.worst < bound
}

#[test]
fn packet_loss_up_to_40_percent_and_latency_up_to_100_ms_with_jitter_keep_tracking() {
    let mut rows = Vec::new();
    for loss in [0.0, 0.1, 0.2, 0.3, 0.4] {
        let o = fly(&Fault { loss, ..Default::default() });
        rows.push(row("packet loss", &format!("{:.0} %", loss * 100.0), &o));
        assert!(completed_within(&o, 0.12), "loss {loss}: {o:?}");
        // The dual-mode cascade holds the calm mission to about 1 cm (issue 18; 32 seeds:
        // worst 0.010 m, docs/robustness.md).
        assert!(loss > 0.0 || o.worst < 0.015, "no fault: {o:?}");
    }
    for ms in [0.0, 25.0, 50.0, 100.0] {
        let faults = Faults { jitter: 0.01, ..Default::default() };
        let o = fly(&Fault { latency: Some(ms * 1e-3), faults, ..Default::default() });
        rows.push(row("latency + 0–10 ms jitter", &format!("{ms:.0} ms"), &o));
        assert!(completed_within(&o, 0.12), "latency {ms} ms: {o:?}");
    }
}

#[test]
fn clock_skew_between_vehicles_is_absorbed_by_timesync() {
    for (offset, drift) in [(3.7, 0.0), (0.8, 100e-6), (250.0, -200e-6)] {
        let clocks = vec![VehicleClock::default(), VehicleClock { offset, drift, boot: 0.0 }];
        let o = fly(&Fault { faults: Faults { clocks, ..Default::default() }, ..Default::default() });
        row("clock skew (vehicle 1)", &format!("{offset:+} s, {:+.0} ppm", drift * 1e6), &o);
        assert!(completed_within(&o, 0.12), "skew {offset} s {drift}: {o:?}");
    }
}

#[test]
fn a_weaker_quadrotor_a_heavier_hose_and_gusts_stay_within_bounds() {
    for scale in [0.9, 0.8] {
        let faults = Faults { thrust_scale: vec![1.0, scale], ..Default::default() };
        let o = fly(&Fault { faults, ..Default::default() });
        row("weaker quadrotor (vehicle 1)", &format!("{:.0} % weaker", (1.0 - scale) * 100.0), &o);
        // 20 % weaker is the fragile row: over 32 seeds (docs/robustness.md) 27 complete with
        // a p95 of 0.22 m and a worst of 0.28 m; one seed is held to that worst, not to 0.08.
        let bound = if scale < 0.85 { 0.3 } else { 0.08 };
        assert!(completed_within(&o, bound), "thrust {scale}: {o:?}");
        assert!((o.kappa[1] - scale).abs() < 0.05, "the weak vehicle's effectiveness learnt: {o:?}");
    }
    for scale in [1.1, 1.2] {
        let o = fly(&Fault { hose_mass_scale: Some(scale), ..Default::default() });
        row("heavier hose", &format!("{:.0} % heavier", (scale - 1.0) * 100.0), &o);
        assert!(completed_within(&o, 0.08), "hose ×{scale}: {o:?}");
    }
    for peak in [1.0, 2.0, 3.0] {
        let gust = Gust { start: START + 4.0, duration: 2.0, peak: Vector3::new(0.0, peak, 0.0) };
        let o = fly(&Fault { faults: Faults { gusts: vec![gust], ..Default::default() }, ..Default::default() });
        row("gust (north, 2 s)", &format!("{peak} m/s²"), &o);
        // The LQR's horizontal stiffness: about 0.5 m per m/s² of gust. The model as it was
        // knows no horizontal force while the accelerometer feels the gust (since the
        // emulated IMU feels external forces): the filter may diverge at any of these
        // peaks: the mission pauses and the team holds on the LQR, or, after three
        // divergences within 10 s, the mission is aborted and the team holds (the defined
        // responses). The offset-free controller's rows are tests/wind.rs's.
        {
            let paused = o.state == MissionState::Paused && o.mode == TeamMode::Flying;
            let held =
                o.state == MissionState::Aborted && o.mode == TeamMode::Holding && o.reason.starts_with("divergence");
            assert!(completed_within(&o, 0.6 * peak) || paused || held, "gust {peak}: {o:?}");
        }
    }
}

#[test]
fn a_vehicle_rebooting_mid_mission_ends_in_the_coordinated_landing() {
    let reboot = Reboot { vehicle: 1, at: START + 5.0, down: 2.0 };
    let o = fly(&Fault { faults: Faults { reboots: vec![reboot], ..Default::default() }, ..Default::default() });
    row("reboot (vehicle 1, 2 s down)", "mid-move", &o);
    assert_eq!(o.state, MissionState::Aborted, "{o:?}");
    let left = o.failsafe_at.expect("the team left flying");
    assert!(left - reboot.at <= 0.5 + 0.35, "the team holds within 0.5 s of the link-loss threshold: {left}");
    assert!(matches!(o.mode, TeamMode::Landing | TeamMode::Idle), "then lands: {o:?}");
}
