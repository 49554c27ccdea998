//! Static hanging equilibria: the shape, tensions and thrusts of a team at rest.
//!
//! At rest every point obeys 0 = T_{k+1} − T_k − m̄_k g e3 + F_k (eq. flatdyn-1..4 with all
//! derivatives zero; F_k = f_k R_k e3 at a quadrotor, zero elsewhere), with T_i the force
//! link i exerts on point i−1 and q_i = T_i / |T_i|. Along a span between two supports
//! (quadrotors or the tether) the tension grows by the weight of each point passed, so the
//! span's whole shape follows from its first tension vector: a 3-unknown shooting problem,
//! solved by damped Newton from a parabolic-sag guess. Ends beyond the outermost supports hang
//! straight down.
#![allow(non_snake_case)]

use nalgebra::{Matrix3, Vector3};
use thiserror::Error;

use crate::model::{Inputs, State, SystemParams};

/// Shooting converges when the span's end misses its support by less than this \[m\].
const CLOSURE_TOL: f64 = 1e-13;
/// Newton iterations allowed per span.
const MAX_ITERATIONS: usize = 200;
/// A span whose supports are closer than this is degenerate \[m\].
const MIN_SUPPORT_DISTANCE: f64 = 1e-9;
/// A span stretched beyond this fraction of its hose length has no finite-tension shape.
const MAX_STRETCH: f64 = 1.0 - 1e-9;

/// Why no hanging equilibrium exists for the requested formation.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum EquilibriumError {
    /// Wrong number of positions or yaws.
    #[error("{field}: expected {expected} entries (one per quadrotor), got {got}")]
    Count {
        /// The field.
        field: &'static str,
        /// Quadrotors in the system.
        expected: usize,
        /// Entries given.
        got: usize,
    },
    /// A non-finite input.
    #[error("{field} = {value:?}: must be finite")]
    NotFinite {
        /// The field.
        field: String,
        /// The value.
        value: [f64; 3],
    },
    /// Supports farther apart than the hose between them can reach.
    #[error(
        "span {from}..{to}: supports are {distance:.6} m apart but the hose between them is only {length:.6} m long"
    )]
    Unreachable {
        /// Point index of the first support.
        from: usize,
        /// Point index of the second support.
        to: usize,
        /// Distance between the supports \[m\].
        distance: f64,
        /// Hose length of the span \[m\].
        length: f64,
    },
    /// Two supports at the same place.
    #[error("span {from}..{to}: the supports coincide (distance {distance:e} m)")]
    Coincident {
        /// Point index of the first support.
        from: usize,
        /// Point index of the second support.
        to: usize,
        /// Distance \[m\].
        distance: f64,
    },
    /// Two supports joined by a single rigid link: its tension is not determined by statics.
    #[error(
        "span {from}..{to}: one link joins the supports; its tension is statically indeterminate (put at least two links between quadrotors)"
    )]
    SingleLink {
        /// Point index of the first support.
        from: usize,
        /// Point index of the second support.
        to: usize,
    },
    /// Newton did not close the span.
    #[error("span {from}..{to}: no hanging shape found (closure error {residual:e} m)")]
    NotConverged {
        /// Point index of the first support.
        from: usize,
        /// Point index of the second support.
        to: usize,
        /// Remaining closure error \[m\].
        residual: f64,
    },
    /// Flat outputs define an equilibrium only when point n carries a quadrotor (Lemma 1).
    #[error("flat outputs need a quadrotor at the end of the hose (point {n})")]
    EndNotCarried {
        /// Number of links.
        n: usize,
    },
    /// A support would have to push down (no positive thrust holds it).
    #[error("quadrotor at point {index}: the required thrust vector {thrust:?} N is not usable")]
    NoThrust {
        /// Its point index.
        index: usize,
        /// The required thrust vector.
        thrust: [f64; 3],
    },
}

/// One quadrotor at rest.
#[derive(Debug, Clone, PartialEq)]
pub struct QuadAtRest {
    /// Attachment point.
    pub index: usize,
    /// Position x_j \[m\].
    pub position: Vector3<f64>,
    /// Thrust vector f_j R_j e3 \[N\].
    pub thrust_vector: Vector3<f64>,
    /// Thrust f_j \[N\].
    pub f: f64,
    /// Attitude R_j (b3 along the thrust, yaw by [`attitude_from_thrust`]).
    pub R: Matrix3<f64>,
    /// The yaw ψ_j it was built with \[rad\].
    pub yaw: f64,
}

