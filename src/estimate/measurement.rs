//! Measurements of the team and their models: predicted value, residual and Jacobian in the
//! full error coordinates δx of [`crate::linearize::Layout`] about an estimate.
//!
//! All in the model frame (z up, body frames as R_j): the MAVLink edge converts NED/FRD.
#![allow(non_snake_case)]

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

use crate::flatness::FlatSample;
use crate::linearize::Layout;
use crate::math::so3::{self, hat};
use crate::model::SystemParams;

/// What was measured, and on which quadrotor (its position in [`SystemParams::quads`]).
#[derive(Debug, Clone, PartialEq)]
pub enum Observation {
    /// Quadrotor position x_j \[m\].
    Position(Vector3<f64>),
    /// Quadrotor velocity v_j \[m/s\].
    Velocity(Vector3<f64>),
    /// Quadrotor attitude R_j.
    Attitude(Matrix3<f64>),
    /// Body rates Ω_j \[rad/s\].
    BodyRates(Vector3<f64>),
    /// Accelerometer specific force R_jᵀ(a_j + g e3) \[m/s²\], body frame.
    SpecificForce(Vector3<f64>),
    /// A marker on link `link` (1..=n) at `fraction` (0 = point link−1, 1 = point link) \[m\].
    Marker {
        /// The link.
        link: usize,
        /// Where along it.
        fraction: f64,
        /// Its measured position.
        position: Vector3<f64>,
    },
    /// A load cell: the tension τ of the link between this quadrotor and the hose on the given
    /// side (`link` = its index) \[N\].
    LoadCell {
        /// The link (adjacent to the quadrotor's point).
        link: usize,
        /// Measured tension.
        tension: f64,
    },
}

/// A time-stamped measurement from one vehicle.
#[derive(Debug, Clone, PartialEq)]
pub struct Measurement {
    /// When it was taken (the vehicle's clock mapped to ours) \[s\].
    pub t: f64,
    /// Which quadrotor (position in [`SystemParams::quads`]).
    pub quad: usize,
    /// The value.
    pub observation: Observation,
}

/// Measurement noise standard deviations (the defaults of the estimation issue).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorNoise {
    /// Position \[m\].
    pub position: f64,
    /// Velocity \[m/s\].
    pub velocity: f64,
    /// Attitude, per axis \[rad\].
    pub attitude: f64,
    /// Body rates \[rad/s\].
    pub body_rates: f64,
    /// Specific force \[m/s²\].
    pub specific_force: f64,
    /// Marker position \[m\].
    pub marker: f64,
    /// Load-cell tension \[N\].
    pub load_cell: f64,
}

impl Default for SensorNoise {
    fn default() -> Self {
        Self {
            position: 0.01,
            velocity: 0.02,
            attitude: 0.5_f64.to_radians(),
            body_rates: 1.0_f64.to_radians(),
            specific_force: 0.1,
            marker: 0.01,
            load_cell: 0.1,
        }
    }
}

impl SensorNoise {
    /// Each standard deviation at least the corresponding one of `floor`.
    pub fn at_least(&self, floor: &SensorNoise) -> SensorNoise {
        SensorNoise {
            position: self.position.max(floor.position),
            velocity: self.velocity.max(floor.velocity),
            attitude: self.attitude.max(floor.attitude),
            body_rates: self.body_rates.max(floor.body_rates),
            specific_force: self.specific_force.max(floor.specific_force),
            marker: self.marker.max(floor.marker),
            load_cell: self.load_cell.max(floor.load_cell),
        }
    }
}

/// Why a measurement was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Rejection {
    /// NaN or infinite.
    #[error("measurement from quadrotor {quad} at t = {t}: not finite")]
    NotFinite {
        /// Vehicle.
        quad: usize,
        /// Time stamp.
        t: f64,
    },
    /// No such quadrotor or link.
    #[error("measurement from quadrotor {quad}: {reason}")]
    Invalid {
        /// Vehicle.
        quad: usize,
        /// What is wrong.
        reason: String,
    },
    /// Older than the re-propagation window.
    #[error("measurement from quadrotor {quad} at t = {t} is older than the buffer (from {oldest})")]
    TooOld {
        /// Vehicle.
        quad: usize,
        /// Time stamp.
        t: f64,
        /// Oldest time still buffered.
        oldest: f64,
    },
    /// Innovation far outside its covariance (a gross error).
    #[error("measurement from quadrotor {quad} at t = {t}: innovation gate (NIS {nis:.1})")]
    Gated {
        /// Vehicle.
        quad: usize,
        /// Time stamp.
        t: f64,
        /// Its normalised innovation squared.
        nis: f64,
    },
}

