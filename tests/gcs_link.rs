//! The ground station's UDP link under hostile input: random bytes, a bad CRC, another
//! system's frames and MAVLink 1 frames are counted and ignored (never a panic), and the
//! link keeps working for the expected vehicle; a vehicle that stops sending turns silent.

use std::time::Duration;

use mavlink::{MavHeader, MavlinkVersion};
use nalgebra::{Matrix3, Vector3};
use skyhose::link::codec::{Telemetry, attitude_quaternion, px4_heartbeat, to_frame};
use skyhose::link::gcs::GcsLink;
use skyhose::link::health::SILENT_AFTER;

fn header(sys: u32, sequence: u8) -> MavHeader {
    MavHeader { system_id: sys, component_id: 1, sequence }
}

#[tokio::test]
async fn garbage_foreign_and_v1_frames_are_counted_and_ignored() {
    let mut link = GcsLink::bind("127.0.0.1:0".parse().unwrap(), 1).await.unwrap();
    let to = link.local_addr().unwrap();
    let vehicle = tokio::net::UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let good = to_frame(header(1, 0), &attitude_quaternion(1.0, &Matrix3::identity(), &Vector3::zeros()));
    let mut bad_crc = good.clone();
    let last = bad_crc.len() - 1;
    bad_crc[last] ^= 0x5a;
    let foreign = to_frame(header(7, 0), &px4_heartbeat(3, 0, true));
    let mut v1 = Vec::new();
    mavlink::write_versioned_msg(&mut v1, MavlinkVersion::V1, header(1, 1), &px4_heartbeat(3, 0, true)).unwrap();
    let mut rng = 0x2545_f491_4f6c_dd1du64;
    let random: Vec<u8> = (0..200)
        .map(|_| {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            (rng >> 24) as u8
        })
        .collect();
    for datagram in [&random[..], &bad_crc, &foreign, &v1, &[][..], &[0xFD][..]] {
        vehicle.send_to(datagram, to).await.unwrap();
    }
    tokio::time::sleep(Duration::from_millis(50)).await;
    let heard = link.poll(0.1);
    assert!(heard.is_empty(), "{heard:?}");
    assert!(!link.connected(), "nothing from sysid 1 was valid MAVLink 2");
    assert_eq!(link.health.foreign, 1, "the other system's frame");
    assert!(link.health.rejected >= 4, "random, bad CRC, v1, empty, truncated: {}", link.health.rejected);
    // The expected vehicle still gets through.
    vehicle.send_to(&good, to).await.unwrap();
    tokio::time::sleep(Duration::from_millis(50)).await;
    let heard = link.poll(0.2);
    assert!(matches!(heard.as_slice(), [(_, _, Telemetry::Attitude { .. })]), "{heard:?}");
    // Stamped when it arrived (~50 ms before the poll at 0.2), not when polled.
    let arrival = heard[0].0;
    assert!(arrival < 0.2 - 0.03 && arrival > 0.0, "arrival {arrival}");
    assert!(link.connected());
    assert!(!link.health.report(0.2).silent);
    assert!(link.health.report(0.2 + SILENT_AFTER + 0.01).silent, "silent after {SILENT_AFTER} s");
    eprintln!("foreign {}, rejected {}", link.health.foreign, link.health.rejected);
}

/// Datagrams that came while the caller's runtime did not run the link's receiving task (a
/// long tick on a current-thread runtime) are read by the poll itself, from the socket: a
/// stalled loop does not judge its own silence a lost link.
#[test]
fn a_poll_reads_what_the_receiving_task_has_not_yet() {
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    rt.block_on(async {
        let mut link = GcsLink::bind("127.0.0.1:0".parse().unwrap(), 1).await.unwrap();
        let to = link.local_addr().unwrap();
        let vehicle = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        let frame =
            |k: u8| to_frame(header(1, k), &attitude_quaternion(f64::from(k), &Matrix3::identity(), &Vector3::zeros()));
        // Heard once, through the receiving task.
        vehicle.send_to(&frame(0), to).unwrap();
        tokio::time::sleep(Duration::from_millis(20)).await;
        assert_eq!(link.poll(0.0).len(), 1);
        // Then 0.4 s of work without an await: the task cannot run.
        std::thread::sleep(Duration::from_millis(400));
        for k in 1..=5 {
            vehicle.send_to(&frame(k), to).unwrap();
        }
        std::thread::sleep(Duration::from_millis(20));
        let heard = link.poll(0.42);
        assert_eq!(heard.len(), 5, "{heard:?}");
        let stamps: Vec<u8> = heard
            .iter()
            .map(|(_, _, tel)| match tel {
                Telemetry::Attitude { t, .. } => *t as u8,
                _ => 255,
            })
            .collect();
        assert_eq!(stamps, vec![1, 2, 3, 4, 5], "in the order sent");
        assert!(!link.health.report(0.42).silent, "heard just now");
    });
}