/// A static hanging equilibrium.
#[derive(Debug, Clone, PartialEq)]
pub struct Equilibrium {
    /// Points x_k, k ∈ {0..n}.
    pub x: Vec<Vector3<f64>>,
    /// Link directions q_i (`[i - 1]`).
    pub q: Vec<Vector3<f64>>,
    /// Tension vectors T_i (`[i - 1]`): the force link i exerts on point i−1.
    pub T: Vec<Vector3<f64>>,
    /// The quadrotors, in the order of [`SystemParams::quads`].
    pub quads: Vec<QuadAtRest>,
}

/// The yaw convention used everywhere (Mellinger & Kumar 2011): x_C = (cos ψ, sin ψ, 0),
/// b2 = b3 × x_C / |b3 × x_C|, b1 = b2 × b3, R = [b1 b2 b3], with b3 = F / |F|.
/// Returns `None` when F is zero or b3 ∥ x_C.
pub fn attitude_from_thrust(F: &Vector3<f64>, yaw: f64) -> Option<Matrix3<f64>> {
    let f = F.norm();
    if !(f.is_finite() && f > 0.0) {
        return None;
    }
    let b3 = F / f;
    let x_c = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
    let b2 = b3.cross(&x_c);
    let s = b2.norm();
    if s < 1e-9 {
        return None;
    }
    let b2 = b2 / s;
    let b1 = b2.cross(&b3);
    Some(Matrix3::from_columns(&[b1, b2, b3]))
}

impl Equilibrium {
    /// The equilibrium with the quadrotors at `positions` (order of [`SystemParams::quads`])
    /// and yaws `yaws` \[rad\]. With a tether, x_0 is the tether point.
    pub fn from_positions(
        p: &SystemParams,
        positions: &[Vector3<f64>],
        yaws: &[f64],
    ) -> Result<Self, EquilibriumError> {
        check_counts(p, positions.len(), yaws.len())?;
        for (j, x) in positions.iter().enumerate() {
            finite(|| format!("quadrotors[{j}].position"), x)?;
        }
        let n = p.n();
        let mut supports: Vec<(usize, Vector3<f64>)> = Vec::new();
        if let Some(anchor) = p.tether() {
            supports.push((0, anchor));
        }
        for (quad, x) in p.quads().iter().zip(positions) {
            if !(p.is_tethered() && quad.index == 0) {
                supports.push((quad.index, *x));
            }
        }
        let mut x = vec![Vector3::zeros(); n + 1];
        let mut T = vec![Vector3::zeros(); n];
        for w in supports.windows(2) {
            let ((a, A), (b, B)) = (w[0], w[1]);
            let T_first = solve_span(p, a, b, &A, &B)?;
            shoot(p, a, b, &A, &T_first, &mut x, &mut T);
        }
        hang_tails(p, &supports, &mut x, &mut T);
        Self::finish(p, x, T, yaws)
    }

    /// The equilibrium given by flat outputs at rest (Lemma 1 / Corollary 1 with every
    /// derivative zero; needs a quadrotor at point n): x_0 (ignored when tethered) and the
    /// tensions `tensions` = [T_1 if tethered without a quadrotor at 0] ++ [T_{k+1} for each
    /// quadrotor k < n, by increasing k]. No solve is needed: T_1 = m̄_0 g e3 when point 0 is
    /// free, T_{i+1} = T_i + m̄_i g e3 past every point without a quadrotor, and
    /// x_i = x_{i−1} + l_i T_i / |T_i|.
    pub fn from_flat_outputs(
        p: &SystemParams,
        x0: &Vector3<f64>,
        tensions: &[Vector3<f64>],
        yaws: &[f64],
    ) -> Result<Self, EquilibriumError> {
        check_counts(p, p.n_q(), yaws.len())?;
        let n = p.n();
        if p.quad_at(n).is_none() {
            return Err(EquilibriumError::EndNotCarried { n });
        }
        let given_first = p.is_tethered() || p.quad_at(0).is_some();
        let expected = usize::from(p.is_tethered() && p.quad_at(0).is_none()) + p.n_q() - 1;
        if tensions.len() != expected {
            return Err(EquilibriumError::Count { field: "tensions", expected, got: tensions.len() });
        }
        for (s, t) in tensions.iter().enumerate() {
            finite(|| format!("tensions[{s}]"), t)?;
        }
        let mut given = tensions.iter();
        let mut x = vec![p.tether().unwrap_or(*x0); n + 1];
        finite(|| "x0".into(), &x[0])?;
        let mut T = vec![Vector3::zeros(); n];
        let weight = |k: usize| Vector3::z() * (p.m_bar()[k] * p.g());
        let mut t = if given_first { *given.next().expect("counted above") } else { weight(0) };
        for i in 1..=n {
            if i > 1 {
                t = if p.quad_at(i - 1).is_some() { *given.next().expect("counted above") } else { t + weight(i - 1) };
            }
            if t.norm() == 0.0 || !t.norm().is_finite() {
                return Err(EquilibriumError::NotFinite { field: format!("T_{i}"), value: t.into() });
            }
            T[i - 1] = t;
            x[i] = x[i - 1] + t.normalize() * p.l(i);
        }
        Self::finish(p, x, T, yaws)
    }