/// One message's measurements `ms` moved to the instant `t` near their own stamp: the
/// position by the message's measured velocity, x(t) ≈ x + v (t − t_m), and the attitude by
/// its measured body rates, R(t) ≈ R exp(Ω̂ (t − t_m)) (Ṙ_j = R_j Ω̂_j); velocity, rates and
/// specific force as they are. Exact for a constant velocity and constant body rates. A
/// long hose's take-off thins every vehicle's telemetry to one instant per interval, so that
/// its dense filter makes one propagation per interval instead of one per vehicle
/// (`crate::service::core::DENSE_TELEMETRY_INTERVAL`).
pub fn aligned_to(ms: &[Measurement], t: f64) -> Vec<Measurement> {
    let velocity = ms.iter().find_map(|m| match m.observation {
        Observation::Velocity(v) => Some(v),
        _ => None,
    });
    let rates = ms.iter().find_map(|m| match m.observation {
        Observation::BodyRates(w) => Some(w),
        _ => None,
    });
    ms.iter()
        .map(|m| {
            let dt = t - m.t;
            let observation = match (&m.observation, velocity, rates) {
                (Observation::Position(x), Some(v), _) => Observation::Position(x + v * dt),
                (Observation::Attitude(R), _, Some(w)) => Observation::Attitude(R * so3::exp(&(w * dt))),
                (o, ..) => o.clone(),
            };
            Measurement { t, quad: m.quad, observation }
        })
        .collect()
}

impl Measurement {
    /// Checks finiteness and indices.
    pub fn validate(&self, p: &SystemParams) -> Result<(), Rejection> {
        let (quad, t) = (self.quad, self.t);
        if quad >= p.n_q() {
            return Err(Rejection::Invalid { quad, reason: format!("there are only {} quadrotors", p.n_q()) });
        }
        let finite3 = |v: &Vector3<f64>| v.iter().all(|c| c.is_finite());
        let ok = t.is_finite()
            && match &self.observation {
                Observation::Position(v)
                | Observation::Velocity(v)
                | Observation::BodyRates(v)
                | Observation::SpecificForce(v) => finite3(v),
                Observation::Attitude(R) => R.iter().all(|c| c.is_finite()) && so3::orthogonality_error(R) < 1e-6,
                Observation::Marker { link, fraction, position } => {
                    if *link == 0 || *link > p.n() {
                        return Err(Rejection::Invalid {
                            quad,
                            reason: format!("marker on link {link}: links are 1..={}", p.n()),
                        });
                    }
                    fraction.is_finite() && finite3(position)
                }
                Observation::LoadCell { link, tension } => {
                    let k = p.quads()[quad].index;
                    if *link != k && *link != k + 1 || *link == 0 || *link > p.n() {
                        return Err(Rejection::Invalid {
                            quad,
                            reason: format!("load cell on link {link} does not touch point {k}"),
                        });
                    }
                    tension.is_finite()
                }
            };
        if ok { Ok(()) } else { Err(Rejection::NotFinite { quad, t }) }
    }

    /// Dimension of the residual.
    pub fn dim(&self) -> usize {
        match self.observation {
            Observation::LoadCell { .. } => 1,
            _ => 3,
        }
    }

    /// The noise covariance diagonal entry of this kind.
    pub fn sigma(&self, noise: &SensorNoise) -> f64 {
        match self.observation {
            Observation::Position(_) => noise.position,
            Observation::Velocity(_) => noise.velocity,
            Observation::Attitude(_) => noise.attitude,
            Observation::BodyRates(_) => noise.body_rates,
            Observation::SpecificForce(_) => noise.specific_force,
            Observation::Marker { .. } => noise.marker,
            Observation::LoadCell { .. } => noise.load_cell,
        }
    }

    /// Residual (measured − predicted; for attitudes log(R̂ᵀR_meas)) and its Jacobian
    /// with respect to δx at the operating point `op` (estimate, inputs, accelerations).
    /// `A` is the linearisation's A at `op` (its δv̇_0 and δω̇ rows give the acceleration's
    /// dependence on the state).
    pub fn model(&self, p: &SystemParams, op: &FlatSample, A: &DMatrix<f64>) -> (DVector<f64>, DMatrix<f64>) {
        (self.residual(p, op), self.jacobian(p, op, A))
    }

