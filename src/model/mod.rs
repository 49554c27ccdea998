//! The hose-and-team model: parameters, state, inputs, the equations of motion in two
//! formulations, and energy.
//!
//! Owns the physics of the paper's Section 'Dynamics'. Depends on `math` only; must not
//! touch I/O, clocks or threads.

mod chain;
mod dense;
pub mod dynamics;
pub mod energy;
mod forces;
mod params;
mod state;

pub use chain::ChainDynamics;
pub use dense::DenseDynamics;
pub use dynamics::{Accelerations, Dynamics, Solve, link_tensions, point_accelerations};
pub use forces::{Inputs, point_forces};
pub use params::{ModelError, Quadrotor, QuadrotorSpec, SystemParams, SystemSpec};
pub use state::{ConstraintResiduals, State};
