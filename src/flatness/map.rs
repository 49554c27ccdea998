//! The flatness map (Lemma 1, Corollary 1, Appendix B with errata 5 and 6): flat-output
//! jets at time t to every state and input.
//!
//! Flat outputs: x_0 (constant when tethered), the tension vectors `tensions` =
//! [T_1 if point 0 is tethered or carries a quadrotor] ++ [T_{k+1} for each quadrotor k < n,
//! by increasing k], and each quadrotor's yaw ψ_j. Walking the hose from point 0 (eq.
//! flatdyn-1..4, T_0 = 0):
//! - T_1 = m̄_0 (ẍ_0 + g e3) when point 0 is free and carries no quadrotor;
//! - q_i = T_i / |T_i|, x_i = x_{i−1} + l_i q_i;
//! - past a point without quadrotor T_{i+1} = T_i + m̄_i (ẍ_i + g e3);
//! - at quadrotor k: F_k = f_k R_k e3 = m̄_k (ẍ_k + g e3) + T_k − T_{k+1} (T_{n+1} = 0);
//! - R_k from F_k and ψ_k ([`super::attitude_from_thrust`]'s convention), Ω_k = (R_kᵀṘ_k)^∨,
//!   Ω̇_k = (R_kᵀR̈_k − Ω_k^× Ω_k^×)^∨, M_k = J Ω̇_k + Ω_k × J Ω_k.
//!
//! Each link consumes two derivative orders and each quadrotor's moment two more, so the
//! flat outputs must carry [`required_order`] derivatives.
#![allow(non_snake_case)]

use nalgebra::{Matrix3, Vector3};
use thiserror::Error;

use crate::math::jet::{Jet, Jet3};
use crate::math::so3::vee;
use crate::model::{Accelerations, Inputs, State, SystemParams};

/// How the desired states and inputs are computed from the flat outputs (which one a
/// system uses, and why: [`super::closure`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, utoipa::ToSchema)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Method {
    /// Exact flatness: jets of order [`required_order`].
    Exact,
    /// The long-hose planner: jets of order `order`, closed by x_0's top coefficients.
    Closed {
        /// K.
        order: usize,
    },
}

/// `x` truncated to `order` (unchanged if lower).
fn truncate(x: &Jet3, order: usize) -> Jet3 {
    let c = x.coefficients();
    Jet3::from_coefficients(c[..c.len().min(order + 1)].to_vec())
}

/// `x` to exactly `order`: its own coefficients, then `top`'s where it has none (zero where
/// neither has).
fn complete(x: &Jet3, top: &Jet3, order: usize) -> Jet3 {
    let (own, theirs) = (x.coefficients(), top.coefficients());
    Jet3::from_coefficients(
        (0..=order).map(|k| own.get(k).or_else(|| theirs.get(k)).copied().unwrap_or_else(Vector3::zeros)).collect(),
    )
}

/// Why the flat outputs do not define a state.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum FlatnessError {
    /// Lemma 1 needs a quadrotor at point n.
    #[error("flatness needs a quadrotor at the end of the hose (point {n})")]
    EndNotCarried {
        /// Number of links.
        n: usize,
    },
    /// Wrong number of tension or yaw outputs.
    #[error("{field}: expected {expected} flat outputs, got {got}")]
    Count {
        /// `tensions` or `yaws`.
        field: &'static str,
        /// Needed.
        expected: usize,
        /// Given.
        got: usize,
    },
    /// The flat outputs carry too few derivatives.
    #[error("flat outputs of order {got} given; this hose needs order {needed} (2 per link + 2 per moment)")]
    OrderTooLow {
        /// Order needed.
        needed: usize,
        /// Order given.
        got: usize,
    },
    /// A tension or a thrust vanished (a slack link, a quadrotor in free fall), or the thrust
    /// is parallel to the yaw heading: the map is singular there.
    #[error("singular at {what}")]
    Singular {
        /// Where, e.g. `T_3` or `quadrotor at point 10`.
        what: String,
    },
}

/// Flat outputs as jets at one time.
#[derive(Debug, Clone)]
pub struct FlatOutputs {
    /// x_0 (ignored when tethered).
    pub x0: Jet3,
    /// See the module documentation for the order.
    pub tensions: Vec<Jet3>,
    /// ψ_j per quadrotor \[rad\].
    pub yaws: Vec<Jet>,
}

/// One quadrotor's desired state and inputs.
#[derive(Debug, Clone, PartialEq)]
pub struct QuadFlat {
    /// Attachment point.
    pub index: usize,
    /// Thrust vector F = f R e3 \[N\].
    pub thrust_vector: Vector3<f64>,
    /// f \[N\].
    pub f: f64,
    /// ḟ \[N/s\].
    pub f_dot: f64,
    /// R.
    pub R: Matrix3<f64>,
    /// Ω \[rad/s\].
    pub Omega: Vector3<f64>,
    /// Ω̇ \[rad/s²\].
    pub Omega_dot: Vector3<f64>,
    /// M \[N m\].
    pub M: Vector3<f64>,
}

