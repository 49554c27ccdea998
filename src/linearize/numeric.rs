//! The numerical Jacobian of the nonlinear error dynamics in the same coordinates: central
//! differences with one Richardson extrapolation (error O(h⁴)), through the tension-chain
//! formulation, independent of the analytic mass-matrix form.
#![allow(non_snake_case)]

use nalgebra::{DMatrix, DVector};

use super::Layout;
use super::error::{error_rate, perturb_inputs, retract};
use crate::flatness::FlatSample;
use crate::model::{ChainDynamics, SystemParams};

/// Base step of the differences.
const STEP: f64 = 1e-3;

/// Numerical (A, B) about `d`; `None` if the dynamics were singular.
pub fn numeric_jacobian(p: &SystemParams, d: &FlatSample) -> Option<(DMatrix<f64>, DMatrix<f64>)> {
    let L = Layout::of(p);
    let (nx, nu) = (L.nx(), L.nu());
    let mut dyn_ = ChainDynamics::new();
    let zero_u = DVector::zeros(nu);
    let zero_x = DVector::zeros(nx);
    let mut rate = |dx: &DVector<f64>, du: &DVector<f64>| {
        error_rate(p, d, &retract(p, d, dx), &perturb_inputs(p, d, du), &mut dyn_)
    };
    let mut column = |dir: &dyn Fn(f64) -> (DVector<f64>, DVector<f64>)| -> Option<DVector<f64>> {
        let mut central = |h: f64| -> Option<DVector<f64>> {
            let (xp, up) = dir(h);
            let (xm, um) = dir(-h);
            Some((rate(&xp, &up)? - rate(&xm, &um)?) / (2.0 * h))
        };
        let (coarse, fine) = (central(STEP)?, central(STEP / 2.0)?);
        Some((fine * 4.0 - coarse) / 3.0)
    };
    let mut A = DMatrix::zeros(nx, nx);
    for k in 0..nx {
        let c = column(&|h| {
            let mut x = zero_x.clone();
            x[k] = h;
            (x, zero_u.clone())
        })?;
        A.set_column(k, &c);
    }
    let mut B = DMatrix::zeros(nx, nu);
    for k in 0..nu {
        let c = column(&|h| {
            let mut u = zero_u.clone();
            u[k] = h;
            (zero_x.clone(), u)
        })?;
        B.set_column(k, &c);
    }
    Some((A, B))
}
