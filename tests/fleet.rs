//! The emulated fleet: vehicles hold the hanging formation on their own, and stream PX4's
//! telemetry at its rates.

mod common;

use mavlink::dialects::common::MavMessage;
use skyhose::emulator::{Fleet, Mode};
use skyhose::link::codec::{Telemetry, decode};

#[test]
fn the_fleet_holds_its_formation_and_streams_telemetry() {
    let sc = common::scenario("setpoint-2quad");
    let p = &sc.system;
    let start = sc.equilibrium.clone().unwrap().state(p);
    let mut fleet = Fleet::new(p, start.clone(), 1, 2.5);
    let mut counts = [[0usize; 10]; 2];
    let mut last_battery = [100i8; 2];
    for _ in 0..10_000 {
        for (j, msg) in fleet.telemetry() {
            let k = match (&msg, decode(&msg).unwrap()) {
                (_, Telemetry::Heartbeat { armed, .. }) => {
                    assert!(armed);
                    0
                }
                (_, Telemetry::Attitude { .. }) => 1,
                (_, Telemetry::LocalPosition { .. }) => 2,
                (_, Telemetry::Imu { .. }) => 3,
                (MavMessage::SYS_STATUS(s), _) => {
                    assert!(s.voltage_battery > 13_000 && s.voltage_battery < 16_900, "{}", s.voltage_battery);
                    last_battery[j] = s.battery_remaining;
                    4
                }
                (MavMessage::BATTERY_STATUS(_), _) => 5,
                (MavMessage::GLOBAL_POSITION_INT(g), _) => {
                    assert!((g.lat as f64 * 1e-7 - 47.397742).abs() < 1e-4, "near home");
                    6
                }
                (_, Telemetry::AttitudeTarget { thrust, .. }) => {
                    // The position hold's own thrust, reported as PX4 does in every mode.
                    assert!(thrust > 0.0 && thrust < 1.0, "{thrust}");
                    7
                }
                (_, Telemetry::Odometry { .. }) => 8,
                (MavMessage::ATTITUDE(a), _) => {
                    assert!(a.yaw.is_finite() && a.roll.abs() < 0.2, "{a:?}");
                    9
                }
                (other, _) => panic!("unexpected {other:?}"),
            };
            counts[j][k] += 1;
        }
        assert!(fleet.step(1e-3));
    }
    eprintln!(
        "per vehicle in 10 s [heartbeat, attitude, position, imu, sys, battery, global, attitude target, odometry, euler]: {counts:?}; battery {last_battery:?}%"
    );
    for c in counts {
        let at = |k: usize, lo: usize, hi: usize| (lo..=hi).contains(&c[k]);
        assert!(at(0, 10, 11) && at(1, 499, 501) && at(2, 499, 501) && at(3, 499, 501), "{c:?}");
        assert!(at(4, 10, 11) && at(5, 10, 11) && at(6, 99, 101) && at(7, 499, 501), "{c:?}");
        assert!(at(8, 299, 301) && at(9, 99, 101), "{c:?}");
    }
    assert!(
        last_battery.iter().all(|&b| b < 100 && b > 90),
        "10 s of hover with the hose uses a little: {last_battery:?}"
    );
    let (x0, x1) = (start.positions(p), fleet.state().positions(p));
    let drift = [0, 10].iter().map(|&k| (x1[k] - x0[k]).norm()).fold(0.0, f64::max);
    eprintln!("position hold with the hose: largest vehicle drift after 10 s {drift:.3} m");
    assert!(drift < 0.1, "{drift}");
    assert!(fleet.autopilots().iter().all(|a| a.mode() == Mode::Hold));
}

