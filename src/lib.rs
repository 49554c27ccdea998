//! # skyhose
//!
//! Ground control for a team of quadrotors carrying one flexible hose, after Kotaru &
//! Sreenath, "Multiple quadrotors carrying a flexible hose: dynamics, differential flatness,
//! control" (IFAC 2020).
//!
//! Layers (dependencies point inward only):
//!
//! ```text
//! cli/bench/plot/export/trace (edges) -> scenario -> config -> estimate -> sim, control
//!     -> linearize -> flatness -> model -> math
//! ```
//!
//! - [`math`]: SO(3)/S² maps, small linear-algebra kernels.
//! - [`model`]: parameters, state, the equations of motion (two formulations), energy.
//! - [`flatness`]: the flatness map, static equilibria, flat-output trajectories.
//! - [`linearize`]: variation-based linearisation, numerical Jacobian, tangent reduction.
//! - [`sim`]: the geometric integrator and fixed-step runs (continuous or sampled control).
//! - [`control`]: Riccati solvers, the LQR, the paper's ff baseline, actuator limits.
//! - [`estimate`]: the hose-state estimator (EKF, buffering, quasi-static, observability).
//! - [`scenario`]: closed-loop flights of a scenario with simulated telemetry.
//! - [`config`]: the TOML schema, validated into model types (no sockets, no tasks).
//! - [`trace`], [`export`], [`plot`], [`bench`], [`realtime`]: edges (CSV, JSON, SVG, timing,
//!   real-time threads).
//!
//! The core (`math` .. `scenario`) performs no I/O and reads no clock: time is an argument.

/// Benchmarks (an edge: reads the clock).
pub mod api;
pub mod bench;
pub mod config;
pub mod control;
pub mod emulator;
pub mod estimate;
pub mod export;
pub mod flatness;
pub mod fuzzing;
pub mod linearize;
pub mod link;
pub mod logfile;
pub mod math;
pub mod mission;
pub mod model;
pub mod plot;
pub mod realtime;
pub mod rehearsal;
pub mod safety;
pub mod scenario;
pub mod service;
pub mod sim;
pub mod trace;
