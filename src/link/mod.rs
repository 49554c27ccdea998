//! The MAVLink edge: frame conversion (this far); the codec and the async tasks come with the
//! MAVLink issue. Domain types never hold MAVLink types; frames are converted here only.

pub mod frames;
