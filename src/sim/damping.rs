//! Internal damping of the hose, a property of the plant the paper's model leaves out: a
//! viscous force between neighbouring points opposing their relative velocity,
//! F = c_i (v_i − v_{i−1}) on point i−1 and −F on point i, with c_i = `rate` × the mean of
//! the two lumped masses m̄. Links are rigid, so v_i − v_{i−1} = l_i ω_i × q_i is transverse:
//! the force damps each link's rotation and never a rigid translation of the whole team,
//! sums to zero (internal) and only dissipates (power −Σ c_i |v_i − v_{i−1}|² ≤ 0).
//!
//! Without it, the undamped chain rings for ever once disturbed (the lift-off of a take-off
//! leaves its 3 Hz modes at 2–5 rad/s for the whole flight); a real hose's material and the
//! air damp them in seconds. The estimator and controller keep the paper's undamped model:
//! for them this is an unmodelled, stabilising mismatch.

use nalgebra::Vector3;

use crate::model::{State, SystemParams};

/// The damping the emulated hose has unless told otherwise \[1/s\]: a relative velocity
/// between neighbours decays with a time constant of about 1/(2 × 1.5) s ≈ 0.3 s.
pub const DEFAULT_HOSE_DAMPING: f64 = 1.5;

/// Viscous damping between neighbouring points of the hose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HoseDamping {
    /// Damping per unit mass \[1/s\].
    pub rate: f64,
}

impl HoseDamping {
    /// Adds the damping force on every point (k ∈ {0..n}) at `state` to `out` (resized to
    /// n + 1 points, zeros added, if it is shorter).
    pub fn add_forces(&self, p: &SystemParams, state: &State, out: &mut Vec<Vector3<f64>>) {
        let v = state.velocities(p);
        if out.len() < v.len() {
            out.resize(v.len(), Vector3::zeros());
        }
        let m = p.m_bar();
        for i in 1..v.len() {
            let c = self.rate * 0.5 * (m[i - 1] + m[i]);
            let f = (v[i] - v[i - 1]) * c;
            out[i - 1] += f;
            out[i] -= f;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{QuadrotorSpec, SystemSpec};
    use nalgebra::Matrix3;

    fn system() -> SystemParams {
        let quad = |index| QuadrotorSpec { index, mass: 0.85, inertia: Matrix3::identity() * 0.06 };
        let spec = SystemSpec {
            lengths: vec![0.2; 6],
            masses: vec![0.05; 7],
            quadrotors: vec![quad(0), quad(6)],
            gravity: 9.81,
            tether: None,
        };
        SystemParams::new(spec).unwrap()
    }

    fn swinging(p: &SystemParams) -> State {
        let mut s = State::hanging_straight(p, Vector3::zeros());
        for (i, w) in s.omega.iter_mut().enumerate() {
            *w = Vector3::new(0.3 * i as f64, -0.2, 0.1 * (i % 3) as f64);
            *w -= s.q[i] * s.q[i].dot(w);
        }
        s.v0 = Vector3::new(0.4, -0.1, 0.2);
        s
    }

    #[test]
    fn internal_dissipative_and_blind_to_translation() {
        let p = system();
        let s = swinging(&p);
        let mut f = Vec::new();
        HoseDamping { rate: 2.0 }.add_forces(&p, &s, &mut f);
        let total: Vector3<f64> = f.iter().sum();
        assert!(total.norm() < 1e-12, "internal: {total}");
        let power: f64 = f.iter().zip(s.velocities(&p)).map(|(f, v)| f.dot(&v)).sum();
        assert!(power < 0.0, "dissipates: {power}");
        // A rigid translation: every point at the same velocity, no force.
        let mut still = s.clone();
        still.omega.iter_mut().for_each(|w| *w = Vector3::zeros());
        let mut g = Vec::new();
        HoseDamping { rate: 2.0 }.add_forces(&p, &still, &mut g);
        assert!(g.iter().all(|f| f.norm() < 1e-12));
    }
}
