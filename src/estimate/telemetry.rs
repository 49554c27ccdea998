//! What each vehicle sends and how: the sensor set, rate, latency, loss and noise of its
//! telemetry. Shared by the simulator that emulates it and the configuration that sets it.

use super::SensorNoise;

/// Which measurements each vehicle sends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SensorSet {
    /// Position.
    pub position: bool,
    /// Velocity.
    pub velocity: bool,
    /// Attitude.
    pub attitude: bool,
    /// Body rates.
    pub body_rates: bool,
    /// Accelerometer specific force.
    pub specific_force: bool,
}

impl Default for SensorSet {
    fn default() -> Self {
        Self { position: true, velocity: true, attitude: true, body_rates: true, specific_force: true }
    }
}

/// Telemetry settings (defaults of the estimation issue: 50 Hz, 20 ms latency).
#[derive(Debug, Clone, PartialEq)]
pub struct TelemetryConfig {
    /// Samples per second per vehicle.
    pub rate: f64,
    /// Delay from sampling to delivery \[s\].
    pub latency: f64,
    /// Probability that a message is lost.
    pub loss: f64,
    /// Noise.
    pub noise: SensorNoise,
    /// Which sensors.
    pub sensors: SensorSet,
    /// Seed.
    pub seed: u64,
}

impl Default for TelemetryConfig {
    fn default() -> Self {
        Self {
            rate: 50.0,
            latency: 0.02,
            loss: 0.0,
            noise: SensorNoise::default(),
            sensors: SensorSet::default(),
            seed: 1,
        }
    }
}
