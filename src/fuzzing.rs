//! Fuzz targets: what the service takes from outside (MAVLink datagrams, configuration files,
//! missions) fed arbitrary bytes. Each answers with a value or an error and never panics;
//! the checks that follow each input are the targets' invariants. Shared by the stable run in
//! the test command (`tests/fuzz.rs`: the kept corpora, then seeded mutations of them) and
//! by the coverage-guided cargo-fuzz targets in `fuzz/` (see `fuzz/README.md`). The API's
//! request bodies are fuzzed through the real router in `tests/fuzz.rs`.

use crate::config::Scenario;
use crate::link::codec::{decode, from_frame};
use crate::link::health::LinkHealth;
use crate::mission::Mission;
use crate::safety::Limits;
use crate::service::flight::{FlightManager, TeamCommand};
use crate::service::status::Status;

/// The system every stateful target flies (the paper's setpoint with two quadrotors).
const SCENARIO: &str = include_str!("../configs/scenarios/setpoint-2quad.toml");

fn flight_manager() -> FlightManager {
    let sc = Scenario::from_toml(SCENARIO).expect("the shipped scenario is valid");
    let core = crate::service::ControlCore::new(&sc).expect("the shipped scenario has a controller");
    let shape = sc.equilibrium.clone().expect("the shipped scenario has a formation");
    FlightManager::new(core, vec![1, 2], Default::default(), shape, Limits::unbounded(), false)
}

/// MAVLink datagrams into the flight manager, as `serve` takes them: frame → message →
/// domain type → sessions, clock sync, estimator; then a control tick and the status
/// document. The same datagram reaches an emulated vehicle as its UDP endpoint takes it: the
/// decoded message to its autopilot, and commands outside the dialect answered raw.
/// Invariants: the status always serialises, and every out-of-dialect command gets one
/// COMMAND_ACK whose CRC holds and which echoes its id.
pub struct MavlinkTarget {
    fm: FlightManager,
    health: Vec<LinkHealth>,
    vehicles: crate::emulator::Fleet,
    t: f64,
}

impl Default for MavlinkTarget {
    fn default() -> Self {
        let sc = Scenario::from_toml(SCENARIO).expect("the shipped scenario is valid");
        let vehicles = crate::emulator::Fleet::new(&sc.plant, sc.initial.clone(), 1, 2.0);
        Self { fm: flight_manager(), health: vec![LinkHealth::default(); 2], vehicles, t: 0.0 }
    }
}

impl MavlinkTarget {
    /// One datagram from vehicle `data[0] % 2`, the rest the bytes received.
    pub fn run(&mut self, data: &[u8]) {
        let Some((&who, bytes)) = data.split_first() else { return };
        let j = usize::from(who % 2);
        self.t += 0.01;
        if let Ok((header, msg)) = from_frame(bytes) {
            self.health[j].heard(self.t, header.sequence);
            if let Ok(telemetry) = decode(&msg) {
                self.fm.heard(j, self.t, &msg, &telemetry);
            }
            let _ = self.vehicles.receive(j, (header.system_id as u8, header.component_id), &msg);
        }
        for c in crate::link::raw_command::unknown_commands(bytes) {
            let header = mavlink::MavHeader { system_id: 1, component_id: 1, sequence: 0 };
            let result = mavlink::dialects::common::MavResult::MAV_RESULT_UNSUPPORTED;
            let f = crate::link::raw_command::ack_frame(
                header,
                c.command,
                result,
                c.from,
                crate::link::codec::to_frame,
                |_| {},
            );
            assert_eq!(u16::from_le_bytes([f[10], f[11]]), c.command, "the ACK echoes the command id");
            let len = usize::from(f[1]);
            let crc = mavlink::calculate_crc(&f[1..10 + len], 143);
            assert_eq!(crc.to_le_bytes(), [f[10 + len], f[11 + len]], "the ACK's CRC holds");
        }
        let reports: Vec<_> = self.health.iter().map(|h| h.report(self.t)).collect();
        let _ = self.fm.tick(self.t, &reports);
        let desired = self.fm.core().desired(self.t);
        let links: Vec<_> = reports.iter().enumerate().map(|(j, r)| (j as u8 + 1, *r)).collect();
        let status = Status::of(self.t, 0, &self.fm, &links, desired.as_ref());
        assert!(serde_json::to_string(&status).is_ok(), "the status document serialises");
    }
}

/// Text as a service file, a scenario file and a vehicles file. Invariant: each is a
/// value or an error whose message is not empty.
pub fn config(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Err(e) = crate::config::service::ServiceConfig::from_toml(text, std::path::Path::new("/nonexistent")) {
        assert!(!e.to_string().is_empty());
    }
    if let Err(e) = Scenario::from_toml(text) {
        assert!(!e.to_string().is_empty());
    }
    if let Err(e) = crate::config::vehicles::VehiclesFile::from_toml(text) {
        assert!(!e.to_string().is_empty());
    }
}

/// JSON as a mission, validated from where the team stands. Invariant: a parsed mission is
/// valid (with a finite duration) or refused naming its step and reason.
pub struct MissionTarget {
    fm: FlightManager,
}

impl Default for MissionTarget {
    fn default() -> Self {
        Self { fm: flight_manager() }
    }
}

impl MissionTarget {
    /// Hands `c` to the flight manager (what the API's control task does).
    pub fn command(&mut self, c: TeamCommand) -> Result<serde_json::Value, crate::service::flight::CommandError> {
        self.fm.command(0.0, c)
    }

    /// One document.
    pub fn run(&mut self, data: &[u8]) {
        let Ok(mission) = serde_json::from_slice::<Mission>(data) else { return };
        match self.fm.command(0.0, TeamCommand::Validate(mission)) {
            Ok(v) => {
                let d = v["assessment"]["duration"].as_f64();
                assert!(d.is_some_and(f64::is_finite), "a valid mission has a finite duration: {v}");
            }
            Err(e) => assert!(!e.to_string().is_empty()),
        }
    }
}
