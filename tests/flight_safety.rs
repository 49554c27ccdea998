//! The flight manager's responses to a bad estimate, in virtual time against the emulated
//! fleet: a vehicle's position jumping 2 m (a faulty position source) makes the filter
//! diverge; the team first holds its formation on the LQR (mission paused), and once the
//! filter has diverged three times within 10 s every vehicle holds on its own.

mod common;

use mavlink::dialects::common::MavMessage;
use nalgebra::Vector3;
use skyhose::emulator::Fleet;
use skyhose::link::codec::Telemetry;
use skyhose::mission::Mission;
use skyhose::safety::Limits;
use skyhose::service::flight::{FlightManager, MissionState, TeamCommand, TeamMode};
use skyhose::service::virtual_mission::fly_manager;

#[test]
fn a_diverging_estimate_pauses_the_mission_then_puts_the_team_on_its_own_hold() {
    let sc = common::scenario("setpoint-2quad");
    let p = sc.system.clone();
    let mut fleet = Fleet::new(&p, sc.initial.clone(), 1, skyhose::control::DEFAULT_THRUST_FACTOR);
    fleet.set_sensors(sc.telemetry.clone());
    let core = skyhose::service::ControlCore::new(&sc).unwrap();
    let eq = sc.equilibrium.clone().unwrap();
    let mut fm = FlightManager::new(core, vec![1, 2], Default::default(), eq, Limits::unbounded(), true);
    let mission: Mission = serde_json::from_str(r#"{"steps": [{"kind": "hold", "duration": 60}]}"#).unwrap();
    let (mut started, mut paused_at, mut held_at) = (false, None, None);
    fly_manager(&mut fleet, &mut fm, 1, 40.0, 1e-3, 10, |t, fm, fleet| {
        if !started && t > 6.0 {
            fm.command(t, TeamCommand::Create(mission.clone())).unwrap();
            fm.command(t, TeamCommand::Start(1)).unwrap();
            started = true;
        }
        // From 10 s on, vehicle 0's position source reads 2 m high, at 50 Hz.
        if t >= 10.0 && ((t * 100.0).round() as i64) % 2 == 0 {
            let x = fleet.state().positions(&p)[p.quads()[0].index] + Vector3::new(0.0, 0.0, 2.0);
            let bad = Telemetry::LocalPosition { t, position: x, velocity: Vector3::zeros() };
            fm.heard(0, t, &MavMessage::HEARTBEAT(Default::default()), &bad);
        }
        let state = fm.missions().first().map(|r| r.state);
        if paused_at.is_none() && state == Some(MissionState::Paused) {
            paused_at = Some(t);
        }
        if held_at.is_none() && fm.mode().0 == TeamMode::Holding {
            held_at = Some(t);
        }
    });
    let (mode, _, why) = fm.mode();
    let breach = fm.breach().cloned();
    eprintln!("paused at {paused_at:?}, team hold at {held_at:?} ({why}); breach {breach:?}");
    assert!(paused_at.is_some_and(|t| t > 10.0), "the first divergence pauses the mission");
    assert_eq!(mode, TeamMode::Holding);
    assert!(why.starts_with("divergence: the filter diverged 3 times"), "{why}");
    assert!(held_at.unwrap() > paused_at.unwrap());
    assert_eq!(fm.missions()[0].state, MissionState::Aborted);
    assert!(fleet.autopilots().iter().all(|a| a.mode() == skyhose::emulator::Mode::Hold));
}

#[test]
fn a_stalled_control_loop_holds_a_flying_team_and_is_only_an_event_when_held() {
    let sc = common::scenario("setpoint-2quad");
    let mut fleet = Fleet::new(&sc.system, sc.initial.clone(), 1, skyhose::control::DEFAULT_THRUST_FACTOR);
    fleet.set_sensors(sc.telemetry.clone());
    let core = skyhose::service::ControlCore::new(&sc).unwrap();
    let eq = sc.equilibrium.clone().unwrap();
    let mut fm = FlightManager::new(core, vec![1, 2], Default::default(), eq, Limits::unbounded(), true);
    let mission: Mission = serde_json::from_str(r#"{"steps": [{"kind": "hold", "duration": 60}]}"#).unwrap();
    let bound = skyhose::service::flight::LOOP_STALL;
    let (mut short, mut long, mut again) = (None, None, None);
    fly_manager(&mut fleet, &mut fm, 1, 12.0, 1e-3, 10, |t, fm, _| {
        if t > 4.0 && fm.missions().is_empty() {
            fm.command(t, TeamCommand::Create(mission.clone())).unwrap();
            fm.command(t, TeamCommand::Start(1)).unwrap();
        }
        // A tick just inside the bound, then one past it, then another once held.
        if t > 6.0 && short.is_none() {
            short = Some((fm.watch_loop(t, 0.99 * bound), fm.mode().0));
        }
        if t > 7.0 && long.is_none() {
            long = Some((fm.watch_loop(t, 2.0 * bound), fm.mode().0));
        }
        if t > 8.0 && again.is_none() {
            again = Some((fm.watch_loop(t, 2.0 * bound), fm.mode().0));
        }
    });
    let (mode, _, why) = fm.mode();
    eprintln!("short {short:?}, long {long:?}, again {again:?}; {mode:?}: {why}");
    assert_eq!(short, Some((false, TeamMode::Flying)), "inside the bound nothing happens");
    assert_eq!(long, Some((true, TeamMode::Holding)), "past it the flying team holds at once");
    assert_eq!(again, Some((true, TeamMode::Holding)), "a held team stays held");
    assert!(why.starts_with("loop stall: a control tick took 500 ms of work (bound 250 ms)"), "{why}");
    assert_eq!(fm.breach().map(|b| b.kind), Some("loop_stall"));
    assert_eq!(fm.missions()[0].state, MissionState::Aborted);
    assert!(fleet.autopilots().iter().all(|a| a.mode() == skyhose::emulator::Mode::Hold));
}

/// Flies the air-start team for `seconds` under `limits`; returns the breach that ended in a
/// team hold, if one did.
fn breach_under(limits: Limits, seconds: f64) -> Option<skyhose::service::flight::Breach> {
    let sc = common::scenario("setpoint-2quad");
    let p = sc.system.clone();
    let mut fleet = Fleet::new(&p, sc.initial.clone(), 1, skyhose::control::DEFAULT_THRUST_FACTOR);
    fleet.set_sensors(sc.telemetry.clone());
    let core = skyhose::service::ControlCore::new(&sc).unwrap();
    let mut fm =
        FlightManager::new(core, vec![1, 2], Default::default(), sc.equilibrium.clone().unwrap(), limits, true);
    fly_manager(&mut fleet, &mut fm, 1, seconds, 1e-3, 10, |_, _, _| {});
    let (mode, _, why) = fm.mode();
    eprintln!("{mode:?}: {why}");
    (mode == TeamMode::Holding).then(|| fm.breach().cloned()).flatten()
}

#[test]
fn geofence_tilt_separation_and_thrust_limits_put_the_team_on_hold() {
    // The formation as flown: x_0 at the origin, the hose hanging to z ≈ −0.5 m, the
    // vehicles 0.6 m apart; the first seconds swing it (the perturbed initial state).
    let base = Limits::unbounded();
    let fence = Limits {
        geofence_min: [-1.0, -1.0, -0.3],
        geofence_max: [1.6, 1.0, 1.0],
        monitor_slack: [0.0, 10.0],
        ..base.clone()
    };
    let b = breach_under(fence, 6.0).expect("the hose hangs below the fence's floor");
    assert_eq!(b.kind, "geofence", "{b:?}");
    let tilt = Limits { max_tilt_deg: 1.0, monitor_slack: [0.5, 0.0], ..base.clone() };
    assert_eq!(breach_under(tilt, 6.0).map(|b| b.kind), Some("tilt"));
    let apart = Limits { min_separation: 1.0, ..base.clone() };
    assert_eq!(breach_under(apart, 3.0).map(|b| b.kind), Some("separation"));
    let thrust = Limits { thrust_margin: 0.6, ..base.clone() };
    assert_eq!(breach_under(thrust, 6.0).map(|b| b.kind), Some("thrust"));
    // Within the defaults (no site), none of them.
    assert_eq!(breach_under(base, 6.0), None);
}
