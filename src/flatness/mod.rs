//! Differential flatness (the paper's Section 'Differential flatness', Appendix B): for now
//! the static case, hanging equilibria from quadrotor positions or from flat outputs.
//!
//! Depends on `model` and `math`; must not touch I/O, clocks or threads.

pub mod equilibrium;

pub use equilibrium::{Equilibrium, EquilibriumError, QuadAtRest, attitude_from_thrust};
