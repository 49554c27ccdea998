//! The service's configuration file (what `skyhose serve` runs; `configs/default.toml` when
//! no arguments are given). Paths in it are relative to the file.
//!
//! ```toml
//! scenario = "scenarios/setpoint-2quad.toml"
//! [fleet]
//! emulate = true                  # run the emulated fleet in-process
//! # vehicles = "px4-fleet.example.toml"   # the real fleet's links instead
//! gcs_port_base = 14540           # PX4 SITL style links when no vehicles file
//! sysid_base = 1
//! profile = "px4"
//! [control]
//! rate = 100.0
//! realtime_priority = 50         # SCHED_FIFO for the control thread (the default; 0: off)
//! [api]
//! listen = "127.0.0.1:8080"
//! [logs]
//! tlog = "flight.tlog"            # all MAVLink traffic, readable by pymavlink
//! journal = "flight.jsonl"        # estimates, desired states, commands, events
//! ```

use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::ConfigError;
use crate::link::profile::Profile;

/// The control thread's SCHED_FIFO priority unless configured: asked for by default, as a
/// control loop's should be, and dropped with a warning where the service may not have it
/// (ros2_control's controller manager does the same at the same priority). Measured in
/// docs/performance.md: on the normal scheduler the API's own threads can hold the loop's
/// CPU for a period.
pub const DEFAULT_REALTIME_PRIORITY: u8 = 50;

/// The default cap on live-stream clients.
pub const DEFAULT_MAX_STREAMS: usize = 64;
/// The default stall after which a connection whose peer does not read is closed.
pub const DEFAULT_STALL: std::time::Duration = std::time::Duration::from_secs(10);

/// The limits on readers (`[api]` in the service file).
#[derive(Debug, Clone, PartialEq)]
pub struct ReadLimits {
    /// Live-stream clients at once.
    pub max_streams: usize,
    /// A connection whose writes make no progress for this long is closed.
    pub stall: std::time::Duration,
    /// Reads (status, stream, missions, ...) need the bearer token too.
    pub reads_need_token: bool,
}

impl Default for ReadLimits {
    fn default() -> Self {
        Self { max_streams: DEFAULT_MAX_STREAMS, stall: DEFAULT_STALL, reads_need_token: false }
    }
}

/// The file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ServiceFile {
    scenario: PathBuf,
    #[serde(default)]
    fleet: FleetSection,
    #[serde(default)]
    control: ControlSection,
    #[serde(default)]
    api: Option<ApiSection>,
    #[serde(default)]
    logs: LogsSection,
    #[serde(default)]
    safety: crate::safety::Limits,
    #[serde(default)]
    forward: Vec<ForwardSection>,
    #[serde(default)]
    rehearsal: RehearsalSection,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RehearsalSection {
    conditions: Option<PathBuf>,
    seeds: u64,
    require_go: bool,
}

impl Default for RehearsalSection {
    fn default() -> Self {
        let r = RehearsalSettings::default();
        Self { conditions: r.conditions, seeds: r.seeds, require_go: r.require_go }
    }
}

/// Rehearsals the API starts (`[rehearsal]` in the service file).
#[derive(Debug, Clone, PartialEq)]
pub struct RehearsalSettings {
    /// The conditions file flights draw from (None: the scenario's own conditions).
    pub conditions: Option<PathBuf>,
    /// Flights of a rehearsal unless the request says (1..=[`MAX_API_SEEDS`]).
    pub seeds: u64,
    /// Refuse to start a mission whose latest rehearsal is no-go, or that has none.
    pub require_go: bool,
}

/// The most flights one rehearsal over the API may fly.
pub const MAX_API_SEEDS: u64 = 1024;

