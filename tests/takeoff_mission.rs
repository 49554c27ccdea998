//! A mission that takes off from the ground, flown in virtual time by the flight manager
//! against the emulated fleet (default sensors): arm, climb under the vehicles' own hold,
//! the filter started on the hanging shape and left to settle while they hold, OFFBOARD,
//! hold, a 1 m move, land; judged against the true state.

mod common;

use skyhose::emulator::Fleet;
use skyhose::mission::Mission;
use skyhose::safety::Limits;
use skyhose::service::flight::{FlightManager, MissionState, TeamCommand, TeamMode};
use skyhose::service::virtual_mission::fly_manager;

#[test]
fn a_mission_takes_off_from_the_ground_flies_and_lands() {
    let sc = common::scenario("setpoint-2quad");
    let p = sc.system.clone();
    let eq = sc.equilibrium.clone().unwrap();
    let mut fleet = Fleet::on_ground(&p, &eq.state(&p), 0.0, 1, skyhose::control::DEFAULT_THRUST_FACTOR);
    fleet.set_sensors(sc.telemetry.clone());
    let core = skyhose::service::ControlCore::new(&sc).unwrap();
    let mut fm = FlightManager::new(core, vec![1, 2], Default::default(), eq.clone(), Limits::default(), false);
    let mission: Mission = serde_json::from_str(
        r#"{"steps": [{"kind": "takeoff", "height": 2.5}, {"kind": "hold", "duration": 3},
            {"kind": "move", "formation": {"offset": [1, 0, 0]}, "duration": 8},
            {"kind": "track", "trajectory": {"kind": "paper", "scale": 0.25, "speed": 0.5}, "duration": 16, "ramp": 4},
            {"kind": "land"}]}"#,
    )
    .unwrap();
    let (mut started, mut last_print) = (false, -1.0);
    let mut engaged: Option<(f64, usize)> = None;
    let (mut worst, mut worst_swing, mut resets_flying) = (0.0f64, 0.0f64, 0);
    fly_manager(&mut fleet, &mut fm, 1, 70.0, 1e-3, 10, |t, fm, fleet| {
        if !started && t > 1.0 {
            fm.command(t, TeamCommand::Create(mission.clone())).unwrap();
            fm.command(t, TeamCommand::Start(1)).unwrap();
            started = true;
        }
        let s = fleet.state();
        let resets = fm.core().filter().health(t).resets;
        let (mode, _, why) = fm.mode();
        if mode == TeamMode::Flying {
            let (since, resets0) = *engaged.get_or_insert((t, resets));
            resets_flying = resets - resets0;
            // The team's truth against the desired x_0, after the hand-over's first 3 s.
            if t - since > 3.0 {
                worst = worst.max(fm.core().desired_x0(t).map_or(f64::INFINITY, |d| (s.x0 - d).norm()));
            }
            let pos = s.positions(&p);
            let quads: Vec<_> = p.quads().iter().map(|q| pos[q.index]).collect();
            if let Ok(qs) = skyhose::estimate::quasi_static::quasi_static(&p, &quads, &s.R) {
                let swing = s.q.iter().zip(&qs.q).map(|(a, b)| a.dot(b).clamp(-1.0, 1.0).acos()).fold(0.0, f64::max);
                worst_swing = worst_swing.max(swing.to_degrees());
            }
        }
        if t - last_print >= 2.0 {
            last_print = t;
            let x = &fm.core().filter().belief().x;
            eprintln!(
                "t {t:5.1} {mode:?} x0 truth [{:.2}, {:.2}, {:.2}] estimate error {:.3} m, resets {resets} ({why})",
                s.x0.x,
                s.x0.y,
                s.x0.z,
                (s.x0 - x.x0).norm()
            );
        }
    });
    let rec = &fm.missions()[0];
    eprintln!(
        "mission {:?} ({:?}); engaged at {engaged:?}; while flying: filter resets {resets_flying}, largest true \
         |x0 - x0d| {worst:.3} m, largest swing off the hanging shape {worst_swing:.1}°",
        rec.state, rec.reason
    );
    assert_eq!((rec.state, rec.reason.as_deref()), (MissionState::Completed, Some("landed")));
    assert_eq!(fm.mode().0, TeamMode::Idle);
    assert!(fm.sessions().all(|s| s.armed() == Some(false)));
    assert_eq!(resets_flying, 0, "the filter held from the hand-over on");
    assert!(worst < 0.15, "true |x0 - x0d| {worst} m");
    let lowest = fleet.state().positions(&p).iter().map(|x| x.z).fold(f64::INFINITY, f64::min);
    assert!(lowest > -0.01 && (fleet.state().x0.x - 1.0).abs() < 0.3, "landed near the move's end, on the ground");
}