    /// The residual alone (measured − predicted at `op`): O(1) per measurement but for a
    /// load cell's tension, which `op` carries already.
    pub fn residual(&self, p: &SystemParams, op: &FlatSample) -> DVector<f64> {
        let j = self.quad;
        let k = p.quads()[j].index;
        let v = |x: Vector3<f64>| DVector::from_column_slice(x.as_slice());
        match &self.observation {
            Observation::Position(y) => v(y - op.x[k]),
            Observation::Velocity(y) => v(y - op.v[k]),
            Observation::Attitude(R) => v(so3::log(&(op.quads[j].R.transpose() * R))),
            Observation::BodyRates(w) => v(w - op.quads[j].Omega),
            Observation::SpecificForce(s) => v(s - specific_force(p, op, j, k)),
            Observation::Marker { link, fraction, position } => {
                v(position - (op.x[link - 1] + op.q[link - 1] * (p.l(*link) * fraction)))
            }
            Observation::LoadCell { link, tension } => {
                DVector::from_element(1, tension - op.T[link - 1].dot(&op.q[link - 1]))
            }
        }
    }

    /// The residual's Jacobian with respect to δx at `op` (see [`Self::model`]).
    fn jacobian(&self, p: &SystemParams, op: &FlatSample, A: &DMatrix<f64>) -> DMatrix<f64> {
        let L = Layout::of(p);
        let j = self.quad;
        let k = p.quads()[j].index;
        let mut H = DMatrix::zeros(self.dim(), L.nx());
        match &self.observation {
            Observation::Position(_) => point_position_jacobian(p, op, &L, k, 1.0, &mut H),
            Observation::Velocity(_) => point_velocity_jacobian(p, op, &L, k, &mut H),
            Observation::Attitude(_) => H.fixed_view_mut::<3, 3>(0, L.eta(j)).copy_from(&Matrix3::identity()),
            Observation::BodyRates(_) => H.fixed_view_mut::<3, 3>(0, L.dOmega(j)).copy_from(&Matrix3::identity()),
            Observation::SpecificForce(_) => {
                let Ha = point_acceleration_jacobian(p, op, A, &L, k);
                H.copy_from(&(op.quads[j].R.transpose() * Ha));
                let mut eta = H.fixed_view_mut::<3, 3>(0, L.eta(j));
                eta += hat(&specific_force(p, op, j, k));
            }
            Observation::Marker { link, fraction, .. } => {
                point_position_jacobian(p, op, &L, link - 1, 1.0, &mut H);
                let mut xi = H.fixed_view_mut::<3, 3>(0, L.xi(*link));
                xi += -hat(&op.q[link - 1]) * (p.l(*link) * fraction);
            }
            // τ_i = T_i · q_i; δτ from the point equation of the quadrotor's neighbour is
            // not needed: use T_i = τ_i q_i with τ_i from the dynamics (rows of A).
            Observation::LoadCell { link, .. } => tension_jacobian(p, op, A, &L, *link, &mut H),
        }
        H
    }
}

/// Quadrotor j's (at point k) predicted specific force R_jᵀ(a_k + g e3), body frame.
fn specific_force(p: &SystemParams, op: &FlatSample, j: usize, k: usize) -> Vector3<f64> {
    op.quads[j].R.transpose() * (op.a[k] + Vector3::z() * p.g())
}

/// Adds `scale ×` ∂x_k/∂δx to the 3 × n_x block `H`: δx_k = δx_0 − Σ_{i ≤ k} l_i q̂_i^× ξ_i.
fn point_position_jacobian(p: &SystemParams, op: &FlatSample, L: &Layout, k: usize, scale: f64, H: &mut DMatrix<f64>) {
    if L.base {
        let mut b = H.fixed_view_mut::<3, 3>(0, L.dx0());
        b += Matrix3::identity() * scale;
    }
    for i in 1..=k {
        let mut b = H.fixed_view_mut::<3, 3>(0, L.xi(i));
        b += -hat(&op.q[i - 1]) * (p.l(i) * scale);
    }
}

/// ∂v_k/∂δx: δv_k = δv_0 + Σ_{i ≤ k} l_i (−q̂_i^× δω_i + ω̂_i^× (−q̂_i^× ξ_i)).
fn point_velocity_jacobian(p: &SystemParams, op: &FlatSample, L: &Layout, k: usize, H: &mut DMatrix<f64>) {
    if L.base {
        H.fixed_view_mut::<3, 3>(0, L.dv0()).copy_from(&Matrix3::identity());
    }
    for i in 1..=k {
        let (q, w) = (hat(&op.q[i - 1]), hat(&op.omega[i - 1]));
        H.fixed_view_mut::<3, 3>(0, L.dw(i)).copy_from(&(-q * p.l(i)));
        H.fixed_view_mut::<3, 3>(0, L.xi(i)).copy_from(&(-w * q * p.l(i)));
    }
}

