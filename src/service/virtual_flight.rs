//! The service flown against the emulated fleet in virtual time: the same MAVLink frames,
//! codec, control core and offboard handshake as `serve`, with the sockets replaced by
//! in-memory queues and the wall clock by the plant's. Deterministic and faster than real
//! time, so tests can judge the closed loop over many seconds and seeds, and the latency
//! benchmark can time the per-tick path alone.

use std::time::{Duration, Instant};

use mavlink::MavHeader;

use super::core::{ControlCore, CoreError};
use super::session::Session;
use crate::config::Scenario;
use crate::emulator::Fleet;
use crate::estimate::AttitudeServo;
use crate::estimate::telemetry::TelemetryConfig;
use crate::link::codec::{decode, from_frame, to_frame};
use crate::link::gcs::{GCS_COMPID, GCS_SYSID};
use crate::link::profile::Profile;

/// How to fly.
#[derive(Debug, Clone)]
pub struct VirtualConfig {
    /// Flight time \[s\].
    pub seconds: f64,
    /// Plant step \[s\].
    pub plant_dt: f64,
    /// Plant steps per control tick (10 at 1 ms: 100 Hz).
    pub tick_every: usize,
    /// System id of vehicle 0.
    pub first_sysid: u8,
    /// Sensor noise, latency and loss of the emulated telemetry (none: perfect and instant).
    pub sensors: Option<TelemetryConfig>,
    /// The vehicles' attitude loop, when tuned otherwise than the service assumes.
    pub vehicle_attitude: Option<AttitudeServo>,
}

impl Default for VirtualConfig {
    fn default() -> Self {
        Self { seconds: 10.0, plant_dt: 1e-3, tick_every: 10, first_sysid: 1, sensors: None, vehicle_attitude: None }
    }
}

/// The end of a flight.
pub struct VirtualFlight {
    /// The fleet (its true state).
    pub fleet: Fleet,
    /// The service's core (its estimate).
    pub core: ControlCore,
    /// Cost of each control tick: decode the frames received since the last tick, run the
    /// core, encode the setpoints.
    pub tick_costs: Vec<Duration>,
    /// Frames handled.
    pub frames: usize,
    /// Ticks whose commands were withheld (not finite).
    pub withheld: usize,
    /// Per vehicle: the time its heartbeat first showed OFFBOARD.
    pub offboard_at: Vec<Option<f64>>,
}

/// Flies the scenario from its initial state: the vehicles start in their own position
/// hold, the service streams setpoints and asks for OFFBOARD as `serve` does. `observe` sees
/// every control tick after it ran.
pub fn fly_virtual(
    sc: &Scenario,
    cfg: &VirtualConfig,
    mut observe: impl FnMut(f64, &Fleet, &ControlCore),
) -> Result<VirtualFlight, CoreError> {
    let p = &sc.system;
    let n_q = p.n_q();
    let mut core = ControlCore::new(sc)?;
    let mut fleet = Fleet::new(p, sc.initial.clone(), cfg.first_sysid, crate::control::DEFAULT_THRUST_FACTOR);
    if let Some(s) = &cfg.sensors {
        fleet.set_sensors(s.clone());
    }
    if let Some(servo) = cfg.vehicle_attitude {
        fleet.set_attitude_servo(servo);
    }
    let gcs = MavHeader { system_id: u32::from(GCS_SYSID), component_id: GCS_COMPID, sequence: 0 };
    // Vehicle j's frames: sysid first_sysid + j, component 1 (the autopilot).
    let vehicle =
        |j: usize| MavHeader { system_id: u32::from(cfg.first_sysid) + j as u32, component_id: 1, sequence: 0 };
    let mut sessions: Vec<Session> =
        (0..n_q).map(|j| Session::new(Profile::Px4, cfg.first_sysid.wrapping_add(j as u8), true)).collect();
    let mut first_offboard = vec![None; n_q];
    let steps = (cfg.seconds / cfg.plant_dt).round() as usize;
    let mut inbox: Vec<(usize, Vec<u8>)> = Vec::new();
    let sysids: Vec<u8> = (0..n_q).map(|j| cfg.first_sysid.wrapping_add(j as u8)).collect();
    let mut tick_costs = Vec::with_capacity(steps / cfg.tick_every.max(1));
    let (mut frames_handled, mut withheld) = (0, 0);
    for k in 0..steps {
        let t = k as f64 * cfg.plant_dt;
        for (j, msg) in fleet.telemetry() {
            inbox.push((j, to_frame(vehicle(j), &msg)));
        }
        if k % cfg.tick_every.max(1) != 0 {
            fleet.step(cfg.plant_dt);
            continue;
        }
        let start = Instant::now();
        frames_handled += inbox.len();
        for (j, bytes) in inbox.drain(..) {
            let Ok((_, msg)) = from_frame(&bytes) else { continue };
            let Ok(telemetry) = decode(&msg) else { continue };
            sessions[j].heard(t, &msg, &telemetry);
            first_offboard[j] = first_offboard[j].or(sessions[j].offboard_at());
            core.ingest(j, &telemetry, t);
        }
        let setpoints = match core.tick(t, &sysids) {
            Ok(s) => Some(s.iter().map(|m| to_frame(gcs, m)).collect::<Vec<_>>()),
            Err(CoreError::NonFinite(_)) => None,
            Err(e) => return Err(e),
        };
        tick_costs.push(start.elapsed());
        for (j, req) in core.timesync_requests(t, &sysids) {
            if let Ok((_, msg)) = from_frame(&to_frame(gcs, &req)) {
                fleet.receive(j, (GCS_SYSID, GCS_COMPID), &msg);
            }
        }
        for (j, session) in sessions.iter_mut().enumerate() {
            match &setpoints {
                Some(frames) => {
                    if let Ok((_, msg)) = from_frame(&frames[j]) {
                        fleet.receive(j, (GCS_SYSID, GCS_COMPID), &msg);
                    }
                    session.streaming(t);
                }
                None => session.stopped_streaming(),
            }
            for msg in session.outgoing(t) {
                for reply in fleet.receive(j, (GCS_SYSID, GCS_COMPID), &msg) {
                    inbox.push((j, to_frame(vehicle(j), &reply)));
                }
            }
        }
        if setpoints.is_none() {
            withheld += 1;
        }
        observe(t, &fleet, &core);
        fleet.step(cfg.plant_dt);
    }
    Ok(VirtualFlight { fleet, core, tick_costs, frames: frames_handled, withheld, offboard_at: first_offboard })
}
