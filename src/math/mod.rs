//! Pure mathematics: SO(3)/S² maps and small dense helpers.
//!
//! Owns nothing of the hose; knows no model type. Must not touch I/O, clocks or threads.

pub mod expm;
pub mod jet;
pub mod rng;
pub mod so3;
pub mod tridiagonal;

/// Whether every entry of `M` is finite.
#[allow(non_snake_case)]
pub fn is_finite(M: &nalgebra::DMatrix<f64>) -> bool {
    M.iter().all(|v| v.is_finite())
}
