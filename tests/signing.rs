//! MAVLink 2 signing between the service and the vehicles, keys in config: the emulated
//! vehicles sign their telemetry and refuse unsigned or wrongly signed commands; the
//! service's link refuses and counts unsigned, wrongly signed and foreign-sysid telemetry;
//! and a signed team flies end to end. pymavlink (an independent implementation) verifies
//! the emulator's signatures and signs a frame the service's link accepts.

mod common;

use std::net::UdpSocket;
use std::time::{Duration, Instant};

use mavlink::MavHeader;
use mavlink::dialects::common::{COMMAND_LONG_DATA, HEARTBEAT_DATA, MavCmd, MavMessage};
use skyhose::emulator::{Fleet, udp};
use skyhose::link::codec::to_frame;
use skyhose::link::gcs::GcsLink;
use skyhose::link::signing::Signer;

const KEY: [u8; 32] = *b"skyhose-test-signing-key-32bytes";

fn ground(sequence: u8) -> MavHeader {
    MavHeader { system_id: 255, component_id: 190, sequence }
}

fn force_disarm() -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        command: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        param1: 0.0,
        param2: 21196.0,
        target_system: 1,
        target_component: 1,
        ..Default::default()
    })
}

/// Datagrams from the vehicle for `secs`: (source, bytes).
fn listen(sock: &UdpSocket, secs: f64) -> Vec<(std::net::SocketAddr, Vec<u8>)> {
    let end = Instant::now() + Duration::from_secs_f64(secs);
    let mut out = Vec::new();
    let mut buf = [0u8; 2048];
    while Instant::now() < end {
        if let Ok((n, from)) = sock.recv_from(&mut buf) {
            out.push((from, buf[..n].to_vec()));
        }
    }
    out
}

fn acks(datagrams: &[(std::net::SocketAddr, Vec<u8>)], verify: &Signer) -> usize {
    datagrams
        .iter()
        .flat_map(|(_, d)| verify.read(d).0)
        .filter(|(_, m)| matches!(m, MavMessage::COMMAND_ACK(a) if a.command == MavCmd::MAV_CMD_COMPONENT_ARM_DISARM))
        .count()
}

