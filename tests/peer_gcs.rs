//! pymavlink as a fake vehicle against skyhose's ground-station link: it hears our heartbeat
//! (sysid 255, component 190, MAV_TYPE_GCS) and our setpoints (right target, mask 7, unit
//! quaternion), and we learn its address and health from its heartbeats.
#![allow(non_snake_case)]

mod common;

use std::process::Command;
use std::time::Duration;

use nalgebra::Vector3;
use skyhose::link::codec::{AttitudeSetpoint, Telemetry, attitude_target};
use skyhose::link::gcs::{GcsLink, gcs_heartbeat};

use common::python;

#[tokio::test]
async fn a_pymavlink_vehicle_hears_our_heartbeat_and_setpoints() {
    let Some(py) = python() else { return };
    let mut link = GcsLink::bind("127.0.0.1:0".parse().unwrap(), 1).await.unwrap();
    let port = link.local_addr().unwrap().port();
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/peers/vehicle.py");
    let child = tokio::process::Command::from(Command::new(py)).arg(script).arg(port.to_string()).output();
    let runner = tokio::spawn(child);
    let start = tokio::time::Instant::now();
    let (mut heard, mut k) = (0usize, 0u64);
    let R = skyhose::math::so3::exp(&Vector3::new(0.0, 0.0, 0.4));
    while start.elapsed() < Duration::from_millis(2300) {
        let t = start.elapsed().as_secs_f64();
        for (_, _, tel) in link.poll(t) {
            if let Telemetry::Heartbeat { custom_mode, armed } = tel {
                assert_eq!((skyhose::link::profile::px4_main_mode(custom_mode), armed), (3, true));
                heard += 1;
            }
        }
        if k % 50 == 0 {
            link.send(&gcs_heartbeat()).await.unwrap();
        }
        link.send(&attitude_target(&AttitudeSetpoint { R, Omega: None, thrust: 0.5 }, 1, (t * 1e3) as u32))
            .await
            .unwrap();
        k += 1;
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let out = runner.await.unwrap().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    eprintln!("{doc}");
    assert!(link.connected() && heard >= 10, "heard {heard} vehicle heartbeats");
    let r = link.health.report(start.elapsed().as_secs_f64());
    assert!(r.loss < 0.05, "{r:?}");
    let hb = &doc["heartbeats"][0];
    assert_eq!(
        (hb["sys"].as_u64(), hb["comp"].as_u64(), hb["type"].as_u64()),
        (Some(255), Some(190), Some(6)),
        "MAV_TYPE_GCS"
    );
    assert!(doc["n_setpoints"].as_u64().unwrap() > 50);
    for sp in doc["setpoints"].as_array().unwrap() {
        assert_eq!((sp["sys"].as_u64(), sp["target"].as_u64(), sp["mask"].as_u64()), (Some(255), Some(1), Some(7)));
        let n: f64 = sp["q"].as_array().unwrap().iter().map(|c| c.as_f64().unwrap().powi(2)).sum();
        assert!((n - 1.0).abs() < 1e-5);
        assert!((sp["thrust"].as_f64().unwrap() - 0.5).abs() < 1e-6);
    }
}
