//! Team safety (pure): the limits ([`limits`]), the vehicle settings flying depends on
//! ([`vehicle_params`]), what an identified vehicle must keep ([`loop_bounds`]), and the
//! in-flight monitor ([`monitor`]) that
//! turns a breach into the team's defined response.

pub mod limits;
pub mod loop_bounds;
pub mod vehicle_params;

pub use limits::Limits;
