//! The emulated fleet: PX4-like autopilots around the simulated plant. So far the pure
//! autopilot logic; the UDP endpoints come with the MAVLink issue.

pub mod autopilot;
pub mod battery;
pub mod faults;
pub mod fleet;
pub mod onboard;
pub mod params;
pub mod status;
pub mod streams;
pub mod udp;
pub mod vehicle_spec;

pub use autopilot::{Airframe, Autopilot, Mode, Setpoint, VehicleState};
pub use faults::{Faults, Gust, Reboot, VehicleClock};
pub use fleet::Fleet;
