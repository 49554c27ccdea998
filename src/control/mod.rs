//! Control: Riccati solvers and gain schedules, the controllers behind one trait, actuator
//! limits. No clocks and no I/O: time is an argument.

pub mod baseline;
pub mod cascade;
pub mod excitation;
pub mod fine;
mod limits;
pub mod lqr;
pub mod margins;
pub mod offset;
pub mod riccati;

pub use baseline::{Baseline, BaselineGains, OpenLoop};
pub use limits::{DEFAULT_MAX_MOMENT, DEFAULT_THRUST_FACTOR, Limits};
pub use lqr::{Lqr, LqrWeights};
pub use riccati::{
    GainSchedule, RiccatiStatus, care, solve_time_invariant, solve_time_invariant_doubling, solve_time_varying,
};

use crate::model::{Inputs, State};

/// A control law: inputs for every quadrotor from the (measured or estimated) state at time t.
pub trait Controller {
    /// Writes the commanded (f_j, M_j) into `out` (already sized for the team).
    fn control(&mut self, t: f64, state: &State, out: &mut Inputs);
    /// A short name for reports.
    fn name(&self) -> &'static str;
    /// Forces ΔF_j to add to each quadrotor's desired thrust vector (offset-free action,
    /// module [`offset`]); laws that cannot take them ignore them.
    fn set_force_offsets(&mut self, _offsets: &[nalgebra::Vector3<f64>]) {}
    /// The law's gain on the full error state at `t`, when it has one.
    fn gain_at(&self, _t: f64) -> Option<nalgebra::DMatrix<f64>> {
        None
    }
}
