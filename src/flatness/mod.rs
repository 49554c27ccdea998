//! Differential flatness (the paper's Section 'Differential flatness', Lemma 1, Corollary 1,
//! Appendix B): flat outputs to every state and input, static equilibria, and flat-output
//! trajectories.
//!
//! Depends on `model` and `math`; must not touch I/O, clocks or threads.

pub mod closure;
pub mod equilibrium;
pub mod map;
pub mod trajectory;

pub use closure::{Method, dynamics_residual, reference_order};
pub use equilibrium::{Equilibrium, EquilibriumError, QuadAtRest, attitude_from_thrust};
pub use map::{FlatOutputs, FlatSample, FlatnessError, QuadFlat, flat_sample, required_order, sample_by};
pub use trajectory::{Desired, FlatTrajectory, Piece, Signal, TrajectoryError, TransitionShape, VectorSignal};
