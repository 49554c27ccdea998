//! The long-hose planner: the flatness walk with its jets closed at a fixed order.
//!
//! Exact flatness (Lemma 1) needs x_0 to order 2n + 2: each link consumes two derivative
//! orders. Past a few tens of links those derivatives lose every digit in double precision
//! (docs/performance.md), and a transition smooth to that order is a steep polynomial (a
//! 5 m move of a 20-link hose in 10 s asks 113 % of a vehicle's thrust). The planner walks
//! the same equations (eq. flatdyn-1..4) with jets of a fixed order K: point k's
//! acceleration ẍ_k needs its jet to order K + 2, and the two top coefficients it lacks are
//! taken from x_0's (at those frequencies the hose moves with its first point: a
//! quasi-static shape with the dynamic correction carried to order K). Holding a formation,
//! the walk is exact at any K; in a move the error falls as (m̄ l / (|T| τ²))^{K/2} for a
//! move of time scale τ.
//!
//! Every planned trajectory carries its dynamics residual ([`dynamics_residual`]): how far
//! the sampled motion's own accelerations are from those the walk balanced the forces with.
//! It is refused when that exceeds a tolerance.
#![allow(non_snake_case)]

pub use super::map::Method;
use super::map::{FlatSample, required_order};
use crate::model::SystemParams;

/// The highest jet order exact flatness is used at: 2n + 2 ≤ 24 (n ≤ 11 for a hose carried
/// at both ends; every scenario of the paper). Beyond it the planner is.
pub const EXACT_MAX_ORDER: usize = 24;

/// The planner's jet order K (x_0 then needs K + 2 derivatives).
pub const CLOSURE_ORDER: usize = 16;

/// The largest dynamics residual a desired motion may carry \[m/s²\]: 0.5 % of g, a
/// twentieth of what a 10 % error in the hose's mass puts on its points (the rehearsals'
/// field-day conditions draw ±10 %, and the LQR flies them). Planning a 5 m move at it
/// (tests/planner.rs): the 10 m hose in 15 s (residual 9e-4), the 30 m one in 30 s (9e-5;
/// 2.3 in 20 s), the 50 m one in 40 s (0.08 in 30 s). The residual falls about as τ^{-K}.
pub const RESIDUAL_TOLERANCE: f64 = 0.05;

impl Method {
    /// The method for system `p`: exact where its order is at most [`EXACT_MAX_ORDER`],
    /// the planner at [`CLOSURE_ORDER`] beyond.
    pub fn for_system(p: &SystemParams) -> Self {
        if required_order(p) <= EXACT_MAX_ORDER { Self::Exact } else { Self::Closed { order: CLOSURE_ORDER } }
    }

    /// The order the flat outputs must carry (x_0; transitions are built this smooth).
    pub fn outputs_order(&self, p: &SystemParams) -> usize {
        match self {
            Self::Exact => required_order(p),
            Self::Closed { order } => order + 2,
        }
    }

    /// A short name: `flatness` or `planner (K = 8)`.
    pub fn describe(&self) -> String {
        match self {
            Self::Exact => "flatness (exact)".into(),
            Self::Closed { order } => format!("planner (closed at order {order})"),
        }
    }
}

/// The order a system's flat outputs are sampled at ([`Method::for_system`]).
pub fn reference_order(p: &SystemParams) -> usize {
    Method::for_system(p).outputs_order(p)
}

/// The dynamics residual of a sampled motion \[m/s²\]: at each of `samples` (consecutive,
/// `h` apart), the largest difference over the hose's points between the acceleration the
/// walk balanced the forces with (`a_k`) and the positions' own second derivative (the
/// five-point difference, error h⁴ x⁽⁶⁾ / 90). The first and last two samples have no
/// stencil; the maximum over the rest is returned, with the time it is at.
pub fn dynamics_residual(samples: &[FlatSample], h: f64) -> (f64, f64) {
    let mut worst = (0.0, samples.first().map_or(0.0, |s| s.t));
    for m in 2..samples.len().saturating_sub(2) {
        let s = &samples[m];
        for k in 0..s.x.len() {
            let x = |d: isize| samples[(m as isize + d) as usize].x[k];
            let fd = (-x(2) + x(1) * 16.0 - x(0) * 30.0 + x(-1) * 16.0 - x(-2)) / (12.0 * h * h);
            let r = (fd - s.a[k]).norm();
            if r.is_nan() || r > worst.0 {
                worst = (r, s.t);
            }
        }
    }
    worst
}
