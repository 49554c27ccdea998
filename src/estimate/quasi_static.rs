//! The quasi-static estimate: the hanging equilibrium implied by the measured quadrotor
//! positions (and their yaws), with the measured attitudes. Initialises and resets the EKF.
#![allow(non_snake_case)]

use nalgebra::{Matrix3, Vector3};

use crate::flatness::{Equilibrium, EquilibriumError};
use crate::model::{State, SystemParams};

/// The yaw ψ of an attitude under the convention of [`crate::flatness::attitude_from_thrust`]
/// (b1's heading in the horizontal plane; exact for level attitudes).
pub fn yaw_of(R: &Matrix3<f64>) -> f64 {
    R[(1, 0)].atan2(R[(0, 0)])
}

/// The quasi-static state for quadrotor `positions` and `attitudes` (order of
/// [`SystemParams::quads`]): the equilibrium's shape, at rest, with the given attitudes.
pub fn quasi_static(
    p: &SystemParams,
    positions: &[Vector3<f64>],
    attitudes: &[Matrix3<f64>],
) -> Result<State, EquilibriumError> {
    let yaws: Vec<f64> = attitudes.iter().map(yaw_of).collect();
    let eq = Equilibrium::from_positions(p, positions, &yaws)?;
    let mut s = eq.state(p);
    s.R = attitudes.to_vec();
    Ok(s)
}
