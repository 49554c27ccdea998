//! Observability of the hose through the vehicles' sensors.

mod common;

use skyhose::estimate::SensorNoise;
use skyhose::estimate::observability::{SensorKind::*, observability};

#[test]
fn the_accelerometer_is_what_makes_the_hose_well_observable() {
    let sc = common::scenario("setpoint-2quad");
    let traj = sc.trajectory.as_ref().unwrap();
    let noise = SensorNoise::default();
    let all =
        observability(&sc.system, traj, &[Position, Velocity, Attitude, BodyRates, SpecificForce], &noise, 2.0, 0.01)
            .unwrap();
    let no_acc =
        observability(&sc.system, traj, &[Position, Velocity, Attitude, BodyRates], &noise, 2.0, 0.01).unwrap();
    let pos = observability(&sc.system, traj, &[Position], &noise, 2.0, 0.01).unwrap();
    eprintln!(
        "lambda_min: all {:.3e}, no accelerometer {:.3e}, position only {:.3e} (rank {}/{})",
        all.eigenvalues[0], no_acc.eigenvalues[0], pos.eigenvalues[0], pos.rank, pos.dim
    );
    assert_eq!(all.rank, all.dim);
    assert!(all.eigenvalues[0] > 10.0 * no_acc.eigenvalues[0]);
    assert!(pos.rank < pos.dim, "positions alone cannot see the quadrotors' attitudes");
    // The weakest direction with every sensor is the rates of the middle links.
    let names: Vec<&str> = all.weakest[0].1.iter().map(|(n, _)| n.as_str()).collect();
    assert!(names.iter().all(|n| n.starts_with("varpi")), "{names:?}");
}