#[test]
fn signed_vehicles_refuse_unsigned_and_foreign_commands_and_sign_their_telemetry() {
    let sc = common::scenario("setpoint-2quad");
    let gcs = UdpSocket::bind("127.0.0.1:0").unwrap();
    gcs.set_read_timeout(Some(Duration::from_millis(20))).unwrap();
    let addr = gcs.local_addr().unwrap();
    let fleet = Fleet::new(&sc.plant, sc.initial.clone(), 1, skyhose::control::DEFAULT_THRUST_FACTOR);
    // Only vehicle 0 reports to our socket; vehicle 1 to a socket nobody reads.
    let sink = UdpSocket::bind("127.0.0.1:0").unwrap();
    let cfg = udp::UdpConfig {
        gcs: vec![addr, sink.local_addr().unwrap()],
        dt: sc.run.dt,
        duration: Some(4.0),
        cut: None,
        signing: Some(KEY),
    };
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build().unwrap();
    let emu = rt.spawn(udp::run(fleet, cfg, std::future::pending()));
    let verify = Signer::new(KEY, 9);
    let first = listen(&gcs, 0.5);
    let vehicle = first.first().expect("telemetry arrives").0;
    let signed: usize = first.iter().map(|(_, d)| verify.read(d).0.len()).sum();
    assert_eq!(signed, first.len(), "every telemetry frame carries a valid signature");
    assert!(first.iter().all(|(_, d)| d[2] & 1 == 1));
    // An unsigned force-disarm, then one signed with another key: refused, no answer.
    gcs.send_to(&to_frame(ground(0), &force_disarm()), vehicle).unwrap();
    let stranger = Signer::new([0x55; 32], 0);
    gcs.send_to(&stranger.frame(ground(1), &force_disarm()), vehicle).unwrap();
    let after = listen(&gcs, 0.5);
    assert_eq!(acks(&after, &verify), 0, "no ACK for refused commands");
    // A signed command is answered.
    let ours = Signer::new(KEY, 0);
    let arm = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        command: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        param1: 1.0,
        target_system: 1,
        target_component: 1,
        ..Default::default()
    });
    gcs.send_to(&ours.frame(ground(2), &arm), vehicle).unwrap();
    let answered = listen(&gcs, 0.5);
    assert_eq!(acks(&answered, &verify), 1, "the signed command is acknowledged");
    let (stats, fleet) = rt.block_on(emu).unwrap().unwrap();
    eprintln!("emulator: {stats:?}");
    assert_eq!((stats.unsigned, stats.bad_signature), (1, 1), "{stats:?}");
    assert!(fleet.autopilots()[0].armed(), "the refused disarm did nothing");
    // pymavlink, with the same key, verifies the emulator's signatures (independent SHA-256
    // signing and timestamp checks).
    if let Some(py) = common::python() {
        let dir = std::env::temp_dir().join(format!("skyhose-signing-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let frames = dir.join("frames.bin");
        let mut all = Vec::new();
        for (_, d) in first.iter().take(40) {
            all.extend_from_slice(&(d.len() as u16).to_le_bytes());
            all.extend_from_slice(d);
        }
        std::fs::write(&frames, all).unwrap();
        let out = std::process::Command::new(py)
            .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/peers/signing.py"))
            .args(["verify", frames.to_str().unwrap(), &hex(&KEY)])
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        eprintln!("pymavlink: {text}{}", String::from_utf8_lossy(&out.stderr));
        let doc: serde_json::Value = serde_json::from_str(text.trim()).unwrap();
        assert_eq!(doc["verified"], doc["frames"], "{doc}");
        assert!(doc["frames"].as_u64().unwrap() >= 20);
        assert_eq!(doc["wrong_key_verified"], 0, "{doc}");
    }
}

fn hex(key: &[u8]) -> String {
    key.iter().map(|b| format!("{b:02x}")).collect()
}

#[test]
fn the_service_link_refuses_and_counts_unsigned_foreign_and_wrongly_signed_telemetry() {
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    rt.block_on(async {
        let mut link = GcsLink::bind("127.0.0.1:0".parse().unwrap(), 1).await.unwrap();
        link.require_signing(KEY, 0);
        let to = link.local_addr().unwrap();
        let vehicle = UdpSocket::bind("127.0.0.1:0").unwrap();
        let hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA::default());
        let v = |sysid: u32, seq: u8| MavHeader { system_id: sysid, component_id: 1, sequence: seq };
        let signer = Signer::new(KEY, 0);
        vehicle.send_to(&signer.frame(v(1, 0), &hb), to).unwrap();
        vehicle.send_to(&to_frame(v(1, 1), &hb), to).unwrap();
        vehicle.send_to(&Signer::new([1; 32], 0).frame(v(1, 2), &hb), to).unwrap();
        vehicle.send_to(&signer.frame(v(9, 3), &hb), to).unwrap();
        vehicle.send_to(&signer.frame(v(1, 4), &hb), to).unwrap();
        // pymavlink signs one more with the same key: the link accepts it.
        let mut expected = 2;
        if let Some(py) = common::python() {
            let out = std::process::Command::new(py)
                .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/peers/signing.py"))
                .args(["send", &to.to_string(), &hex(&KEY)])
                .output()
                .unwrap();
            assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
            expected += 1;
        }
        tokio::time::sleep(Duration::from_millis(300)).await;
        let got = link.poll(1.0);
        let r = link.health.report(1.0).refused;
        eprintln!("accepted {}, refused {r:?}", got.len());
        assert_eq!(got.len(), expected, "the signed frames of sysid 1 only");
        assert_eq!((r.unsigned, r.bad_signature, r.foreign), (1, 1, 1), "{r:?}");
    });
}

#[test]
fn a_signed_team_flies_end_to_end() {
    let config = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/signed-site.toml");
    let base = (47000 + (std::process::id() % 500) as u16 * 2).to_string();
    let (mut serve, addr) = common::spawn_serve(&["--config", config, "--gcs-port-base", &base, "--duration", "12"]);
    std::thread::sleep(Duration::from_secs(8));
    let st: serde_json::Value = serde_json::from_str(&common::http_get(&addr, "/api/v1/status")).unwrap();
    let _ = serve.kill();
    let _ = serve.wait();
    eprintln!("team {} tracking {}", st["team"], st["tracking"]);
    assert_eq!(st["team"]["mode"], "flying", "{}", st["team"]);
    for v in st["vehicles"].as_array().unwrap() {
        assert_eq!(v["offboard"], true, "{v}");
        assert!(v["rate"].as_f64().unwrap() > 100.0, "{v}");
        let r = &v["refused"];
        assert_eq!((r["unsigned"].as_u64(), r["bad_signature"].as_u64()), (Some(0), Some(0)), "{v}");
    }
    assert!(st["tracking"]["x0"].as_f64().unwrap() < 0.1, "{}", st["tracking"]);
}