    fn finish(
        p: &SystemParams,
        x: Vec<Vector3<f64>>,
        T: Vec<Vector3<f64>>,
        yaws: &[f64],
    ) -> Result<Self, EquilibriumError> {
        let n = p.n();
        let q: Vec<Vector3<f64>> = T.iter().map(|t| t.normalize()).collect();
        let mut quads = Vec::with_capacity(p.n_q());
        for (j, quad) in p.quads().iter().enumerate() {
            let k = quad.index;
            let below = if k > 0 { T[k - 1] } else { Vector3::zeros() };
            let above = if k < n { T[k] } else { Vector3::zeros() };
            let F = if p.is_tethered() && k == 0 {
                Vector3::z() * (quad.mass * p.g())
            } else {
                Vector3::z() * (p.m_bar()[k] * p.g()) - above + below
            };
            let R =
                attitude_from_thrust(&F, yaws[j]).ok_or(EquilibriumError::NoThrust { index: k, thrust: F.into() })?;
            quads.push(QuadAtRest { index: k, position: x[k], thrust_vector: F, f: F.norm(), R, yaw: yaws[j] });
        }
        Ok(Self { x, q, T, quads })
    }

    /// Its static flat outputs (x_0, tensions in the order of
    /// [`super::map::FlatOutputs::tensions`], yaws).
    pub fn flat_outputs(&self, p: &SystemParams) -> (Vector3<f64>, Vec<Vector3<f64>>, Vec<f64>) {
        let mut tensions = Vec::new();
        if p.is_tethered() && p.quad_at(0).is_none() {
            tensions.push(self.T[0]);
        }
        tensions.extend(p.quads().iter().filter(|q| q.index < p.n()).map(|q| self.T[q.index]));
        (self.x[0], tensions, self.quads.iter().map(|q| q.yaw).collect())
    }

    /// The state at rest in this shape.
    pub fn state(&self, p: &SystemParams) -> State {
        State {
            x0: self.x[0],
            v0: Vector3::zeros(),
            q: self.q.clone(),
            omega: vec![Vector3::zeros(); p.n()],
            R: self.quads.iter().map(|q| q.R).collect(),
            Omega: vec![Vector3::zeros(); p.n_q()],
        }
    }

    /// The inputs that hold it: f_j = |F_j|, M_j = 0.
    pub fn inputs(&self) -> Inputs {
        Inputs { f: self.quads.iter().map(|q| q.f).collect(), M: vec![Vector3::zeros(); self.quads.len()] }
    }

    /// Largest static force imbalance |T_{k+1} − T_k − m̄_k g e3 + F_k| over the points that
    /// are not tethered \[N\].
    pub fn force_residual(&self, p: &SystemParams) -> f64 {
        let n = p.n();
        let mut worst = 0.0_f64;
        for k in 0..=n {
            if k == 0 && p.is_tethered() {
                continue;
            }
            let mut f = -Vector3::z() * (p.m_bar()[k] * p.g());
            if k < n {
                f += self.T[k];
            }
            if k > 0 {
                f -= self.T[k - 1];
            }
            if let Some(j) = p.quad_at(k) {
                f += self.quads[j].thrust_vector;
            }
            worst = worst.max(f.norm());
        }
        worst
    }
}

fn check_counts(p: &SystemParams, positions: usize, yaws: usize) -> Result<(), EquilibriumError> {
    if positions != p.n_q() {
        return Err(EquilibriumError::Count { field: "positions", expected: p.n_q(), got: positions });
    }
    if yaws != p.n_q() {
        return Err(EquilibriumError::Count { field: "yaws", expected: p.n_q(), got: yaws });
    }
    Ok(())
}

fn finite(field: impl FnOnce() -> String, x: &Vector3<f64>) -> Result<(), EquilibriumError> {
    if x.iter().all(|c| c.is_finite()) {
        Ok(())
    } else {
        Err(EquilibriumError::NotFinite { field: field(), value: (*x).into() })
    }
}

/// Writes x_{a+1..b} and T_{a+1..b} of the span a..b shot from x_a = A with first tension
/// `T_first` (= T_{a+1}); interior points add their weight: T_{k+1} = T_k + m̄_k g e3.
fn shoot(
    p: &SystemParams,
    a: usize,
    b: usize,
    A: &Vector3<f64>,
    T_first: &Vector3<f64>,
    x: &mut [Vector3<f64>],
    T: &mut [Vector3<f64>],
) {
    x[a] = *A;
    let mut t = *T_first;
    for i in a + 1..=b {
        T[i - 1] = t;
        x[i] = x[i - 1] + t.normalize() * p.l(i);
        if i < b {
            t += Vector3::z() * (p.m_bar()[i] * p.g());
        }
    }
}

