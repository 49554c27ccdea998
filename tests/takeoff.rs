//! Take-off and landing with the hose on the ground (issue 6): the emulated vehicles arm on
//! the ground with the hose lying flat, climb vertically under their own position hold until
//! the hose hangs free, hold, then land and disarm with the hose back on the ground. The
//! ground is unilateral, with friction.

mod common;

use mavlink::dialects::common::{COMMAND_LONG_DATA, MavCmd, MavMessage, MavResult};
use skyhose::emulator::fleet::HOME;
use skyhose::emulator::{Fleet, Mode};

fn command(target: u8, command: MavCmd, param1: f32, param7: f32) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA { command, param1, param7, target_system: target, ..Default::default() })
}

fn result(replies: &[MavMessage]) -> MavResult {
    match replies {
        [MavMessage::COMMAND_ACK(a)] => a.result,
        other => panic!("{other:?}"),
    }
}

fn fly(fleet: &mut Fleet, seconds: f64) -> (f64, f64) {
    // Deepest penetration of the ground and largest speed of any point seen.
    let p = fleet_params();
    let (mut depth, mut speed) = (0.0f64, 0.0f64);
    for _ in 0..(seconds * 1000.0) as usize {
        assert!(fleet.step(1e-3), "the plant stays regular");
        let s = fleet.state();
        assert!(s.is_finite());
        depth = depth.max(s.positions(&p).iter().map(|x| -x.z).fold(f64::MIN, f64::max));
        speed = speed.max(s.velocities(&p).iter().map(|v| v.norm()).fold(0.0, f64::max));
        let _ = fleet.telemetry();
    }
    (depth, speed)
}

fn fleet_params() -> skyhose::model::SystemParams {
    common::scenario("setpoint-2quad").system
}

#[test]
fn the_team_takes_off_with_the_hose_on_the_ground_hangs_it_and_lands_it() {
    let sc = common::scenario("setpoint-2quad");
    let p = &sc.system;
    let hanging = sc.equilibrium.clone().unwrap().state(p);
    let mut fleet = Fleet::on_ground(p, &hanging, 0.0, 1, 2.5);
    let n = p.n();
    let ground = *fleet.ground().unwrap();
    assert_eq!(ground.contacts(p, fleet.state()), n + 1, "everything on the ground");
    // Disarmed on the ground: nothing moves, nothing sinks.
    let (depth, speed) = fly(&mut fleet, 1.0);
    eprintln!("resting 1 s: deepest {depth:.2e} m, fastest {speed:.2e} m/s");
    assert!(depth < 1e-3 && speed < 0.05, "{depth} {speed}");
    let gcs = (255, 190);
    // Take-off is refused while disarmed; then arm and go to 2.5 m.
    let takeoff = |j: u8| command(j, MavCmd::MAV_CMD_NAV_TAKEOFF, 0.0, (HOME.2 + 2.5) as f32);
    assert_eq!(result(&fleet.receive(0, gcs, &takeoff(1))), MavResult::MAV_RESULT_DENIED);
    let start: Vec<_> = p.quads().iter().map(|q| fleet.state().positions(p)[q.index]).collect();
    for j in 0..2u8 {
        let arm = command(j + 1, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0);
        assert_eq!(result(&fleet.receive(j as usize, gcs, &arm)), MavResult::MAV_RESULT_ACCEPTED);
        assert_eq!(result(&fleet.receive(j as usize, gcs, &takeoff(j + 1))), MavResult::MAV_RESULT_ACCEPTED);
    }
    assert!(matches!(fleet.autopilots()[0].mode(), Mode::Takeoff { .. }));
    let mut lifted_off = None;
    // At the take-off speed (0.3 m/s), 2.5 m take ~8.3 s.
    for k in 0..14000 {
        assert!(fleet.step(1e-3));
        let _ = fleet.telemetry();
        if lifted_off.is_none() && ground.contacts(p, fleet.state()) == 0 {
            lifted_off = Some(k as f64 * 1e-3);
        }
    }
    let x = fleet.state().positions(p);
    let heights: Vec<f64> = p.quads().iter().map(|q| x[q.index].z).collect();
    let drift = p.quads().iter().zip(&start).map(|(q, s)| (x[q.index] - s).xy().norm()).fold(0.0, f64::max);
    let lowest = x.iter().map(|v| v.z).fold(f64::INFINITY, f64::min);
    eprintln!(
        "take-off: hose free of the ground at {lifted_off:?} s; after 14 s vehicles at {heights:?} m, \
         horizontal drift {drift:.3} m, lowest hose point {lowest:.2} m, modes {:?}",
        fleet.autopilots().iter().map(|a| a.mode()).collect::<Vec<_>>()
    );
    assert!(lifted_off.is_some_and(|t| t < 10.0));
    assert!(heights.iter().all(|z| (z - 2.5).abs() < 0.1), "{heights:?}");
    assert!(fleet.autopilots().iter().all(|a| a.mode() == Mode::Hold));
    assert!(drift < 0.3 && lowest > 0.5, "{drift} {lowest}");
    // Land: down at 0.5 m/s, the hose settles first, the vehicles touch down and disarm.
    for j in 0..2u8 {
        let land = command(j + 1, MavCmd::MAV_CMD_NAV_LAND, 0.0, 0.0);
        assert_eq!(result(&fleet.receive(j as usize, gcs, &land)), MavResult::MAV_RESULT_ACCEPTED);
    }
    let (depth, _) = fly(&mut fleet, 10.0);
    let on_ground = ground.contacts(p, fleet.state());
    eprintln!(
        "landed: armed {:?}, {on_ground}/{} points on the ground, deepest {depth:.2e} m",
        fleet.autopilots().iter().map(|a| a.armed()).collect::<Vec<_>>(),
        n + 1
    );
    assert!(fleet.autopilots().iter().all(|a| !a.armed()), "the land detector disarmed them");
    assert_eq!(on_ground, n + 1);
    assert!(depth < 5e-3, "{depth}");
}