#[test]
fn imperfect_telemetry_is_noisy_lossy_and_late_as_configured() {
    use skyhose::estimate::telemetry::TelemetryConfig;
    let sc = common::scenario("setpoint-2quad");
    let p = &sc.system;
    let start = sc.equilibrium.clone().unwrap().state(p);
    // Noise only: the position error has the configured spread.
    let mut fleet = Fleet::new(p, start.clone(), 1, 2.5);
    fleet.set_sensors(TelemetryConfig { seed: 9, latency: 0.0, ..TelemetryConfig::default() });
    let mut sq = 0.0;
    let mut count = 0;
    for _ in 0..4000 {
        for (j, msg) in fleet.telemetry() {
            if let Telemetry::LocalPosition { position, .. } = decode(&msg).unwrap() {
                let truth = fleet.state().positions(p)[p.quads()[j].index];
                sq += (position - truth).norm_squared();
                count += 1;
            }
        }
        assert!(fleet.step(1e-3));
    }
    let sigma = (sq / (3.0 * count as f64)).sqrt();
    eprintln!("position noise: {sigma:.4} m over {count} messages (configured 0.01)");
    assert!((sigma - 0.01).abs() < 0.0015, "{sigma}");
    // Loss and latency.
    let mut fleet = Fleet::new(p, start, 1, 2.5);
    fleet.set_sensors(TelemetryConfig { loss: 0.3, latency: 0.05, seed: 3, ..TelemetryConfig::default() });
    let (mut attitudes, mut first) = (0, None);
    for _ in 0..10_000 {
        for (_, msg) in fleet.telemetry() {
            if let Telemetry::Attitude { .. } = decode(&msg).unwrap() {
                attitudes += 1;
                first.get_or_insert(fleet.time());
            }
        }
        assert!(fleet.step(1e-3));
    }
    eprintln!("30% loss: {attitudes} of ~1000 attitude messages; first delivered at {first:?} s");
    assert!((650..=750).contains(&attitudes), "{attitudes}");
    assert!(first.unwrap() >= 0.05 - 1e-9);
}

#[test]
fn message_intervals_and_requests_change_what_a_vehicle_sends_and_are_acknowledged() {
    use mavlink::dialects::common::{COMMAND_LONG_DATA, MavCmd, MavResult};
    let sc = common::scenario("setpoint-2quad");
    let p = &sc.system;
    let mut fleet = Fleet::new(p, sc.equilibrium.clone().unwrap().state(p), 1, 2.5);
    let command = |command, param1, param2| {
        MavMessage::COMMAND_LONG(COMMAND_LONG_DATA { command, param1, param2, target_system: 1, ..Default::default() })
    };
    let ack_of = |replies: Vec<MavMessage>| match replies.as_slice() {
        [MavMessage::COMMAND_ACK(a)] => a.result,
        other => panic!("{other:?}"),
    };
    let gcs = (255, 190);
    // ODOMETRY at 100 Hz, ATTITUDE_QUATERNION off, on vehicle 0 only.
    let r = fleet.receive(0, gcs, &command(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, 331.0, 10_000.0));
    assert_eq!(ack_of(r), MavResult::MAV_RESULT_ACCEPTED);
    let r = fleet.receive(0, gcs, &command(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, 31.0, -1.0));
    assert_eq!(ack_of(r), MavResult::MAV_RESULT_ACCEPTED);
    let r = fleet.receive(0, gcs, &command(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, 4242.0, 1e4));
    assert_eq!(ack_of(r), MavResult::MAV_RESULT_UNSUPPORTED);
    let r = fleet.receive(0, gcs, &command(MavCmd::MAV_CMD_REQUEST_MESSAGE, 147.0, 0.0));
    assert_eq!(ack_of(r), MavResult::MAV_RESULT_ACCEPTED);
    let (mut odometry, mut attitude, mut battery, mut other_attitude) = (0, 0, 0, 0);
    for k in 0..1000 {
        for (j, msg) in fleet.telemetry() {
            match (j, &msg) {
                (0, MavMessage::ODOMETRY(_)) => odometry += 1,
                (0, MavMessage::ATTITUDE_QUATERNION(_)) => attitude += 1,
                (0, MavMessage::BATTERY_STATUS(_)) if k < 5 => battery += 1,
                (1, MavMessage::ATTITUDE_QUATERNION(_)) => other_attitude += 1,
                _ => {}
            }
        }
        assert!(fleet.step(1e-3));
    }
    eprintln!(
        "1 s: odometry {odometry}, attitude {attitude}, requested battery {battery}, vehicle 1 attitude {other_attitude}"
    );
    assert!((99..=101).contains(&odometry) && attitude == 0 && battery >= 1 && (49..=51).contains(&other_attitude));
}
