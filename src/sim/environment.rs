//! What the real plant has and the paper's model leaves out: aerodynamic drag in the wind, a
//! hose that fills with water, and a hose that resists bending. The estimator and controller
//! do not get these terms; they can only estimate what they do to the team. Pure: time and
//! state are arguments. Every term is off by default, so the paper's runs are unchanged.
//!
//! - Cross-flow drag on link i (points i−1, i) at the air velocity relative to its midpoint,
//!   v_r = w − ½(v_{i−1} + v_i), its part normal to the link v⊥ = v_r − (v_r·q_i) q_i:
//!   F_i = ½ ρ C_d d l_i |v⊥| v⊥, half to each end point.
//! - Drag on vehicle j at v_r = w − v_j: rotor drag −k_r (I − b3 b3ᵀ)(−v_r) in the rotor plane
//!   (linear, as blade flapping gives it) plus body drag ½ ρ (C_d A) |v_r| v_r.
//! - Bending at each interior joint k between links a = q_k and b = q_{k+1}: potential
//!   E = κ (1 − a·b) and dissipation ½ c |ḃ − ȧ|², their generalised forces on the points
//!   through a = (x_k − x_{k−1})/l_a, b = (x_{k+1} − x_k)/l_b. Internal: they sum to zero.
//! - Filling: every hose point's mass × a factor rising linearly from 1 to `wet_scale`.

use nalgebra::{Matrix3, Vector3};

use super::wind::Wind;
use crate::model::{State, SystemParams};

/// Drag coefficients (all zero by default: no drag).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aero {
    /// Air density ρ \[kg/m³\].
    pub air_density: f64,
    /// Hose diameter d \[m\].
    pub hose_diameter: f64,
    /// Cross-flow drag coefficient of the hose (a cylinder: about 1.2).
    pub hose_cd: f64,
    /// Rotor drag per vehicle, in the rotor plane \[N s/m\].
    pub rotor_drag: f64,
    /// Body drag area C_d A per vehicle \[m²\].
    pub body_drag_area: f64,
}

impl Default for Aero {
    fn default() -> Self {
        Self { air_density: 1.225, hose_diameter: 0.0, hose_cd: 1.2, rotor_drag: 0.0, body_drag_area: 0.0 }
    }
}

impl Aero {
    /// Whether any drag acts.
    pub fn is_active(&self) -> bool {
        self.hose_diameter * self.hose_cd > 0.0 || self.rotor_drag > 0.0 || self.body_drag_area > 0.0
    }
}

/// Bending stiffness and damping between neighbouring links.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bending {
    /// κ per joint \[N m\] (a continuum EI over a link of length l: κ = EI / l).
    pub stiffness: f64,
    /// c per joint \[N m s\].
    pub damping: f64,
}

/// The hose filling with water.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Filling {
    /// Plant time it starts \[s\].
    pub start: f64,
    /// How long it takes \[s\].
    pub duration: f64,
    /// The hose's mass when full, × its dry (configured) mass.
    pub wet_scale: f64,
}

impl Filling {
    /// The mass factor at `t`.
    pub fn scale_at(&self, t: f64) -> f64 {
        let s = if self.duration > 0.0 { ((t - self.start) / self.duration).clamp(0.0, 1.0) } else { 1.0 };
        let s = if t < self.start { 0.0 } else { s };
        1.0 + (self.wet_scale - 1.0) * s
    }
}

/// Everything of the environment the plant feels.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Environment {
    /// The wind.
    pub wind: Wind,
    /// Drag.
    pub aero: Aero,
    /// Bending of a stiff hose.
    pub bending: Option<Bending>,
    /// Water filling the hose.
    pub filling: Option<Filling>,
}

impl Environment {
    /// Whether it adds any force (filling changes masses, not forces).
    pub fn adds_forces(&self) -> bool {
        self.aero.is_active() || self.bending.is_some()
    }

