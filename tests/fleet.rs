//! The emulated fleet: vehicles hold the hanging formation on their own, and stream PX4's
//! telemetry at its rates.

mod common;

use skyhose::emulator::{Fleet, Mode};
use skyhose::link::codec::{Telemetry, decode};

#[test]
fn the_fleet_holds_its_formation_and_streams_telemetry() {
    let sc = common::scenario("setpoint-2quad");
    let p = &sc.system;
    let start = sc.equilibrium.clone().unwrap().state(p);
    let mut fleet = Fleet::new(p, start.clone(), 1, 2.5);
    let mut counts = [[0usize; 4]; 2];
    for _ in 0..10_000 {
        for (j, msg) in fleet.telemetry() {
            let k = match decode(&msg).unwrap() {
                Telemetry::Heartbeat { armed, .. } => {
                    assert!(armed);
                    0
                }
                Telemetry::Attitude { .. } => 1,
                Telemetry::LocalPosition { .. } => 2,
                Telemetry::Imu { .. } => 3,
                Telemetry::Other => panic!("unexpected"),
            };
            counts[j][k] += 1;
        }
        assert!(fleet.step(1e-3));
    }
    eprintln!("messages in 10 s per vehicle [heartbeat, attitude, position, imu]: {counts:?}");
    for c in counts {
        assert!(
            (10..=11).contains(&c[0])
                && (499..=501).contains(&c[1])
                && (499..=501).contains(&c[2])
                && (499..=501).contains(&c[3]),
            "{c:?}"
        );
    }
    let (x0, x1) = (start.positions(p), fleet.state().positions(p));
    let drift = [0, 10].iter().map(|&k| (x1[k] - x0[k]).norm()).fold(0.0, f64::max);
    eprintln!("position hold with the hose: largest vehicle drift after 10 s {drift:.3} m");
    assert!(drift < 0.1, "{drift}");
    assert!(fleet.autopilots().iter().all(|a| a.mode() == Mode::Hold));
}
