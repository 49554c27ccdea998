//! The deterministic plant: the geometric integrator and simulation runs.
//!
//! Depends on `model` and `flatness`; must not touch I/O, clocks or threads (time is an
//! argument; observers receive samples and decide what to do with them).

pub mod damping;
pub mod environment;
pub mod ground;
pub mod initial;
pub mod integrator;
pub mod run;
pub mod stability;
pub mod wind;

pub use damping::{DEFAULT_HOSE_DAMPING, HoseDamping};
pub use environment::{Aero, Bending, Environment, Filling};
pub use ground::{Ground, lying_on_ground};
pub use initial::perturb_cable;
pub use integrator::{InputLaw, ORDER, Rkmk4};
pub use run::{Accuracy, RunOutcome, RunSettings, Sample, Sampling, run, run_in, run_open_loop, run_sampled};
pub use stability::stable_step;
pub use wind::{Turbulence, Wind, WindGust};
