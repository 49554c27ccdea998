//! Telemetry-in to setpoint-out latency of the service's per-tick work (issue 6's benchmark):
//! three emulated vehicles on setpoint-3quad (n = 10), a 100 Hz control tick that takes the
//! frames received since the last tick, parses and decodes them, and runs the service's
//! [`ControlCore`] (hose filter → cascaded LQR → one SET_ATTITUDE_TARGET per vehicle), then
//! encodes the setpoints.
//!
//! What is timed is that path only; the emulated plant runs between ticks, untimed. The
//! sockets are not in it (`serve` adds a loopback send/recv per frame).

use std::time::{Duration, Instant};

use mavlink::MavHeader;

use crate::config::Scenario;
use crate::emulator::Fleet;
use crate::link::codec::{decode, from_frame, to_frame};
use crate::service::{ControlCore, CoreError};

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
    /// The control core failed.
    #[error(transparent)]
    Core(#[from] CoreError),
    /// The trajectory ran out or was singular.
    #[error("no desired state at t = {0} s")]
    Desired(f64),
}

/// Flies `seconds` of setpoint-3quad closed on the estimate and measures every tick.
pub fn service_latency(seconds: f64) -> Result<LatencyFigures, LatencyError> {
    let sc = Scenario::from_toml(SCENARIO).map_err(|e| LatencyError::Scenario(e.to_string()))?;
    let p = &sc.system;
    let traj = sc.trajectory.clone().ok_or_else(|| LatencyError::Scenario("no trajectory".into()))?;
    let mut core = ControlCore::new(&sc)?;
    let mut fleet = Fleet::new(p, sc.initial.clone(), 1, crate::control::DEFAULT_THRUST_FACTOR);
    let gcs = MavHeader { system_id: 255, component_id: 190, sequence: 0 };
    let steps = (seconds / PLANT_DT).round() as usize;
    let mut inbox: Vec<(usize, Vec<u8>)> = Vec::new();
    let mut ticks = Vec::with_capacity(steps / TICK);
    let mut frames = 0usize;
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
                core.ingest(j, &telemetry, t);
            }
            let out: Vec<Vec<u8>> = core.tick(t, 1)?.iter().map(|m| to_frame(gcs, m)).collect();
            ticks.push(start.elapsed());
            for (j, bytes) in out.iter().enumerate() {
                if let Ok((_, msg)) = from_frame(bytes) {
                    fleet.receive(j, (255, 190), &msg);
                }
            }
        }
        if k == 1100 {
            for j in 0..p.n_q() {
                fleet.receive(j, (255, 190), &crate::link::codec::px4_set_mode_offboard(1 + j as u8));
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
