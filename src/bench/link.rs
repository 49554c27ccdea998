//! Telemetry-in to setpoint-out latency of the service's per-tick work (issue 6's benchmark):
//! three emulated vehicles on setpoint-3quad (n = 10), a 100 Hz control tick that takes the
//! frames received since the last tick, parses and decodes them, and runs the service's
//! control core (hose filter → cascaded LQR → one SET_ATTITUDE_TARGET per vehicle), then
//! encodes the setpoints ([`crate::service::fly_virtual`] times exactly that).
//!
//! What is timed is that path only; the emulated plant runs between ticks, untimed. The
//! sockets are not in it (`serve` adds a loopback send/recv per frame).

use std::time::Duration;

use crate::config::Scenario;
use crate::estimate::telemetry::TelemetryConfig;
use crate::service::{CoreError, VirtualConfig, fly_virtual};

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

/// Flies `seconds` of setpoint-3quad closed on the estimate in virtual time (default
/// sensors: noise and 20 ms latency each way) and measures every tick.
/// `offset_free`: with the filter's disturbance states and their cancellation.
pub fn service_latency(seconds: f64, offset_free: bool) -> Result<LatencyFigures, LatencyError> {
    let text = if offset_free { format!("{SCENARIO}\n[control]\noffset_free = true\n") } else { SCENARIO.to_string() };
    let sc = Scenario::from_toml(&text).map_err(|e| LatencyError::Scenario(e.to_string()))?;
    let p = &sc.system;
    let traj = sc.trajectory.clone().ok_or_else(|| LatencyError::Scenario("no trajectory".into()))?;
    let cfg = VirtualConfig {
        seconds,
        plant_dt: PLANT_DT,
        tick_every: TICK,
        sensors: Some(TelemetryConfig::default()),
        ..Default::default()
    };
    let flight = fly_virtual(&sc, &cfg, |_, _, _| {})?;
    let d = traj.sample(p, flight.fleet.time()).map_err(|_| LatencyError::Desired(flight.fleet.time()))?;
    let final_x0_error = (flight.fleet.state().x0 - d.x[0]).norm();
    let mut sorted = flight.tick_costs;
    let n = sorted.len();
    if n == 0 {
        return Err(LatencyError::Scenario(format!("no control tick in {seconds} s")));
    }
    sorted.sort();
    let pick = |q: f64| sorted[((n as f64 * q) as usize).min(n - 1)];
    Ok(LatencyFigures {
        ticks: n,
        frames_per_tick: flight.frames as f64 / n as f64,
        p50: pick(0.5),
        p99: pick(0.99),
        max: sorted[n - 1],
        final_x0_error,
    })
}
