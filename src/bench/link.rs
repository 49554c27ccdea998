//! Telemetry-in to setpoint-out latency of the service's per-tick work (issue 6's benchmark):
//! three emulated vehicles on setpoint-3quad (n = 10), a 100 Hz control tick that takes the
//! frames received since the last tick, parses and decodes them, feeds the hose filter, asks
//! it for the estimate, runs the cascaded LQR and encodes one SET_ATTITUDE_TARGET per vehicle.
//!
//! What is timed is that path only; the emulated plant runs between ticks, untimed. The
//! sockets are not in it (the async edge is not built yet): a UDP send/recv on loopback adds
//! tens of microseconds per frame.

use std::time::{Duration, Instant};

use mavlink::MavHeader;
use mavlink::dialects::common::{COMMAND_LONG_DATA, MavCmd, MavMessage};
use nalgebra::Vector3;

use crate::config::Scenario;
use crate::control::cascade::ThrustVectorLqr;
use crate::emulator::Fleet;
use crate::estimate::{EkfConfig, HoseFilter};
use crate::link::codec::{AttitudeSetpoint, Telemetry, attitude_target, decode, from_frame, measurements, to_frame};
use crate::model::Inputs;

/// The scenario the benchmark flies (embedded, so the benchmark reads no file).
const SCENARIO: &str = include_str!("../../configs/scenarios/setpoint-3quad.toml");
/// Plant step of the emulator \[s\].
const PLANT_DT: f64 = 1e-3;
/// Plant steps per control tick (100 Hz).
const TICK: usize = 10;

/// Latency figures of the per-tick path.
#[derive(Debug, Clone)]
pub struct LatencyFigures {
    /// Ticks measured.
    pub ticks: usize,
    /// Frames handled per tick (mean).
    pub frames_per_tick: f64,
    /// Median tick.
    pub p50: Duration,
    /// 99th percentile tick.
    pub p99: Duration,
    /// Slowest tick.
    pub max: Duration,
    /// Position error of x0 at the end \[m\] (a sanity check that the loop was flying).
    pub final_x0_error: f64,
}

/// Why the benchmark could not run.
#[derive(Debug, thiserror::Error)]
pub enum LatencyError {
    /// The embedded scenario did not load.
    #[error("scenario: {0}")]
    Scenario(String),
    /// The cascaded LQR could not be designed.
    #[error("cascade design failed: {0:?}")]
    Design(crate::control::RiccatiStatus),
    /// The trajectory ran out or was singular.
    #[error("no desired state at t = {0} s")]
    Desired(f64),
}

fn mode_offboard(target: u8) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        command: MavCmd::MAV_CMD_DO_SET_MODE,
        param1: 1.0,
        param2: 6.0,
        target_system: target,
        ..Default::default()
    })
}

fn stamp(t: &Telemetry) -> Option<f64> {
    match t {
        Telemetry::Attitude { t, .. } | Telemetry::LocalPosition { t, .. } | Telemetry::Imu { t, .. } => Some(*t),
        _ => None,
    }
}

/// Flies `seconds` of setpoint-3quad closed on the estimate and measures every tick.
pub fn service_latency(seconds: f64) -> Result<LatencyFigures, LatencyError> {
    let sc = Scenario::from_toml(SCENARIO).map_err(|e| LatencyError::Scenario(e.to_string()))?;
    let p = &sc.system;
    let traj = sc.trajectory.clone().ok_or_else(|| LatencyError::Scenario("no trajectory".into()))?;
    let mut ctrl = ThrustVectorLqr::new(p, &traj, &ThrustVectorLqr::paper_weights(p), 5.0, 0.01, 25.0)
        .map_err(LatencyError::Design)?;
    let mut fleet = Fleet::new(p, sc.initial.clone(), 1, 2.5);
    let nominal = traj.sample(p, 0.0).map_err(|_| LatencyError::Desired(0.0))?;
    let mut filter = HoseFilter::new(p, EkfConfig::default(), 0.0, nominal.state());
    let max_thrust: Vec<f64> = p.quads().iter().map(|q| 2.5 * q.mass * p.g()).collect();
    let gcs = MavHeader { system_id: 255, component_id: 190, sequence: 0 };
    let steps = (seconds / PLANT_DT).round() as usize;
    let mut inbox: Vec<(usize, Vec<u8>)> = Vec::new();
    let mut ticks = Vec::with_capacity(steps / TICK);
    let mut frames = 0usize;
    let mut inputs = Inputs::zeros(p.n_q());
    for k in 0..steps {
        let t = k as f64 * PLANT_DT;
        for (j, msg) in fleet.telemetry() {
            let header = MavHeader { system_id: 1 + j as u32, component_id: 1, sequence: 0 };
            inbox.push((j, to_frame(header, &msg)));
        }
        if k % TICK == 0 {
            let start = Instant::now();
            frames += inbox.len();
            for (j, bytes) in inbox.drain(..) {
                let Ok((_, msg)) = from_frame(&bytes) else { continue };
                let Ok(telemetry) = decode(&msg) else { continue };
                let Some(ts) = stamp(&telemetry) else { continue };
                for m in measurements(&telemetry, j, ts) {
                    let _ = filter.push(m);
                }
            }
            let x = filter.estimate(t).clone();
            let cmds = ctrl.commands(t, &x).ok_or(LatencyError::Desired(t))?;
            let mut out = Vec::with_capacity(cmds.len());
            for (j, c) in cmds.iter().enumerate() {
                let sp = AttitudeSetpoint { R: c.R, Omega: None, thrust: c.f / max_thrust[j] };
                out.push(to_frame(gcs, &attitude_target(&sp, 1 + j as u8, (t * 1e3) as u32)));
                // The estimator's input model: thrust along the vehicle's axis, moments
                // unknown (tracked onboard) and taken as zero.
                inputs.f[j] = c.f;
                inputs.M[j] = Vector3::zeros();
            }
            filter.set_inputs(t, &inputs);
            ticks.push(start.elapsed());
            for (j, bytes) in out.iter().enumerate() {
                if let Ok((_, msg)) = from_frame(bytes) {
                    fleet.receive(j, (255, 190), &msg);
                }
            }
        }
        if k == 1100 {
            for j in 0..p.n_q() {
                fleet.receive(j, (255, 190), &mode_offboard(1 + j as u8));
            }
        }
        fleet.step(PLANT_DT);
    }
    let d = traj.sample(p, fleet.time()).map_err(|_| LatencyError::Desired(fleet.time()))?;
    let final_x0_error = (fleet.state().x0 - d.x[0]).norm();
    let n = ticks.len();
    let mut sorted = ticks;
    sorted.sort();
    let pick = |q: f64| sorted[((n as f64 * q) as usize).min(n - 1)];
    Ok(LatencyFigures {
        ticks: n,
        frames_per_tick: frames as f64 / n as f64,
        p50: pick(0.5),
        p99: pick(0.99),
        max: sorted[n - 1],
        final_x0_error,
    })
}