/// End of the span shot with first tension `t`, and d(end)/dt.
fn span_end(p: &SystemParams, a: usize, b: usize, t: &Vector3<f64>) -> (Vector3<f64>, Matrix3<f64>) {
    let mut end = Vector3::zeros();
    let mut jac = Matrix3::zeros();
    let mut t = *t;
    for i in a + 1..=b {
        let s = t.norm();
        let q = t / s;
        end += q * p.l(i);
        jac += (Matrix3::identity() - q * q.transpose()) * (p.l(i) / s);
        if i < b {
            t += Vector3::z() * (p.m_bar()[i] * p.g());
        }
    }
    (end, jac)
}

/// First tension T_{a+1} of the hanging (positive-tension) shape from A (point a) to B
/// (point b): damped Newton on the closure x_b(T) = B.
fn solve_span(
    p: &SystemParams,
    a: usize,
    b: usize,
    A: &Vector3<f64>,
    B: &Vector3<f64>,
) -> Result<Vector3<f64>, EquilibriumError> {
    let d = B - A;
    let distance = d.norm();
    let length: f64 = (a + 1..=b).map(|i| p.l(i)).sum();
    if b == a + 1 {
        return Err(EquilibriumError::SingleLink { from: a, to: b });
    }
    if distance < MIN_SUPPORT_DISTANCE {
        return Err(EquilibriumError::Coincident { from: a, to: b, distance });
    }
    if distance >= MAX_STRETCH * length {
        return Err(EquilibriumError::Unreachable { from: a, to: b, distance, length });
    }
    let target = d;
    let mut t = sag_guess(p, a, b, &d, length);
    let mut r = span_end(p, a, b, &t).0 - target;
    for _ in 0..MAX_ITERATIONS {
        if r.norm() < CLOSURE_TOL {
            return Ok(t);
        }
        let (_, jac) = span_end(p, a, b, &t);
        let Some(step) = jac.lu().solve(&(-r)) else { break };
        // Backtrack until the closure error falls and the tension stays away from zero.
        let mut lambda = 1.0;
        loop {
            let trial = t + step * lambda;
            let r_trial = span_end(p, a, b, &trial).0 - target;
            let usable = trial.iter().all(|c| c.is_finite());
            if usable && r_trial.norm() < r.norm() {
                t = trial;
                r = r_trial;
                break;
            }
            lambda *= 0.5;
            if lambda < 1e-12 {
                return Err(EquilibriumError::NotConverged { from: a, to: b, residual: r.norm() });
            }
        }
    }
    if r.norm() < 10.0 * CLOSURE_TOL {
        return Ok(t);
    }
    Err(EquilibriumError::NotConverged { from: a, to: b, residual: r.norm() })
}

/// Parabolic-sag guess for the first tension of a span: sag s from L ≈ d + 8s²/(3d),
/// horizontal tension H = W d / (8 s), vertical share of the weight W by height difference.
fn sag_guess(p: &SystemParams, a: usize, b: usize, d: &Vector3<f64>, length: f64) -> Vector3<f64> {
    let weight: f64 = (a + 1..b).map(|k| p.m_bar()[k] * p.g()).sum::<f64>().max(1e-6);
    let horizontal = Vector3::new(d.x, d.y, 0.0);
    let dh = horizontal.norm();
    let e_h = if dh > 1e-9 { horizontal / dh } else { Vector3::x() };
    let span = dh.max(1e-3 * length);
    let sag = (3.0 * span * (length - d.norm()).max(1e-6 * length) / 8.0).sqrt();
    let H = weight * span / (8.0 * sag);
    let vertical = -0.5 * weight + H * d.z / span;
    e_h * H + Vector3::z() * vertical
}

/// Ends of the hose beyond the outermost supports hang straight down from them.
fn hang_tails(p: &SystemParams, supports: &[(usize, Vector3<f64>)], x: &mut [Vector3<f64>], T: &mut [Vector3<f64>]) {
    let n = p.n();
    let g = p.g();
    if let Some(&(first, X)) = supports.first() {
        x[first] = X;
        for k in (1..=first).rev() {
            let below: f64 = p.m_bar()[..k].iter().sum();
            T[k - 1] = Vector3::z() * (below * g);
            x[k - 1] = x[k] - Vector3::z() * p.l(k);
        }
    }
    if let Some(&(last, X)) = supports.last() {
        x[last] = X;
        for k in last + 1..=n {
            let beyond: f64 = p.m_bar()[k..].iter().sum();
            T[k - 1] = -Vector3::z() * (beyond * g);
            x[k] = x[k - 1] - Vector3::z() * p.l(k);
        }
    }
}
