//! Flat-output trajectories: scalar signals of time evaluated as jets, composed into the
//! flat outputs (x_0, tensions, yaws) of a whole team.
//!
//! Every signal knows its smoothness (how many derivatives are continuous), so a trajectory
//! that the flatness map cannot differentiate often enough is rejected up front.

use nalgebra::Vector3;
use thiserror::Error;

use super::Equilibrium;
use super::closure::Method;
use super::map::{FlatOutputs, FlatSample, FlatnessError, sample_by, tension_count, tension_starts};
use crate::math::jet::{Jet, Jet3};
use crate::model::SystemParams;

/// Relative tolerance of the continuity check at polynomial knots.
const KNOT_TOLERANCE: f64 = 1e-9;

/// How a transition from one value to another is shaped in normalised time τ ∈ [0, 1].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TransitionShape {
    /// s(τ) = τ^{r+1} Σ_{k=0..r} C(r+k, k)(1 − τ)^k: degree 2r + 1, derivatives 1..r zero at
    /// both ends (smoothness r).
    Polynomial {
        /// r.
        smoothness: usize,
    },
    /// s(τ) = φ(τ)/(φ(τ) + φ(1 − τ)), φ(τ) = exp(−1/τ): a Gevrey-class step, every
    /// derivative zero at both ends.
    Gevrey,
}

/// One polynomial piece on [start, next start): Σ c_k (t − start)^k.
#[derive(Debug, Clone, PartialEq)]
pub struct Piece {
    /// Where it starts \[s\].
    pub start: f64,
    /// Coefficients c_0, c_1, … in local time.
    pub coefficients: Vec<f64>,
}

/// A scalar signal of time.
#[derive(Debug, Clone, PartialEq)]
pub enum Signal {
    /// A constant.
    Constant(f64),
    /// a sin(2π f t + φ).
    Sine {
        /// a.
        amplitude: f64,
        /// f \[Hz\].
        frequency: f64,
        /// φ \[rad\].
        phase: f64,
    },
    /// A move from `from` to `to` during [start, start + duration].
    Transition {
        /// Value before.
        from: f64,
        /// Value after.
        to: f64,
        /// Start \[s\].
        start: f64,
        /// Duration \[s\] (> 0).
        duration: f64,
        /// Shape.
        shape: TransitionShape,
    },
    /// Polynomial pieces with increasing starts (the first extends backwards, the last
    /// forwards).
    Piecewise(Vec<Piece>),
    /// A sum.
    Sum(Vec<Signal>),
    /// A product (a trajectory faded in and out by an envelope).
    Product(Vec<Signal>),
}

/// Smoothness of a signal: the number of continuous derivatives (`usize::MAX` = C^∞).
pub type Smoothness = usize;

/// An unusable trajectory.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum TrajectoryError {
    /// Not smooth enough for the flatness map.
    #[error("{field}: only {got} continuous derivatives, the flatness map of this hose needs {needed}")]
    NotSmooth {
        /// The signal.
        field: String,
        /// Its smoothness.
        got: usize,
        /// Needed.
        needed: usize,
    },
    /// A malformed signal.
    #[error("{field}: {reason}")]
    Invalid {
        /// The signal.
        field: String,
        /// What is wrong.
        reason: String,
    },
    /// Wrong number of outputs.
    #[error("{field}: expected {expected} signals, got {got}")]
    Count {
        /// The field.
        field: &'static str,
        /// Needed.
        expected: usize,
        /// Given.
        got: usize,
    },
    /// The flatness map is singular along it.
    #[error("at t = {t} s: {error}")]
    Flatness {
        /// Where.
        t: f64,
        /// Why.
        error: FlatnessError,
    },
}

