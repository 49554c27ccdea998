//! The service: the per-tick control core (estimate → cascaded LQR → setpoints) and the
//! minimal `serve` loop that closes it over UDP. An edge: it owns sockets and the clock; the
//! core it drives takes time as an argument.

pub mod core;
pub mod deadline;
pub mod flight;
pub mod identification;
pub mod journal;
pub mod lane_record;
pub mod lendable_filter;
pub mod logger;
pub mod lying;
pub mod published;
pub mod readers;
pub mod requests;
pub mod serve;
pub mod session;
pub mod status;
pub mod virtual_flight;
pub mod virtual_mission;

pub use core::{ControlCore, CoreError};
pub use serve::{ServeConfig, ServeError, ServeReport, VehicleEndpoint, serve};
pub use virtual_flight::{VirtualConfig, VirtualFlight, fly_virtual};
