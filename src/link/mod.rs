//! The MAVLink edge: frame conversion and the pure codec (messages ↔ domain types in model
//! frames). The async tasks come with the MAVLink issue. Domain types never hold MAVLink
//! types; frames are converted here only.

pub mod codec;
pub mod frames;
