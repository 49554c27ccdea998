//! What the plant hides from the model, as states of the hose filter: a horizontal external
//! force d_j on each quadrotor's point (wind drag on vehicle and hose, a gust, a horizontal
//! bias of any kind), first-order Gauss–Markov,
//!
//! ḋ_j = −d_j / τ + w_j,  E[w wᵀ] = σ_ḋ² I δ(t),
//!
//! appended to the reduced error state z as z_a = [z; d_1x, d_1y, …]. The accelerometer
//! sees d_j directly (it is a force on the vehicle's point: the specific force changes by
//! its effect on a_j), and positions and velocities see its integral, so each d_j is
//! observable in hover (`skyhose observability --disturbance`). With [`DisturbanceModel::vertical`]
//! d_j has a vertical component too: a heavier or filling hose's pull, a weak vehicle's
//! missing thrust. Beside the service's thrust-effectiveness estimate (κ_j,
//! [`super::ThrustEffectiveness`], learnt outside the filter from the accelerometer residual
//! the filter leaves along the thrust axis), the two share that axis in time rather than
//! fight over it: d_j,z answers within the filter's bandwidth, so the residual κ_j learns
//! from is what d_j,z has not yet caught, and κ_j, which outlives a filter reset, keeps what
//! was learnt while the reset filter's d_j starts again from zero.
//!
//! The effect of d on the dynamics is exact: the accelerations are affine in the point
//! forces, so one chain solve per force component gives its column of ∂ż/∂d.
#![allow(non_snake_case)]

use nalgebra::{DMatrix, Vector3};

use crate::linearize::Layout;
use crate::model::{Accelerations, ChainDynamics, Dynamics, Inputs, Solve, State, SystemParams};

/// Components of d per quadrotor in the service's filter (world x, y).
pub const PER_QUAD: usize = 2;

/// The disturbance states' model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DisturbanceModel {
    /// σ_ḋ \[N/s /√Hz\]. Measured on 16 seeds of mixed conditions (noise, loss, a hose
    /// ±5 %, vehicles up to 8 % weak): 4 → 9/16 flights complete, 1 → 9/16, 0.5 → 15/16;
    /// a 1 m/s² gust completes 16/16 at every rate (the accelerometer sees it directly).
    pub rate: f64,
    /// σ_ḋ of the vertical component \[N/s /√Hz\] (with [`Self::vertical`]).
    pub vertical_rate: f64,
    /// τ \[s\] (a long τ: nearly a random walk, so a steady wind is carried without offset).
    pub tau: f64,
    /// Initial standard deviation \[N\].
    pub initial: f64,
    /// |d_j| is kept within this \[N\] (about a third of a 0.85 kg vehicle's weight: a larger
    /// estimate is more likely a diverged filter than wind the team could fly in).
    pub max: f64,
    /// Held where they are by updates (while the filter converges after a start or reset).
    pub frozen: bool,
    /// A vertical component too (world z). In `skyhose sim` (thrust is what it is
    /// commanded) nothing else carries a heavier hose's pull. In the service (beside κ_j)
    /// it carries what κ_j's 1.5 s has not learnt: measured on `skyhose rehearse`, 32 seeds,
    /// a hose 30 % heavier worst 4.6 → 1.3 cm, filling to 1.5× 11.5 → 1.4 cm
    /// (docs/robustness.md).
    pub vertical: bool,
    /// Held (as [`Self::frozen`]) while the filter converges after a start or reset, when its
    /// residuals are its own initial errors. A flight whose disturbance is there from the
    /// start (`skyhose sim`'s heavier hose or wind) learns it then instead: held, the
    /// converging filter explains the force by a swinging hose (docs/robustness.md).
    pub hold_while_converging: bool,
}

impl DisturbanceModel {
    /// Components of d per quadrotor: x, y (and z when [`Self::vertical`]).
    pub fn per_quad(&self) -> usize {
        if self.vertical { 3 } else { PER_QUAD }
    }
}

impl Default for DisturbanceModel {
    fn default() -> Self {
        Self {
            rate: 0.5,
            vertical_rate: 0.5,
            tau: 60.0,
            initial: 1.0,
            max: 8.0,
            frozen: false,
            vertical: false,
            hold_while_converging: true,
        }
    }
}

/// The number of disturbance states for `p` under `m`.
pub fn count(p: &SystemParams, m: &DisturbanceModel) -> usize {
    m.per_quad() * p.n_q()
}

/// The per-point external forces (n + 1) that the disturbances `d` (one per quadrotor) are.
pub fn point_forces(p: &SystemParams, d: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
    let mut out = vec![Vector3::zeros(); p.n() + 1];
    for (q, dj) in p.quads().iter().zip(d) {
        out[q.index] += dj;
    }
    out
}

/// The effect of a unit force on each disturbance component at a state: on the full error
/// rates δẋ (columns of n_x × n_d) and on every quadrotor's point acceleration.
#[derive(Debug, Clone)]
pub struct Response {
    /// ∂δẋ/∂d in the full coordinates of [`Layout`] (n_x × n_d).
    pub rates: DMatrix<f64>,
    /// `[c][j]`: ∂a_{k_j}/∂d_c, the point acceleration of quadrotor j per unit of component c.
    pub accel: Vec<Vec<Vector3<f64>>>,
}

