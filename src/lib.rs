//! # skyhose
//!
//! Ground control for a team of quadrotors carrying one flexible hose, after Kotaru &
//! Sreenath, "Multiple quadrotors carrying a flexible hose: dynamics, differential flatness,
//! control" (IFAC 2020).
//!
//! Layers (dependencies point inward only):
//!
//! ```text
//! config -> sim -> linearize -> flatness -> model -> math
//! ```
//!
//! - [`math`]: SO(3)/S² maps, small linear-algebra kernels.
//! - [`model`]: parameters, state, the equations of motion (two formulations), energy.
//! - [`flatness`]: static equilibria (and, later, the full flatness map).
//! - [`linearize`]: variation-based linearisation, numerical Jacobian, tangent reduction.
//! - [`sim`]: the geometric integrator and open-loop scenario runs.
//! - [`config`]: the TOML schema, validated into model types (no sockets, no tasks).
//! - [`trace`]: the CSV trace writer (an edge: it writes files).
//!
//! The core (`math`, `model`, `flatness`, `sim`) performs no I/O and reads no clock: time is
//! an argument.

/// Benchmarks (an edge: reads the clock).
pub mod bench;
pub mod config;
pub mod control;
pub mod estimate;
pub mod export;
pub mod flatness;
pub mod linearize;
pub mod math;
pub mod model;
pub mod plot;
pub mod scenario;
pub mod sim;
pub mod trace;
