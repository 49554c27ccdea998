//! The hose's internal damping in the linearisation. The paper's model, and so the design,
//! has none; the emulated hose (and a real one) has the viscous damping between neighbours
//! of `sim::damping`. Analyses of the closed loop (the margins) need it: the undamped
//! model's hose modes ring for ever, and set margins a damped hose does not show. Pure.
#![allow(non_snake_case)]

use nalgebra::{DMatrix, DVector, Vector3};

use super::Layout;
use super::error::{error_rate_forced, perturb_inputs, retract};
use crate::flatness::FlatSample;
use crate::model::{ChainDynamics, SystemParams};
use crate::sim::HoseDamping;

/// Step of the central differences (the damping is linear in the velocities: exact up to
/// the dynamics' own curvature).
const STEP: f64 = 1e-4;

/// ΔA, nx × nx: what damping `rate` \[1/s\] adds to the linearisation's A about `d` (A + ΔA
/// linearises the damped chain), by central differences of the damped error rate less the
/// undamped one. None if the dynamics were singular.
pub fn damping_jacobian(p: &SystemParams, d: &FlatSample, rate: f64) -> Option<DMatrix<f64>> {
    let L = Layout::of(p);
    let nx = L.nx();
    let mut dyn_ = ChainDynamics::new();
    let inputs = perturb_inputs(p, d, &DVector::zeros(L.nu()));
    let damping = HoseDamping { rate };
    let mut extra = |dx: &DVector<f64>| -> Option<DVector<f64>> {
        let s = retract(p, d, dx);
        let mut f: Vec<Vector3<f64>> = vec![Vector3::zeros(); p.n() + 1];
        damping.add_forces(p, &s, &mut f);
        Some(
            error_rate_forced(p, d, &s, &inputs, &f, &mut dyn_)?
                - error_rate_forced(p, d, &s, &inputs, &[], &mut dyn_)?,
        )
    };
    let mut dA = DMatrix::zeros(nx, nx);
    for k in 0..nx {
        let mut x = DVector::zeros(nx);
        x[k] = STEP;
        let plus = extra(&x)?;
        x[k] = -STEP;
        let minus = extra(&x)?;
        dA.set_column(k, &((plus - minus) / (2.0 * STEP)));
    }
    Some(dA)
}
