//! Team safety (pure): the limits ([`limits`]), the vehicle settings flying depends on
//! ([`vehicle_params`]), and the in-flight monitor ([`monitor`]) that
//! turns a breach into the team's defined response.

pub mod limits;
pub mod vehicle_params;

pub use limits::Limits;
