//! Observability of the hose from a sensor set: the observability Gramian of the reduced
//! linearised system along a trajectory, W = Σ_k Φ_kᵀ Hᵀ R⁻¹ H Φ_k Δ over a horizon, its rank,
//! conditioning and weakest directions.
#![allow(non_snake_case)]

use nalgebra::{DMatrix, Matrix3, Vector3};

use super::ekf::expm;
use super::measurement::{Measurement, Observation, SensorNoise};
use crate::flatness::FlatTrajectory;
use crate::linearize::{Layout, linearize, reduce};
use crate::model::SystemParams;

/// A kind of measurement every vehicle provides.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SensorKind {
    /// Position.
    Position,
    /// Velocity.
    Velocity,
    /// Attitude.
    Attitude,
    /// Body rates.
    BodyRates,
    /// Accelerometer.
    SpecificForce,
}

impl SensorKind {
    pub(crate) fn observation(self) -> Observation {
        match self {
            Self::Position => Observation::Position(Vector3::zeros()),
            Self::Velocity => Observation::Velocity(Vector3::zeros()),
            Self::Attitude => Observation::Attitude(Matrix3::identity()),
            Self::BodyRates => Observation::BodyRates(Vector3::zeros()),
            Self::SpecificForce => Observation::SpecificForce(Vector3::zeros()),
        }
    }
}

/// The Gramian's spectrum.
#[derive(Debug, Clone, PartialEq)]
pub struct Observability {
    /// Eigenvalues, ascending.
    pub eigenvalues: Vec<f64>,
    /// Numerical rank (eigenvalues above 1e-10 × the largest).
    pub rank: usize,
    /// Dimension n_z.
    pub dim: usize,
    /// √(λ_max / λ_min): the ratio of the best to the worst observed direction's σ.
    pub condition: f64,
    /// The weakest directions: eigenvalue and the reduced coordinates that dominate its
    /// eigenvector (name, weight), strongest first.
    pub weakest: Vec<(f64, Vec<(String, f64)>)>,
}

/// The Gramian along `traj` over [0, horizon] with every vehicle providing `sensors`.
pub fn observability(
    p: &SystemParams,
    traj: &FlatTrajectory,
    sensors: &[SensorKind],
    noise: &SensorNoise,
    horizon: f64,
    step: f64,
) -> Option<Observability> {
    let names = Layout::of(p).reduced_state_names();
    let steps = (horizon / step).ceil().max(1.0) as usize;
    let mut Phi: Option<DMatrix<f64>> = None;
    let mut W: Option<DMatrix<f64>> = None;
    for k in 0..steps {
        let t = k as f64 * step;
        let d = traj.sample(p, t).ok()?;
        let lin = linearize(p, &d);
        let red = reduce(&lin, &d, None);
        let nz = red.A.nrows();
        let phi = Phi.take().unwrap_or_else(|| DMatrix::identity(nz, nz));
        let w = W.get_or_insert_with(|| DMatrix::zeros(nz, nz));
        for j in 0..p.n_q() {
            for s in sensors {
                let m = Measurement { t, quad: j, observation: s.observation() };
                let (_, H) = m.model(p, &d, &lin.A);
                let Hz = H * &red.T * &phi;
                *w += Hz.transpose() * &Hz * (step / m.sigma(noise).powi(2));
            }
        }
        Phi = Some(expm(&(&red.A * step)) * phi);
    }
    let W = W?;
    let eig = W.symmetric_eigen();
    let mut order: Vec<usize> = (0..eig.eigenvalues.len()).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let eigenvalues: Vec<f64> = order.iter().map(|&i| eig.eigenvalues[i]).collect();
    let max = eigenvalues.last().copied().unwrap_or(0.0);
    let rank = eigenvalues.iter().filter(|&&l| l > 1e-10 * max).count();
    let weakest = order
        .iter()
        .take(3)
        .map(|&i| {
            let v = eig.eigenvectors.column(i);
            let mut parts: Vec<(String, f64)> = v.iter().enumerate().map(|(k, c)| (names[k].clone(), c * c)).collect();
            parts.sort_by(|a, b| b.1.total_cmp(&a.1));
            parts.truncate(4);
            (eig.eigenvalues[i], parts)
        })
        .collect();
    let condition = (max / eigenvalues[0].max(1e-300)).sqrt();
    Some(Observability { dim: eigenvalues.len(), eigenvalues, rank, condition, weakest })
}
