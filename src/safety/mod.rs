//! Team safety (pure): the limits ([`limits`]) and the in-flight monitor ([`monitor`]) that
//! turns a breach into the team's defined response.

pub mod limits;

pub use limits::Limits;