/// The response at `s` under `inputs`, with forces `u` on the points already formed (the
/// affine part); None if the dynamics are singular.
pub fn response(
    p: &SystemParams,
    m: &DisturbanceModel,
    s: &State,
    inputs: &Inputs,
    u: &[Vector3<f64>],
) -> Option<Response> {
    let L = Layout::of(p);
    let mut dynamics = ChainDynamics::new();
    let mut base = Accelerations::zeros(p);
    if dynamics.accelerations(p, s, u, &inputs.M, &mut base) == Solve::Singular {
        return None;
    }
    let a_base = crate::model::point_accelerations(p, s, &base);
    let (nd, per_quad) = (count(p, m), m.per_quad());
    let mut rates = DMatrix::zeros(L.nx(), nd);
    let mut accel = Vec::with_capacity(nd);
    let mut acc = Accelerations::zeros(p);
    let mut pushed = u.to_vec();
    for (j, q) in p.quads().iter().enumerate() {
        for c in 0..per_quad {
            let col = per_quad * j + c;
            pushed[q.index][c] += 1.0;
            if dynamics.accelerations(p, s, &pushed, &inputs.M, &mut acc) == Solve::Singular {
                return None;
            }
            pushed[q.index][c] -= 1.0;
            if L.base {
                rates.fixed_view_mut::<3, 1>(L.dv0(), col).copy_from(&(acc.v0_dot - base.v0_dot));
            }
            for i in 1..=p.n() {
                let dw = acc.omega_dot[i - 1] - base.omega_dot[i - 1];
                rates.fixed_view_mut::<3, 1>(L.dw(i), col).copy_from(&dw);
            }
            for jj in 0..p.n_q() {
                let dO = acc.Omega_dot[jj] - base.Omega_dot[jj];
                rates.fixed_view_mut::<3, 1>(L.dOmega(jj), col).copy_from(&dO);
            }
            let a = crate::model::point_accelerations(p, s, &acc);
            accel.push(p.quads().iter().map(|qq| a[qq.index] - a_base[qq.index]).collect());
        }
    }
    Some(Response { rates, accel })
}

/// [[A_r, G], [0, −I/τ]] with G = T⁺ ∂δẋ/∂d: the augmented error dynamics.
pub fn augment(A_r: &DMatrix<f64>, T_pinv: &DMatrix<f64>, r: &Response, model: &DisturbanceModel) -> DMatrix<f64> {
    let (nz, nd) = (A_r.nrows(), r.rates.ncols());
    let mut A = DMatrix::zeros(nz + nd, nz + nd);
    A.view_mut((0, 0), (nz, nz)).copy_from(A_r);
    A.view_mut((0, nz), (nz, nd)).copy_from(&(T_pinv * &r.rates));
    for k in 0..nd {
        A[(nz + k, nz + k)] = -1.0 / model.tau;
    }
    A
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{QuadrotorSpec, SystemSpec};
    use nalgebra::Matrix3;

    #[test]
    fn a_force_on_a_vehicle_is_felt_as_its_response_says() {
        let quad = |index| QuadrotorSpec { index, mass: 0.85, inertia: Matrix3::identity() * 0.06 };
        let p = SystemParams::new(SystemSpec {
            lengths: vec![0.1; 6],
            masses: vec![0.09; 7],
            quadrotors: vec![quad(0), quad(6)],
            gravity: 9.81,
            tether: None,
        })
        .unwrap();
        let s = State::hanging_straight(&p, Vector3::zeros());
        let inputs = Inputs { f: vec![12.0, 12.0], M: vec![Vector3::zeros(); 2] };
        let mut u = vec![Vector3::zeros(); p.n() + 1];
        crate::model::point_forces(&p, &s, &inputs, &[], &mut u);
        let r = response(&p, &DisturbanceModel::default(), &s, &inputs, &u).unwrap();
        // A hose hanging straight down from vehicle 0: a horizontal push on vehicle 1 (the
        // free end) accelerates it as a point of its own mass, the whole chain below being a
        // pendulum it drags only through the tension along the links (none horizontal).
        let a = r.accel[PER_QUAD].clone(); // component x of vehicle 1
        assert!((a[1].x - 1.0 / (0.85 + 0.09)).abs() < 1e-9, "{}", a[1]);
        // Total force balance: Σ m_k Δa_k = the unit force (momentum of the whole team).
        let mut u2 = u.clone();
        u2[6].x += 1.0;
        let mut acc = Accelerations::zeros(&p);
        assert_eq!(ChainDynamics::new().accelerations(&p, &s, &u2, &inputs.M, &mut acc), Solve::Solved);
        let a2 = crate::model::point_accelerations(&p, &s, &acc);
        let mut acc0 = Accelerations::zeros(&p);
        assert_eq!(ChainDynamics::new().accelerations(&p, &s, &u, &inputs.M, &mut acc0), Solve::Solved);
        let a0 = crate::model::point_accelerations(&p, &s, &acc0);
        let momentum: Vector3<f64> = (0..=p.n()).map(|k| (a2[k] - a0[k]) * p.m_bar()[k]).sum();
        assert!((momentum - Vector3::x()).norm() < 1e-9, "{momentum}");
    }
}