impl Default for RehearsalSettings {
    fn default() -> Self {
        Self { conditions: None, seeds: 32, require_go: false }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ForwardSection {
    url: String,
    #[serde(default)]
    allow_commands: bool,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct LogsSection {
    tlog: Option<PathBuf>,
    journal: Option<PathBuf>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct FleetSection {
    emulate: bool,
    vehicles: Option<PathBuf>,
    gcs_port_base: u16,
    sysid_base: u8,
    profile: Profile,
    start: FleetStart,
    /// MAVLink 2 signing key, 64 hexadecimal digits.
    signing_key: Option<String>,
    /// Parameters the emulated vehicles start with, over their profile's defaults.
    params: std::collections::BTreeMap<String, f64>,
    /// The emulated vehicles' onboard loops: "geometric" (default) or "native" (the
    /// profile's own PX4 or ArduPilot attitude and rate loops).
    loops: crate::emulator::onboard::Loops,
    /// Each emulated vehicle's autopilot, parameters and airframe (`[[fleet.vehicle]]`, in
    /// the scenario's order; vehicles beyond the list as `profile` and `params` say).
    vehicle: Vec<crate::emulator::vehicle_spec::VehicleSpec>,
}

/// Where the emulated fleet starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FleetStart {
    /// Flying, the hose hanging in the scenario's initial state, the vehicles holding.
    #[default]
    Air,
    /// On the ground, disarmed, the hose lying under them.
    Ground,
}

impl Default for FleetSection {
    fn default() -> Self {
        Self {
            emulate: false,
            vehicles: None,
            gcs_port_base: 14540,
            sysid_base: 1,
            profile: Profile::Px4,
            start: FleetStart::Air,
            signing_key: None,
            params: Default::default(),
            loops: Default::default(),
            vehicle: Vec::new(),
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct ControlSection {
    rate: f64,
    engage: bool,
    settle_first: bool,
    realtime_priority: u8,
    identify: bool,
    identify_bounds: crate::safety::loop_bounds::LoopBounds,
}

impl Default for ControlSection {
    fn default() -> Self {
        Self {
            rate: 100.0,
            engage: false,
            settle_first: false,
            realtime_priority: DEFAULT_REALTIME_PRIORITY,
            identify: false,
            identify_bounds: Default::default(),
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ApiSection {
    listen: SocketAddr,
    #[serde(default)]
    token: Option<String>,
    /// Live-stream clients at once.
    #[serde(default)]
    max_streams: Option<usize>,
    /// A connection whose peer stops reading is closed after this \[s\].
    #[serde(default)]
    stall_seconds: Option<f64>,
    /// Reads need the token too (default: when `listen` is not a loopback address).
    #[serde(default)]
    reads_need_token: Option<bool>,
}

/// What `serve` runs, resolved (paths absolute or relative to the working directory).
#[derive(Debug, Clone, PartialEq)]
pub struct ServiceConfig {
    /// The scenario file.
    pub scenario: PathBuf,
    /// Run the emulated fleet in-process.
    pub emulate: bool,
    /// A vehicles file, else PX4 SITL style links.
    pub vehicles: Option<PathBuf>,
    /// Vehicle j on 127.0.0.1:(this + j) without a vehicles file.
    pub gcs_port_base: u16,
    /// Vehicle j has sysid (this + j) without a vehicles file.
    pub sysid_base: u8,
    /// The vehicles' autopilot.
    pub profile: Profile,
    /// Control rate \[Hz\].
    pub rate: f64,
    /// The control thread's real-time priority (`[control] realtime_priority`, default
    /// [`DEFAULT_REALTIME_PRIORITY`]): 0, the normal time-sharing scheduler; 1..=99,
    /// SCHED_FIFO at that priority (needs CAP_SYS_NICE or root; without it the service warns
    /// and runs on at normal priority).
    pub realtime_priority: u8,
    /// Where the API listens (None: no API).
    pub api: Option<SocketAddr>,
    /// Stop after this many seconds (None: until Ctrl-C).
    pub duration: Option<f64>,
    /// Where to write the `.tlog` of all MAVLink traffic (None: none).
    pub tlog: Option<PathBuf>,
    /// Where to write the structured journal, JSON lines (None: none).
    pub journal: Option<PathBuf>,
    /// Where the emulated fleet starts.
    pub start: FleetStart,
    /// Take the team on the LQR at start (vehicles already flying), holding the formation.
    pub engage: bool,
    /// An engaged start first holds on the vehicles' own hold until the estimate has
    /// settled, then the LQR takes the team where it is (`[control] settle_first`, default
    /// false: the LQR flies from the first tick, through the scenario's perturbation).
    pub settle_first: bool,
    /// Identify each vehicle's attitude loop before the first mission and design the
    /// cascade on it (`[control] identify`, default false: the fixed 0.08 s lag).
    pub identify: bool,
    /// What an identified vehicle and the cascade designed on it must keep to be flown
    /// (`[control.identify_bounds]`: max_lag, max_gain_error, max_misfit, min_delay_margin,
    /// min_gain_margin).
    pub identify_bounds: crate::safety::loop_bounds::LoopBounds,
    /// The bearer token commands need (None: one is generated at start and printed).
    pub token: Option<String>,
    /// The safety limits.
    pub limits: crate::safety::Limits,
    /// MAVLink 2 signing between the service and every vehicle (`[fleet] signing_key`):
    /// outgoing frames signed, unsigned or badly signed telemetry ignored and counted (the
    /// emulated fleet signs and checks with the same key).
    pub signing_key: Option<[u8; 32]>,
    /// Parameters the emulated vehicles start with (`[fleet.params]`), over their profile's
    /// defaults.
    pub emulated_params: std::collections::BTreeMap<String, f64>,
    /// The emulated vehicles' onboard loops (`[fleet] loops`).
    pub emulated_loops: crate::emulator::onboard::Loops,
    /// Each emulated vehicle's autopilot, parameters and airframe (`[[fleet.vehicle]]`:
    /// kind, params, mass, inertia, arm_length, max_thrust, thrust_curve), a mixed team
    /// where they differ.
    pub emulated_vehicles: Vec<crate::emulator::vehicle_spec::VehicleSpec>,
    /// The limits on the API's readers (`[api] max_streams`, `stall_seconds`,
    /// `reads_need_token`: by default, reads need the token when the API listens beyond
    /// loopback).
    pub read_limits: ReadLimits,
    /// Observers' endpoints (`[[forward]] url = "udp:127.0.0.1:14550"`, `allow_commands`).
    pub forward: Vec<crate::link::forward::ForwardSpec>,
    /// Rehearsals over the API (`[rehearsal] conditions`, `seeds`, `require_go`).
    pub rehearsal: RehearsalSettings,
}

/// The configuration `skyhose serve` runs without arguments.
pub const DEFAULT_PATH: &str = "configs/default.toml";

impl ServiceConfig {
    /// Flags only: `scenario`, no emulator, no API, PX4 SITL links, 100 Hz.
    pub fn for_scenario(scenario: PathBuf) -> Self {
        let f = FleetSection::default();
        Self {
            scenario,
            emulate: f.emulate,
            vehicles: None,
            gcs_port_base: f.gcs_port_base,
            sysid_base: f.sysid_base,
            profile: f.profile,
            rate: ControlSection::default().rate,
            realtime_priority: DEFAULT_REALTIME_PRIORITY,
            api: None,
            duration: None,
            tlog: None,
            journal: None,
            start: FleetStart::Air,
            engage: true,
            settle_first: false,
            identify: false,
            identify_bounds: Default::default(),
            token: None,
            signing_key: None,
            emulated_params: Default::default(),
            emulated_loops: Default::default(),
            emulated_vehicles: Vec::new(),
            forward: Vec::new(),
            read_limits: Default::default(),
            rehearsal: RehearsalSettings::default(),
            // No site known: no geofence or ground to speak of.
            limits: crate::safety::Limits::unbounded(),
        }
    }

    /// Reads a service file; its paths are taken relative to its directory.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|error| ConfigError::Io { path: path.to_owned(), error })?;
        let dir = path.parent().unwrap_or(Path::new(""));
        Self::from_toml(&text, dir)
    }

    /// Parses service TOML whose relative paths start at `dir`.
    pub fn from_toml(text: &str, dir: &Path) -> Result<Self, ConfigError> {
        let f: ServiceFile = toml::from_str(text)?;
        let signing_key = match &f.fleet.signing_key {
            Some(hex) => Some(crate::link::signing::parse_key(hex).map_err(|reason| ConfigError::Invalid {
                field: "fleet.signing_key".into(),
                value: "(hidden)".into(),
                reason,
            })?),
            None => None,
        };
        let mut forward = Vec::new();
        for (k, f) in f.forward.iter().enumerate() {
            let endpoint = f.url.parse().map_err(|reason| ConfigError::Invalid {
                field: format!("forward[{k}].url"),
                value: f.url.clone(),
                reason,
            })?;
            forward.push(crate::link::forward::ForwardSpec { endpoint, allow_commands: f.allow_commands });
        }
        let mut read_limits = ReadLimits::default();
        if let Some(a) = &f.api {
            read_limits.max_streams = a.max_streams.unwrap_or(read_limits.max_streams);
            if let Some(s) = a.stall_seconds {
                if !(s.is_finite() && (0.5..=3600.0).contains(&s)) {
                    return Err(ConfigError::Invalid {
                        field: "api.stall_seconds".into(),
                        value: s.to_string(),
                        reason: "must be within 0.5..=3600 s".into(),
                    });
                }
                read_limits.stall = std::time::Duration::from_secs_f64(s);
            }
            read_limits.reads_need_token = a.reads_need_token.unwrap_or(!a.listen.ip().is_loopback());
        }
        if read_limits.max_streams == 0 || read_limits.max_streams > 100_000 {
            return Err(ConfigError::Invalid {
                field: "api.max_streams".into(),
                value: read_limits.max_streams.to_string(),
                reason: "must be within 1..=100000".into(),
            });
        }
        if !(1..=MAX_API_SEEDS).contains(&f.rehearsal.seeds) {
            return Err(ConfigError::Invalid {
                field: "rehearsal.seeds".into(),
                value: f.rehearsal.seeds.to_string(),
                reason: format!("must be within 1..={MAX_API_SEEDS}"),
            });
        }
        let rehearsal = RehearsalSettings {
            conditions: f.rehearsal.conditions.as_ref().map(|c| dir.join(c)),
            seeds: f.rehearsal.seeds,
            require_go: f.rehearsal.require_go,
        };
        let c = Self {
            rehearsal,
            read_limits,
            forward,
            signing_key,
            emulated_params: f.fleet.params.clone(),
            emulated_loops: f.fleet.loops,
            emulated_vehicles: f.fleet.vehicle.clone(),
            scenario: dir.join(&f.scenario),
            emulate: f.fleet.emulate,
            vehicles: f.fleet.vehicles.map(|v| dir.join(v)),
            gcs_port_base: f.fleet.gcs_port_base,
            sysid_base: f.fleet.sysid_base,
            profile: f.fleet.profile,
            rate: f.control.rate,
            realtime_priority: f.control.realtime_priority,
            api: f.api.as_ref().map(|a| a.listen),
            token: f.api.and_then(|a| a.token),
            start: f.fleet.start,
            engage: f.control.engage,
            settle_first: f.control.settle_first,
            identify: f.control.identify,
            identify_bounds: f.control.identify_bounds,
            limits: f.safety,
            duration: None,
            tlog: f.logs.tlog.map(|t| dir.join(t)),
            journal: f.logs.journal.map(|t| dir.join(t)),
        };
        c.validate()?;
        Ok(c)
    }

    /// The checks a file and the flags over it must pass.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let invalid = |field: &str, value: String, reason: &str| ConfigError::Invalid {
            field: field.into(),
            value,
            reason: reason.into(),
        };
        if !(self.rate.is_finite() && (1.0..=1000.0).contains(&self.rate)) {
            return Err(invalid("control.rate", self.rate.to_string(), "must be within 1..=1000 Hz"));
        }
        if self.realtime_priority > 99 {
            return Err(invalid(
                "control.realtime_priority",
                self.realtime_priority.to_string(),
                "must be 0 (normal scheduling) or a SCHED_FIFO priority within 1..=99",
            ));
        }
        if let Some(d) = self.duration {
            if !(d.is_finite() && d > 0.0) {
                return Err(invalid("duration", d.to_string(), "must be finite and > 0"));
            }
        }
        if let Err((field, value, reason)) = self.limits.check() {
            return Err(invalid(&field, value, reason));
        }
        if let Err((field, value, reason)) = self.identify_bounds.check() {
            return Err(invalid(&field, value, reason));
        }
        if let Some(t) = &self.token {
            if t.len() < 16 || !t.chars().all(|c| c.is_ascii_graphic()) {
                return Err(invalid("api.token", "(hidden)".into(), "must be at least 16 printable ASCII characters"));
            }
        }
        for (j, v) in self.emulated_vehicles.iter().enumerate() {
            if let Err((field, value, reason)) = v.check(&format!("fleet.vehicle[{j}]")) {
                return Err(invalid(&field, value, &reason));
            }
        }
        let known = crate::emulator::params::ParamTable::defaults(self.profile, 1);
        for (name, value) in &self.emulated_params {
            if known.get(name).is_none() {
                let reason = format!("not a parameter of the emulated {:?} vehicles", self.profile);
                return Err(invalid(&format!("fleet.params.{name}"), value.to_string(), &reason));
            }
            if !value.is_finite() {
                return Err(invalid(&format!("fleet.params.{name}"), value.to_string(), "must be finite"));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_default_parses_and_bad_fields_are_named() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs");
        let c = ServiceConfig::load(&dir.join("default.toml")).unwrap();
        assert!(c.emulate && c.scenario.ends_with("scenarios/setpoint-2quad.toml") && c.scenario.exists());
        assert_eq!((c.api, c.rate), (Some("127.0.0.1:8080".parse().unwrap()), 100.0));
        let e = ServiceConfig::from_toml("scenario = \"s.toml\"\n[control]\nrate = 0.0\n", &dir).unwrap_err();
        assert!(e.to_string().contains("control.rate = 0"), "{e}");
        let ap = "scenario = \"s.toml\"\n[fleet]\nemulate = true\nprofile = \"ardupilot\"\n";
        let ok = ServiceConfig::from_toml(&format!("{ap}[fleet.params]\nGUID_OPTIONS = 8\n"), &dir).unwrap();
        assert_eq!(ok.emulated_params.get("GUID_OPTIONS"), Some(&8.0));
        assert_eq!(ok.emulated_loops, crate::emulator::onboard::Loops::Geometric);
        let native =
            ServiceConfig::from_toml(&format!("{ap}loops = \"native\"\n[control]\nidentify = true\n"), &dir).unwrap();
        assert!(native.emulated_loops == crate::emulator::onboard::Loops::Native && native.identify);
        assert_eq!(native.identify_bounds, crate::safety::loop_bounds::LoopBounds::default());
        let floor = "scenario = \"s.toml\"\n[control]\nidentify = true\n[control.identify_bounds]\n";
        let c = ServiceConfig::from_toml(&format!("{floor}min_delay_margin = 0.2\n"), &dir).unwrap();
        assert_eq!((c.identify_bounds.min_delay_margin, c.identify_bounds.max_lag), (0.2, 0.4), "the rest default");
        let e = ServiceConfig::from_toml(&format!("{floor}min_gain_margin = -1.0\n"), &dir).unwrap_err();
        assert!(e.to_string().contains("control.identify_bounds.min_gain_margin = -1"), "{e}");
        assert!(ServiceConfig::from_toml(&format!("{floor}min_phase = 30.0\n"), &dir).is_err(), "unknown bound");
        let e = ServiceConfig::from_toml(&format!("{ap}loops = \"px5\"\n"), &dir).unwrap_err();
        assert!(e.to_string().contains("px5"), "{e}");
        let e = ServiceConfig::from_toml(&format!("{ap}[fleet.params]\nCOM_OF_LOSS_T = 1\n"), &dir).unwrap_err();
        assert!(
            e.to_string().contains("fleet.params.COM_OF_LOSS_T = 1: not a parameter of the emulated ArduPilot"),
            "{e}"
        );
        let team = "scenario = \"s.toml\"\n[fleet]\nemulate = true\n[[fleet.vehicle]]\nkind = \"px4\"\n[[fleet.vehicle]]\nkind = \"ardupilot\"\n";
        let c = ServiceConfig::from_toml(&format!("{team}mass = 1.5\n"), &dir).unwrap();
        assert_eq!(c.emulated_vehicles.len(), 2);
        assert_eq!((c.emulated_vehicles[1].mass, c.emulated_vehicles[0].arm_length), (Some(1.5), 0.225));
        let e = ServiceConfig::from_toml(&format!("{team}mass = -1.0\n"), &dir).unwrap_err();
        assert!(e.to_string().contains("fleet.vehicle[1].mass = -1: must be within"), "{e}");
        let e = ServiceConfig::from_toml(&format!("{team}params = {{ MC_ROLL_P = 6.5 }}\n"), &dir).unwrap_err();
        assert!(e.to_string().contains("fleet.vehicle[1].params.MC_ROLL_P = 6.5: not a parameter of ArduPilot"), "{e}");
        assert!(ServiceConfig::from_toml(&format!("{team}weight = 1.5\n"), &dir).is_err(), "unknown key");
        let e = ServiceConfig::from_toml("scenario = \"s.toml\"\n[api]\nlisten = \"everywhere\"\n", &dir);
        assert!(e.unwrap_err().to_string().contains("listen"));
        let e = ServiceConfig::from_toml("scenario = \"s.toml\"\n[fleet]\nemulat = true\n", &dir);
        assert!(e.unwrap_err().to_string().contains("emulat"));
        // Rehearsals over the API: the conditions file relative to the service file.
        assert_eq!(c.rehearsal, RehearsalSettings::default());
        let r = "scenario = \"s.toml\"\n[rehearsal]\nconditions = \"conditions/field-day.toml\"\nseeds = 64\nrequire_go = true\n";
        let r = ServiceConfig::from_toml(r, &dir).unwrap().rehearsal;
        assert!(r.require_go && r.seeds == 64 && r.conditions == Some(dir.join("conditions/field-day.toml")));
        let e = ServiceConfig::from_toml("scenario = \"s.toml\"\n[rehearsal]\nseeds = 0\n", &dir).unwrap_err();
        assert!(e.to_string().contains("rehearsal.seeds = 0"), "{e}");
        assert_eq!(c.realtime_priority, 50, "SCHED_FIFO 50 unless told otherwise");
        let rt = ServiceConfig::from_toml("scenario = \"s.toml\"\n[control]\nrealtime_priority = 40\n", &dir);
        assert_eq!(rt.unwrap().realtime_priority, 40);
        let off =
            ServiceConfig::from_toml("scenario = \"s.toml\"\n[control]\nrate = 50.0\nrealtime_priority = 0\n", &dir);
        assert_eq!(off.unwrap().realtime_priority, 0, "0 turns it off");
        let rate_only = ServiceConfig::from_toml("scenario = \"s.toml\"\n[control]\nrate = 50.0\n", &dir);
        assert_eq!(rate_only.unwrap().realtime_priority, 50, "a [control] table without it keeps the default");
        let e = ServiceConfig::from_toml("scenario = \"s.toml\"\n[control]\nrealtime_priority = 120\n", &dir);
        let e = e.unwrap_err().to_string();
        assert!(e.contains("control.realtime_priority = 120") && e.contains("1..=99"), "{e}");
    }

    #[test]
    fn reads_need_the_token_beyond_loopback_unless_told_otherwise() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs");
        let read = |api: &str| ServiceConfig::from_toml(&format!("scenario = \"s.toml\"\n[api]\n{api}\n"), &dir);
        assert!(!read("listen = \"127.0.0.1:8080\"").unwrap().read_limits.reads_need_token);
        assert!(read("listen = \"0.0.0.0:8080\"").unwrap().read_limits.reads_need_token);
        assert!(!read("listen = \"0.0.0.0:8080\"\nreads_need_token = false").unwrap().read_limits.reads_need_token);
        let l = read("listen = \"127.0.0.1:8080\"\nmax_streams = 8\nstall_seconds = 2").unwrap().read_limits;
        assert_eq!((l.max_streams, l.stall), (8, std::time::Duration::from_secs(2)));
        let e = read("listen = \"127.0.0.1:8080\"\nmax_streams = 0").unwrap_err().to_string();
        assert!(e.contains("api.max_streams = 0"), "{e}");
    }

    #[test]
    fn forwarding_endpoints_are_read_and_bad_ones_named() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs");
        let text = "scenario = \"s.toml\"\n[[forward]]\nurl = \"udp:127.0.0.1:14550\"\n[[forward]]\nurl = \"tcpin:127.0.0.1:5760\"\nallow_commands = true\n";
        let c = ServiceConfig::from_toml(text, &dir).unwrap();
        assert_eq!(c.forward.len(), 2);
        assert!(!c.forward[0].allow_commands && c.forward[1].allow_commands);
        let e = ServiceConfig::from_toml("scenario = \"s.toml\"\n[[forward]]\nurl = \"serial:/dev/x\"\n", &dir);
        let e = e.unwrap_err().to_string();
        assert!(e.contains("forward[0].url = serial:/dev/x") && e.contains("not udp or tcpin"), "{e}");
    }

    #[test]
    fn a_signing_key_is_read_and_a_bad_one_is_named() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
        let c = ServiceConfig::load(&dir.join("signed-site.toml")).unwrap();
        assert_eq!(c.signing_key.as_ref(), Some(b"skyhose-test-signing-key-32bytes"));
        let text = "scenario = \"x.toml\"\n[fleet]\nsigning_key = \"00ff\"\n";
        let e = ServiceConfig::from_toml(text, &dir).unwrap_err().to_string();
        assert!(e.contains("fleet.signing_key") && e.contains("4 characters") && !e.contains("00ff"), "{e}");
    }
}