    /// Adds drag and bending forces on every point (k ∈ {0..n}) at `state`, time `t`, to
    /// `out` (resized to n + 1 points if shorter).
    pub fn add_forces(&self, p: &SystemParams, state: &State, t: f64, out: &mut Vec<Vector3<f64>>) {
        if !self.adds_forces() {
            return;
        }
        let v = state.velocities(p);
        if out.len() < v.len() {
            out.resize(v.len(), Vector3::zeros());
        }
        if self.aero.is_active() {
            self.add_drag(p, state, &v, self.wind.at(t), out);
        }
        if let Some(b) = &self.bending {
            add_bending(b, p, state, out);
        }
    }

    fn add_drag(&self, p: &SystemParams, state: &State, v: &[Vector3<f64>], w: Vector3<f64>, out: &mut [Vector3<f64>]) {
        let a = &self.aero;
        let k_hose = 0.5 * a.air_density * a.hose_cd * a.hose_diameter;
        if k_hose > 0.0 {
            for i in 1..v.len() {
                let q = state.q[i - 1];
                let vr = w - (v[i - 1] + v[i]) * 0.5;
                let normal = vr - q * vr.dot(&q);
                let f = normal * (k_hose * p.l(i) * normal.norm());
                out[i - 1] += f * 0.5;
                out[i] += f * 0.5;
            }
        }
        for (j, quad) in p.quads().iter().enumerate() {
            let vr = w - v[quad.index];
            let b3 = state.R[j].column(2).into_owned();
            let in_plane = (Matrix3::identity() - b3 * b3.transpose()) * vr;
            out[quad.index] += in_plane * a.rotor_drag + vr * (0.5 * a.air_density * a.body_drag_area * vr.norm());
        }
    }
}