fn binomial(n: usize, k: usize) -> f64 {
    (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
}

impl TransitionShape {
    fn smoothness(&self) -> Smoothness {
        match self {
            Self::Polynomial { smoothness } => *smoothness,
            Self::Gevrey => usize::MAX,
        }
    }

    /// s(τ) as a jet, τ given as a jet with value in (0, 1).
    fn step(&self, tau: &Jet) -> Jet {
        match *self {
            Self::Polynomial { smoothness: r } => {
                let one_minus = (-tau).offset(1.0);
                let mut sum = Jet::constant(0.0, tau.order());
                let mut power = Jet::constant(1.0, tau.order());
                for k in 0..=r {
                    sum = &sum + &power.scale(binomial(r + k, k));
                    power = &power * &one_minus;
                }
                let mut lead = Jet::constant(1.0, tau.order());
                for _ in 0..=r {
                    lead = &lead * tau;
                }
                &lead * &sum
            }
            Self::Gevrey => {
                let phi = |x: &Jet| -> Jet {
                    // exp(−1/x) underflows to zero (with all its derivatives) below this.
                    if x.value() <= 1.0 / 700.0 {
                        Jet::constant(0.0, x.order())
                    } else {
                        x.recip().expect("x > 0").scale(-1.0).exp()
                    }
                };
                let (a, b) = (phi(tau), phi(&(-tau).offset(1.0)));
                a.div(&(&a + &b)).expect("φ(τ) + φ(1 − τ) > 0 on [0, 1]")
            }
        }
    }
}

impl Signal {
    /// The signal's jet at time `t`, of order `order`.
    pub fn jet(&self, t: f64, order: usize) -> Jet {
        match self {
            Self::Constant(c) => Jet::constant(*c, order),
            Self::Sine { amplitude, frequency, phase } => {
                let w = 2.0 * std::f64::consts::PI * frequency;
                Jet::variable(t, order).scale(w).offset(*phase).sin().scale(*amplitude)
            }
            Self::Transition { from, to, start, duration, shape } => {
                let tau = (t - start) / duration;
                if tau <= 0.0 {
                    Jet::constant(*from, order)
                } else if tau >= 1.0 {
                    Jet::constant(*to, order)
                } else {
                    let tau = Jet::variable(tau, order);
                    // d/dt = (1/duration) d/dτ: rescale the coefficients.
                    let s = shape.step(&tau);
                    let c: Vec<f64> =
                        s.coefficients().iter().enumerate().map(|(k, c)| c / duration.powi(k as i32)).collect();
                    Jet::from_coefficients(c).scale(to - from).offset(*from)
                }
            }
            Self::Piecewise(pieces) => {
                let piece = pieces.iter().rev().find(|p| t >= p.start).unwrap_or(&pieces[0]);
                let tau = Jet::variable(t - piece.start, order);
                // Horner on the jet of local time.
                let mut acc = Jet::constant(0.0, order);
                for c in piece.coefficients.iter().rev() {
                    acc = (&acc * &tau).offset(*c);
                }
                acc
            }
            Self::Sum(terms) => terms.iter().fold(Jet::constant(0.0, order), |acc, s| &acc + &s.jet(t, order)),
            Self::Product(factors) => factors.iter().fold(Jet::constant(1.0, order), |acc, s| &acc * &s.jet(t, order)),
        }
    }

    /// Continuous derivatives, and structural errors (`field` names the signal in errors).
    pub fn smoothness(&self, field: &str) -> Result<Smoothness, TrajectoryError> {
        let invalid = |reason: String| TrajectoryError::Invalid { field: field.to_string(), reason };
        match self {
            Self::Constant(c) if c.is_finite() => Ok(usize::MAX),
            Self::Sine { amplitude, frequency, phase }
                if [amplitude, frequency, phase].iter().all(|v| v.is_finite()) =>
            {
                Ok(usize::MAX)
            }
            Self::Transition { from, to, start, duration, shape } => {
                if !(duration.is_finite() && *duration > 0.0) {
                    return Err(invalid(format!("duration = {duration}: must be finite and > 0")));
                }
                if ![from, to, start].iter().all(|v| v.is_finite()) {
                    return Err(invalid("from, to and start must be finite".into()));
                }
                Ok(shape.smoothness())
            }
            Self::Piecewise(pieces) => piecewise_smoothness(pieces).map_err(invalid),
            Self::Sum(terms) | Self::Product(terms) => {
                terms.iter().try_fold(usize::MAX, |m, s| Ok(m.min(s.smoothness(field)?)))
            }
            _ => Err(invalid("every number must be finite".into())),
        }
    }
}

/// The number of derivatives that match at every knot.
fn piecewise_smoothness(pieces: &[Piece]) -> Result<Smoothness, String> {
    if pieces.is_empty() || pieces.iter().any(|p| p.coefficients.is_empty()) {
        return Err("needs at least one piece, each with coefficients".into());
    }
    if pieces.iter().any(|p| !p.start.is_finite() || p.coefficients.iter().any(|c| !c.is_finite())) {
        return Err("every number must be finite".into());
    }
    if pieces.windows(2).any(|w| w[1].start <= w[0].start) {
        return Err("piece starts must increase".into());
    }
    let mut smooth = usize::MAX;
    for w in pieces.windows(2) {
        let degree = w[0].coefficients.len().max(w[1].coefficients.len());
        let here = Signal::Piecewise(vec![w[0].clone()]).jet(w[1].start, degree);
        let next = Signal::Piecewise(vec![w[1].clone()]).jet(w[1].start, degree);
        let mut k = 0;
        while k <= degree {
            let (a, b) = (here.derivative(k), next.derivative(k));
            if (a - b).abs() > KNOT_TOLERANCE * a.abs().max(b.abs()).max(1.0) {
                break;
            }
            k += 1;
        }
        // k derivatives (0..k−1) match: smoothness k − 1 (C^{k−1}); a jump in value is C^{-1}.
        smooth = smooth.min(if k > degree { usize::MAX } else { k.saturating_sub(1) });
        if k == 0 {
            return Err(format!("jumps at t = {} s", w[1].start));
        }
    }
    Ok(smooth)
}

/// A 3-vector signal.
#[derive(Debug, Clone, PartialEq)]
pub struct VectorSignal(pub [Signal; 3]);

impl VectorSignal {
    /// A constant vector.
    pub fn constant(v: Vector3<f64>) -> Self {
        Self([Signal::Constant(v.x), Signal::Constant(v.y), Signal::Constant(v.z)])
    }
    /// The jet at `t`.
    pub fn jet(&self, t: f64, order: usize) -> Jet3 {
        let [x, y, z] = &self.0;
        Jet3::from_components(&x.jet(t, order), &y.jet(t, order), &z.jet(t, order))
    }
    /// Errors unless every axis has `needed` continuous derivatives.
    fn require(&self, field: &str, needed: usize) -> Result<(), TrajectoryError> {
        for (axis, s) in ["x", "y", "z"].iter().zip(&self.0) {
            let field = format!("{field}.{axis}");
            let got = s.smoothness(&field)?;
            if got < needed {
                return Err(TrajectoryError::NotSmooth { field, got, needed });
            }
        }
        Ok(())
    }
}

/// Flat outputs of a team as signals: x_0, the tensions (order of
/// [`FlatOutputs::tensions`]), yaws.
#[derive(Debug, Clone, PartialEq)]
pub struct FlatTrajectory {
    /// x_0(t).
    pub x0: VectorSignal,
    /// Tension flat outputs.
    pub tensions: Vec<VectorSignal>,
    /// ψ_j(t).
    pub yaws: Vec<Signal>,
}

impl FlatTrajectory {
    /// Holding an equilibrium.
    pub fn hold(p: &SystemParams, eq: &Equilibrium) -> Self {
        let (x0, tensions, yaws) = eq.flat_outputs(p);
        Self {
            x0: VectorSignal::constant(x0),
            tensions: tensions.into_iter().map(VectorSignal::constant).collect(),
            yaws: yaws.into_iter().map(Signal::Constant).collect(),
        }
    }

    /// Moving from equilibrium `a` to `b` during [start, start + duration], every flat output
    /// along the same transition `shape`.
    pub fn transition(
        p: &SystemParams,
        a: &Equilibrium,
        b: &Equilibrium,
        start: f64,
        duration: f64,
        shape: TransitionShape,
    ) -> Self {
        let ((xa, ta, ya), (xb, tb, yb)) = (a.flat_outputs(p), b.flat_outputs(p));
        let mv = |from: f64, to: f64| Signal::Transition { from, to, start, duration, shape };
        let mv3 = |u: Vector3<f64>, v: Vector3<f64>| VectorSignal([mv(u.x, v.x), mv(u.y, v.y), mv(u.z, v.z)]);
        Self {
            x0: mv3(xa, xb),
            tensions: ta.iter().zip(&tb).map(|(u, v)| mv3(*u, *v)).collect(),
            yaws: ya.iter().zip(&yb).map(|(u, v)| mv(*u, *v)).collect(),
        }
    }

    /// The paper's trajectory: x_0 = [a_x(1 − cos 2πf_1t), a_y sin 2πf_2t, a_z cos 2πf_3t],
    /// constant T_1 (two quadrotors at the ends), ψ ≡ 0.
    pub fn paper(a: [f64; 3], f: [f64; 3], tension: Vector3<f64>) -> Self {
        let half_pi = std::f64::consts::FRAC_PI_2;
        let sine = |amplitude, frequency, phase| Signal::Sine { amplitude, frequency, phase };
        Self {
            x0: VectorSignal([
                Signal::Sum(vec![Signal::Constant(a[0]), sine(-a[0], f[0], half_pi)]),
                sine(a[1], f[1], 0.0),
                sine(a[2], f[2], half_pi),
            ]),
            tensions: vec![VectorSignal::constant(tension)],
            yaws: vec![Signal::Constant(0.0), Signal::Constant(0.0)],
        }
    }

    /// Whether every flat output is constant (a setpoint).
    pub fn is_constant(&self) -> bool {
        let c = |s: &Signal| matches!(s, Signal::Constant(_));
        self.x0.0.iter().all(c) && self.tensions.iter().all(|t| t.0.iter().all(c)) && self.yaws.iter().all(c)
    }

    /// Checks counts and smoothness against the system.
    pub fn validate(&self, p: &SystemParams) -> Result<(), TrajectoryError> {
        let expected = tension_count(p);
        if self.tensions.len() != expected {
            return Err(TrajectoryError::Count { field: "tensions", expected, got: self.tensions.len() });
        }
        if self.yaws.len() != p.n_q() {
            return Err(TrajectoryError::Count { field: "yaws", expected: p.n_q(), got: self.yaws.len() });
        }
        let method = Method::for_system(p);
        if !p.is_tethered() {
            self.x0.require("x0", method.outputs_order(p))?;
        }
        for (i, (t, k)) in self.tensions.iter().zip(tension_starts(p)).enumerate() {
            // T_{k+1} feeds the n − k links after it (Remark after Lemma 1); the planner
            // differentiates no tension.
            let needed = match method {
                Method::Exact => 2 * (p.n() - k) + 2,
                Method::Closed { order } => order.min(2 * (p.n() - k) + 2),
            };
            t.require(&format!("tensions[{i}]"), needed)?;
        }
        for (j, y) in self.yaws.iter().enumerate() {
            let field = format!("yaws[{j}]");
            let got = y.smoothness(&field)?;
            if got < 2 {
                return Err(TrajectoryError::NotSmooth { field, got, needed: 2 });
            }
        }
        Ok(())
    }

    /// The flat-output jets at `t`, of the order `p`'s method needs ([`Method::for_system`]).
    pub fn outputs(&self, p: &SystemParams, t: f64) -> FlatOutputs {
        let order = Method::for_system(p).outputs_order(p);
        FlatOutputs {
            x0: self.x0.jet(t, order),
            tensions: self.tensions.iter().map(|s| s.jet(t, order)).collect(),
            yaws: self.yaws.iter().map(|s| s.jet(t, 2)).collect(),
        }
    }

    /// Every state and input at `t`: by exact flatness, or by the long-hose planner where
    /// the hose needs more derivatives than double precision keeps ([`Method::for_system`]).
    pub fn sample(&self, p: &SystemParams, t: f64) -> Result<FlatSample, TrajectoryError> {
        self.sample_by(p, t, Method::for_system(p))
    }

    /// Every state and input at `t` by `method`.
    pub fn sample_by(&self, p: &SystemParams, t: f64, method: Method) -> Result<FlatSample, TrajectoryError> {
        let order = method.outputs_order(p);
        let y = FlatOutputs {
            x0: self.x0.jet(t, order),
            tensions: self.tensions.iter().map(|s| s.jet(t, order)).collect(),
            yaws: self.yaws.iter().map(|s| s.jet(t, 2)).collect(),
        };
        sample_by(p, t, &y, method).map_err(|error| TrajectoryError::Flatness { t, error })
    }
}

/// A trajectory as controllers read it: the desired sample at any time, computed once when
/// the trajectory is constant.
#[derive(Debug, Clone)]
pub struct Desired {
    trajectory: FlatTrajectory,
    fixed: Option<FlatSample>,
}

impl Desired {
    /// Wraps a validated trajectory of `p`.
    pub fn new(p: &SystemParams, trajectory: &FlatTrajectory) -> Self {
        let fixed = if trajectory.is_constant() { trajectory.sample(p, 0.0).ok() } else { None };
        Self { trajectory: trajectory.clone(), fixed }
    }
    /// The trajectory.
    pub fn trajectory(&self) -> &FlatTrajectory {
        &self.trajectory
    }
    /// The desired sample at `t` (`None` where the flatness map is singular).
    pub fn at(&self, p: &SystemParams, t: f64) -> Option<std::borrow::Cow<'_, FlatSample>> {
        match &self.fixed {
            Some(d) => Some(std::borrow::Cow::Borrowed(d)),
            None => self.trajectory.sample(p, t).ok().map(std::borrow::Cow::Owned),
        }
    }
}
