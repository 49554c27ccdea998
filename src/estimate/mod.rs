//! Estimating the hose's state from vehicle telemetry: measurement models, a geometric
//! error-state EKF, the buffered filter that handles late and missing data, and the
//! quasi-static estimate.
//!
//! Depends on `linearize`, `flatness`, `model`, `sim` (the integrator), `math`; must not touch
//! I/O, clocks or threads: time stamps are arguments.

pub mod disturbance;
pub mod ekf;
pub mod filter;
pub mod floor;
pub mod identify;
pub mod measurement;
pub mod observability;
pub mod quasi_static;
pub mod servo;
pub mod telemetry;
pub mod thrust_effectiveness;
pub mod thrust_map;
pub mod two_rate;

pub use disturbance::DisturbanceModel;
pub use ekf::{Belief, EkfConfig, LANE_DENSE_START, ProcessNoise};
pub use filter::{Health, HoseFilter};
pub use floor::{Floor, closed_loop_floor};
pub use measurement::{Measurement, Observation, Rejection, SensorNoise};
pub use quasi_static::quasi_static;
pub use servo::AttitudeServo;
pub use thrust_effectiveness::ThrustEffectiveness;
pub use thrust_map::ThrustMap;
pub use two_rate::{CovarianceJob, LaneGain};