/// Adds the bending forces at every interior joint.
fn add_bending(b: &Bending, p: &SystemParams, state: &State, out: &mut [Vector3<f64>]) {
    for k in 1..p.n() {
        let (qa, qb) = (state.q[k - 1], state.q[k]);
        let (la, lb) = (p.l(k), p.l(k + 1));
        let (qa_dot, qb_dot) = (state.omega[k - 1].cross(&qa), state.omega[k].cross(&qb));
        let rel = qb_dot - qa_dot;
        // ∂(E + D)/∂a and ∂/∂b, projected onto each link's normal plane (|a| = |b| = 1).
        let ga = qb * (-b.stiffness) - rel * b.damping;
        let gb = qa * (-b.stiffness) + rel * b.damping;
        let grad_a = (ga - qa * ga.dot(&qa)) / la;
        let grad_b = (gb - qb * gb.dot(&qb)) / lb;
        // x_{k-1} → a → x_k → b → x_{k+1}: ∇E at x_{k−1} = −∇_a/l_a, x_k: ∇_a/l_a − ∇_b/l_b,
        // x_{k+1}: ∇_b/l_b; the force is minus the gradient.
        out[k - 1] += grad_a;
        out[k] += grad_b - grad_a;
        out[k + 1] -= grad_b;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::so3;
    use crate::model::{QuadrotorSpec, SystemSpec};

    fn system() -> SystemParams {
        let quad = |index| QuadrotorSpec { index, mass: 0.85, inertia: Matrix3::identity() * 0.06 };
        SystemParams::new(SystemSpec {
            lengths: vec![0.1; 5],
            masses: vec![0.09; 6],
            quadrotors: vec![quad(0), quad(5)],
            gravity: 9.81,
            tether: None,
        })
        .unwrap()
    }

    fn state(p: &SystemParams, angles: &[f64]) -> State {
        let mut s = State::hanging_straight(p, Vector3::zeros());
        for (i, a) in angles.iter().enumerate() {
            s.q[i] = Vector3::new(a.cos(), 0.0, -a.sin());
        }
        s
    }

    #[test]
    fn drag_is_normal_to_each_link_and_matches_the_formula() {
        let p = system();
        let s = state(&p, &[0.0; 5]); // a straight hose along x, at rest
        let env = Environment {
            wind: Wind { steady: Vector3::new(3.0, 4.0, 0.0), ..Wind::default() },
            aero: Aero { hose_diameter: 0.038, ..Aero::default() },
            ..Environment::default()
        };
        let mut out = Vec::new();
        env.add_forces(&p, &s, 0.0, &mut out);
        // Only the 4 m/s across the hose drags: ½ ρ C_d d l |v⊥| v⊥ over 0.5 m of hose.
        let total: Vector3<f64> = out.iter().sum();
        let expected = 0.5 * 1.225 * 1.2 * 0.038 * 0.5 * 16.0;
        assert!(total.x.abs() < 1e-12 && (total.y - expected).abs() < 1e-12, "{total}");
        // Rotor drag in the rotor plane only (level vehicles: horizontal), body drag along v_r.
        let env = Environment {
            wind: Wind { steady: Vector3::new(2.0, 0.0, 1.0), ..Wind::default() },
            aero: Aero { rotor_drag: 0.3, ..Aero::default() },
            ..Environment::default()
        };
        let mut out = Vec::new();
        let mut s2 = s.clone();
        s2.R = vec![Matrix3::identity(), so3::exp(&Vector3::new(0.0, 0.0, 0.5))];
        env.add_forces(&p, &s2, 0.0, &mut out);
        assert!((out[0] - Vector3::new(0.6, 0.0, 0.0)).norm() < 1e-12 && (out[5] - out[0]).norm() < 1e-12);
    }

    #[test]
    fn bending_forces_are_internal_vanish_when_straight_and_are_minus_the_energy_gradient() {
        let p = system();
        let b = Bending { stiffness: 0.5, damping: 0.0 };
        let env = Environment { bending: Some(b), ..Environment::default() };
        let mut out = Vec::new();
        env.add_forces(&p, &state(&p, &[0.0; 5]), 0.0, &mut out);
        assert!(out.iter().all(|f| f.norm() < 1e-12));
        let angles = [0.3, 0.1, -0.2, 0.05, 0.4];
        let s = state(&p, &angles);
        let mut out = Vec::new();
        env.add_forces(&p, &s, 0.0, &mut out);
        let total: Vector3<f64> = out.iter().sum();
        assert!(total.norm() < 1e-12, "internal: {total}");
        // Virtual work: moving point 2 by δ along z changes links 2 and 3; F·δ = −δE.
        let energy = |x: &[Vector3<f64>]| -> f64 {
            (1..p.n())
                .map(|k| {
                    let a = (x[k] - x[k - 1]).normalize();
                    let c = (x[k + 1] - x[k]).normalize();
                    b.stiffness * (1.0 - a.dot(&c))
                })
                .sum()
        };
        let x = s.positions(&p);
        let h = 1e-6;
        for axis in [Vector3::z(), Vector3::x()] {
            let (mut plus, mut minus) = (x.clone(), x.clone());
            plus[2] += axis * h;
            minus[2] -= axis * h;
            let d_e = (energy(&plus) - energy(&minus)) / (2.0 * h);
            assert!((out[2].dot(&axis) + d_e).abs() < 1e-6 * d_e.abs().max(1.0), "{} vs {}", out[2].dot(&axis), -d_e);
        }
        // Damping only dissipates: the power Σ F·v ≤ 0 for any motion.
        let env = Environment { bending: Some(Bending { stiffness: 0.0, damping: 0.2 }), ..Environment::default() };
        let mut s = s;
        for (i, w) in s.omega.iter_mut().enumerate() {
            *w = Vector3::new(0.0, (i as f64 - 2.0) * 1.3, 0.0);
        }
        s.project_omega();
        let mut out = Vec::new();
        env.add_forces(&p, &s, 0.0, &mut out);
        let power: f64 = out.iter().zip(s.velocities(&p)).map(|(f, v)| f.dot(&v)).sum();
        assert!(power < 0.0, "{power}");
    }

    #[test]
    fn filling_rises_linearly_to_its_wet_scale() {
        let f = Filling { start: 2.0, duration: 10.0, wet_scale: 1.5 };
        assert_eq!(f.scale_at(0.0), 1.0);
        assert!((f.scale_at(7.0) - 1.25).abs() < 1e-12);
        assert_eq!(f.scale_at(20.0), 1.5);
    }
}