/// ∂a_k/∂δx, with q̈_i = ω̇_i × q_i − |ω_i|² q_i:
/// δa_k = δv̇_0 + Σ_{i ≤ k} l_i (−q̂^× δω̇_i + ω̇̂^× δq_i − 2 q̂ ω̂ᵀ δω_i − |ω̂|² δq_i), δq_i = −q̂^× ξ_i,
/// with δv̇_0 and δω̇_i the rows of A.
fn point_acceleration_jacobian(
    p: &SystemParams,
    op: &FlatSample,
    A: &DMatrix<f64>,
    L: &Layout,
    k: usize,
) -> DMatrix<f64> {
    let mut H = DMatrix::zeros(3, L.nx());
    if L.base {
        H += A.rows(L.dv0(), 3);
    }
    for i in 1..=k {
        let (q, w, wd) = (op.q[i - 1], op.omega[i - 1], op.omega_dot[i - 1]);
        let l = p.l(i);
        H += -hat(&q) * A.rows(L.dw(i), 3) * l;
        let dq_dxi = -hat(&q);
        let mut xi = H.fixed_view_mut::<3, 3>(0, L.xi(i));
        xi += (hat(&wd) - Matrix3::identity() * w.norm_squared()) * dq_dxi * l;
        let mut dw = H.fixed_view_mut::<3, 3>(0, L.dw(i));
        dw += -(q * w.transpose()) * (2.0 * l);
    }
    H
}

/// ∂τ_i/∂δx for the link next to a quadrotor, from the balance of the point after it:
/// T_i = T_{i+1} + u_i − m̄_i a_i (T_{n+1} = 0), τ_i = T_i · q_i, evaluated for the last link
/// (i = n) or the first (i = 1, T_1 = m̄_0 a_0 − u_0 + ...) through a_i's Jacobian.
fn tension_jacobian(
    p: &SystemParams,
    op: &FlatSample,
    A: &DMatrix<f64>,
    L: &Layout,
    link: usize,
    H: &mut DMatrix<f64>,
) {
    // Sum the point balances beyond the link: T_i = Σ_{k ≥ i} (u_k − m̄_k a_k). The forces u_k
    // depend on the state only through quadrotor attitudes (thrust directions).
    let n = p.n();
    let q = op.q[link - 1];
    let T = op.T[link - 1];
    let mut dT = DMatrix::zeros(3, L.nx());
    for k in link..=n {
        dT -= point_acceleration_jacobian(p, op, A, L, k) * p.m_bar()[k];
        if let Some(j) = p.quad_at(k) {
            // δ(f R e3) = −f R ê3 η.
            let mut b = dT.fixed_view_mut::<3, 3>(0, L.eta(j));
            b += -op.quads[j].R * hat(&Vector3::z()) * op.quads[j].f;
        }
    }
    let mut row = q.transpose() * dT;
    // + T · δq_i, δq_i = −q̂^× ξ_i.
    let mut xi = row.fixed_view_mut::<1, 3>(0, L.xi(link));
    xi += T.transpose() * -hat(&q);
    H.row_mut(0).copy_from(&row);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A vehicle at constant velocity and constant body rates: the measurements moved to
    /// another instant are what it would have measured then.
    #[test]
    fn measurements_moved_to_another_instant_are_exact_for_constant_rates() {
        let (v, w) = (Vector3::new(0.3, -0.2, 0.1), Vector3::new(0.4, 0.1, -0.7));
        let (x0, R0) = (Vector3::new(1.0, 2.0, 3.0), so3::exp(&Vector3::new(0.2, -0.1, 0.5)));
        let at = |t: f64| {
            let m = |observation| Measurement { t, quad: 1, observation };
            vec![
                m(Observation::Position(x0 + v * t)),
                m(Observation::Velocity(v)),
                m(Observation::Attitude(R0 * so3::exp(&(w * t)))),
                m(Observation::BodyRates(w)),
                m(Observation::SpecificForce(Vector3::new(0.0, 0.0, 9.81))),
            ]
        };
        for (from, to) in [(0.013, 0.0), (0.0, 0.02), (0.35, 0.2)] {
            let moved = aligned_to(&at(from), to);
            let truth = at(to);
            for (a, b) in moved.iter().zip(&truth) {
                assert_eq!((a.t, a.quad), (to, 1));
                let gap = match (&a.observation, &b.observation) {
                    (Observation::Attitude(x), Observation::Attitude(y)) => (x - y).norm(),
                    (Observation::Position(x), Observation::Position(y))
                    | (Observation::Velocity(x), Observation::Velocity(y))
                    | (Observation::BodyRates(x), Observation::BodyRates(y))
                    | (Observation::SpecificForce(x), Observation::SpecificForce(y)) => (x - y).norm(),
                    _ => panic!("kinds out of order"),
                };
                assert!(gap < 1e-12, "{from} -> {to}: {a:?} against {b:?}");
            }
        }
        // Without the rates in the message, the position and attitude stay as measured.
        let lone = aligned_to(&at(0.1)[..1], 0.0);
        assert_eq!(lone[0].observation, at(0.1)[0].observation);
    }
}
