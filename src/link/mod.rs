//! The MAVLink edge: frame conversion, the pure codec (messages ↔ domain types in model
//! frames), link health, and command/ACK tracking. The service's async link tasks come with
//! the MAVLink issue. Domain types never hold MAVLink types; frames are converted here only.

pub mod codec;
pub mod commands;
pub mod forward;
pub mod frames;
pub mod gcs;
pub mod health;
pub mod params;
pub mod profile;
pub mod raw_command;
pub mod signing;
pub mod timesync;
pub mod tlog;
pub mod vehicle_messages;
