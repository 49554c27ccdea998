//! Control: Riccati solvers and gain schedules, the controllers behind one trait, input
//! saturation. No clocks and no I/O: time is an argument.

pub mod riccati;

pub use riccati::{GainSchedule, RiccatiStatus, care, solve_time_invariant, solve_time_varying};