/// Every state and input at one time.
#[derive(Debug, Clone, PartialEq)]
pub struct FlatSample {
    /// Time \[s\].
    pub t: f64,
    /// x_k, v_k, a_k for k ∈ {0..n}.
    pub x: Vec<Vector3<f64>>,
    /// Point velocities.
    pub v: Vec<Vector3<f64>>,
    /// Point accelerations.
    pub a: Vec<Vector3<f64>>,
    /// q_i, `[i − 1]`.
    pub q: Vec<Vector3<f64>>,
    /// ω_i = q_i × q̇_i.
    pub omega: Vec<Vector3<f64>>,
    /// ω̇_i = q_i × q̈_i.
    pub omega_dot: Vec<Vector3<f64>>,
    /// T_i (force link i exerts on point i − 1).
    pub T: Vec<Vector3<f64>>,
    /// Quadrotors in the order of [`SystemParams::quads`].
    pub quads: Vec<QuadFlat>,
}

/// Whether T_1 is a flat output (tethered, or a quadrotor at point 0).
pub fn first_tension_is_output(p: &SystemParams) -> bool {
    p.is_tethered() || p.quad_at(0).is_some()
}

/// The point k of each tension flat output T_{k+1}, in their order.
pub fn tension_starts(p: &SystemParams) -> Vec<usize> {
    let mut starts = Vec::new();
    if p.is_tethered() && p.quad_at(0).is_none() {
        starts.push(0);
    }
    starts.extend(p.quads().iter().map(|q| q.index).filter(|&k| k < p.n()));
    starts
}

/// Number of tension flat outputs.
pub fn tension_count(p: &SystemParams) -> usize {
    tension_starts(p).len()
}

/// The jet order the flat outputs need: 2n + 2 when T_1 is a flat output, 2n + 4 when it
/// comes from ẍ_0 (errata 6).
pub fn required_order(p: &SystemParams) -> usize {
    2 * p.n() + if first_tension_is_output(p) { 2 } else { 4 }
}

fn singular(what: impl Into<String>) -> FlatnessError {
    FlatnessError::Singular { what: what.into() }
}

/// m̄ (ẍ + g e3) as a jet.
fn weight_plus_inertia(p: &SystemParams, k: usize, x: &Jet3) -> Jet3 {
    x.differentiate().differentiate().offset(&(Vector3::z() * p.g())).scale(p.m_bar()[k])
}

/// Evaluates the flatness map at time `t` (exactly: the jets carry [`required_order`]).
pub fn flat_sample(p: &SystemParams, t: f64, y: &FlatOutputs) -> Result<FlatSample, FlatnessError> {
    walk(p, t, y, Method::Exact)
}

/// Evaluates the map at time `t` by `method`: exactly, or by the long-hose planner's
/// closure ([`Method::Closed`]).
pub fn sample_by(p: &SystemParams, t: f64, y: &FlatOutputs, method: Method) -> Result<FlatSample, FlatnessError> {
    walk(p, t, y, method)
}

fn walk(p: &SystemParams, t: f64, y: &FlatOutputs, method: Method) -> Result<FlatSample, FlatnessError> {
    let n = p.n();
    if p.quad_at(n).is_none() {
        return Err(FlatnessError::EndNotCarried { n });
    }
    let expected = tension_count(p);
    if y.tensions.len() != expected {
        return Err(FlatnessError::Count { field: "tensions", expected, got: y.tensions.len() });
    }
    if y.yaws.len() != p.n_q() {
        return Err(FlatnessError::Count { field: "yaws", expected: p.n_q(), got: y.yaws.len() });
    }
    let (needed, got) = match method {
        Method::Exact => (
            required_order(p),
            y.tensions.iter().map(Jet3::order).chain(std::iter::once(y.x0.order())).min().unwrap_or(0),
        ),
        Method::Closed { order } => {
            let tensions = y.tensions.iter().map(Jet3::order).min().unwrap_or(usize::MAX);
            (order + 2, y.x0.order().min(tensions.saturating_add(2)))
        }
    };
    if got < needed || y.yaws.iter().any(|j| j.order() < 2) {
        return Err(FlatnessError::OrderTooLow { needed, got });
    }
    let x0 = match p.tether() {
        Some(anchor) => Jet3::constant(anchor, y.x0.order()),
        None => y.x0.clone(),
    };
    let x0 = match method {
        Method::Exact => x0,
        Method::Closed { order } => truncate(&x0, order + 2),
    };
    let x0_top = x0.clone();
    // What each point's acceleration is computed from: its own jet (exact), or its jet
    // completed to order K + 2 by x_0's top coefficients (the closure).
    fn completed<'a>(x: &'a Jet3, top: &Jet3, method: Method) -> std::borrow::Cow<'a, Jet3> {
        match method {
            Method::Exact => std::borrow::Cow::Borrowed(x),
            Method::Closed { order } => std::borrow::Cow::Owned(complete(x, top, order + 2)),
        }
    }
    let mut given = y.tensions.iter().map(|T| match method {
        Method::Exact => T.clone(),
        Method::Closed { order } => truncate(T, order),
    });
    let mut xs: Vec<Jet3> = vec![x0];
    let mut Ts: Vec<Jet3> = Vec::with_capacity(n);
    let mut qs: Vec<Jet3> = Vec::with_capacity(n);
    let mut forces: Vec<Jet3> = Vec::with_capacity(p.n_q());
    for k in 0..=n {
        let below = if k > 0 { Some(&Ts[k - 1]) } else { None };
        let next = if k == n {
            None
        } else if p.quad_at(k).is_some() || (k == 0 && p.is_tethered()) {
            Some(given.next().expect("counted above"))
        } else {
            let w = weight_plus_inertia(p, k, &completed(&xs[k], &x0_top, method));
            Some(match below {
                Some(b) => &w + b,
                None => w,
            })
        };
        if p.quad_at(k).is_some() {
            let mut F = weight_plus_inertia(p, k, &completed(&xs[k], &x0_top, method));
            if let Some(b) = below {
                F = &F + b;
            }
            if let Some(t) = &next {
                F = &F - t;
            }
            forces.push(F);
        }
        if let Some(T) = next {
            let q = T.normalize().ok_or_else(|| singular(format!("T_{} = 0", k + 1)))?;
            xs.push(&xs[k] + &q.scale(p.l(k + 1)));
            Ts.push(T);
            qs.push(q);
        }
    }
    let quads = p
        .quads()
        .iter()
        .zip(&forces)
        .zip(&y.yaws)
        .map(|((quad, F), yaw)| quad_flat(p, quad.index, F, yaw, &quad.J))
        .collect::<Result<Vec<_>, _>>()?;
    let omega_of = |q: &Jet3, k: usize| q.value().cross(&q.derivative(k));
    Ok(FlatSample {
        t,
        x: xs.iter().map(Jet3::value).collect(),
        v: xs.iter().map(|x| x.derivative(1)).collect(),
        a: xs.iter().map(|x| x.derivative(2)).collect(),
        q: qs.iter().map(Jet3::value).collect(),
        omega: qs.iter().map(|q| omega_of(q, 1)).collect(),
        omega_dot: qs.iter().map(|q| omega_of(q, 2)).collect(),
        T: Ts.iter().map(Jet3::value).collect(),
        quads,
    })
}

/// Attitude, rates and moment of a quadrotor from its thrust-vector jet and yaw jet
/// (Mellinger & Kumar 2011).
fn quad_flat(
    _p: &SystemParams,
    index: usize,
    F: &Jet3,
    yaw: &Jet,
    J: &Matrix3<f64>,
) -> Result<QuadFlat, FlatnessError> {
    let what = || format!("quadrotor at point {index}");
    let F = Jet3::from_coefficients(F.coefficients()[..=2.min(F.order())].to_vec());
    if F.order() < 2 {
        return Err(FlatnessError::OrderTooLow { needed: 2, got: F.order() });
    }
    let f = F.norm().ok_or_else(|| singular(format!("{} (zero thrust)", what())))?;
    let b3 = F.mul_scalar(&f.recip().ok_or_else(|| singular(what()))?);
    let (s, c) = yaw.truncate(2).sin_cos();
    let x_c = Jet3::from_components(&c, &s, &Jet::constant(0.0, 2));
    let b2 = b3.cross(&x_c).normalize().ok_or_else(|| singular(format!("{} (thrust along the heading)", what())))?;
    let b1 = b2.cross(&b3);
    let R_k = |k: usize| Matrix3::from_columns(&[b1.derivative(k), b2.derivative(k), b3.derivative(k)]);
    let (R, R_dot, R_ddot) = (R_k(0), R_k(1), R_k(2));
    let W_hat = R.transpose() * R_dot;
    let Omega = vee(&W_hat);
    let Omega_dot = vee(&(R.transpose() * R_ddot - W_hat * W_hat));
    let M = J * Omega_dot + Omega.cross(&(J * Omega));
    Ok(QuadFlat { index, thrust_vector: F.value(), f: f.value(), f_dot: f.derivative(1), R, Omega, Omega_dot, M })
}

impl FlatSample {
    /// The model state.
    pub fn state(&self) -> State {
        State {
            x0: self.x[0],
            v0: self.v[0],
            q: self.q.clone(),
            omega: self.omega.clone(),
            R: self.quads.iter().map(|q| q.R).collect(),
            Omega: self.quads.iter().map(|q| q.Omega).collect(),
        }
    }

    /// The feed-forward inputs (f_j, M_j).
    pub fn inputs(&self) -> Inputs {
        Inputs { f: self.quads.iter().map(|q| q.f).collect(), M: self.quads.iter().map(|q| q.M).collect() }
    }

    /// The accelerations the dynamics must reproduce.
    pub fn accelerations(&self) -> Accelerations {
        Accelerations {
            v0_dot: self.a[0],
            omega_dot: self.omega_dot.clone(),
            Omega_dot: self.quads.iter().map(|q| q.Omega_dot).collect(),
        }
    }
}
