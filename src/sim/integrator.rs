//! A geometric integrator on R³ × (TS²)ⁿ × (SO(3) × R³)^{n_Q}: the 4th-order
//! Runge–Kutta–Munthe-Kaas method (RKMK4; Munthe-Kaas 1999; Hairer, Lubich & Wanner, GNI
//! §IV.8).
//!
//! Link directions move by the action of SO(3) on S², q ← exp(Θ^×) q with Θ̇ = dexp⁻¹_Θ(ω);
//! attitudes by right translation, R ← R exp(Θ^×) with Θ̇ = dexp⁻¹_{−Θ}(Ω). So |q_i| = 1 and
//! R_j ∈ SO(3) hold to round-off by construction. The velocity-like parts (x_0, v_0, ω_i,
//! Ω_j) follow classical RK4 with the same stages; at the end of each step ω_i is projected
//! onto the tangent plane of q_i, removing the O(h⁵) drift of q_i·ω_i (the exact flow keeps
//! it zero), which leaves the order unchanged. Order 4, fixed step; inputs are held over a
//! step (zero-order hold), while the thrust direction R_j e3 moves with the stages.
#![allow(non_snake_case)]

use nalgebra::Vector3;

use crate::math::so3;
use crate::model::{Accelerations, Dynamics, Inputs, Solve, State, SystemParams, point_forces};

/// The design order of [`Rkmk4`].
pub const ORDER: u32 = 4;

/// Inputs as a function of time and state, evaluated at every Runge–Kutta stage: a
/// continuous-time control law or a time-varying feed-forward. (Constant inputs over a step,
/// as a sampled controller applies them, use [`Rkmk4::step`].)
pub trait InputLaw {
    /// Writes the inputs at time `t` and state `state` into `out`.
    fn inputs(&mut self, t: f64, state: &State, out: &mut Inputs);
}

impl<F: FnMut(f64, &State, &mut Inputs)> InputLaw for F {
    fn inputs(&mut self, t: f64, state: &State, out: &mut Inputs) {
        self(t, state, out)
    }
}

/// Stage derivative in the Lie-algebra coordinates of RKMK.
#[derive(Debug, Clone)]
struct StageDerivative {
    x0: Vector3<f64>,
    v0: Vector3<f64>,
    q: Vec<Vector3<f64>>,
    omega: Vec<Vector3<f64>>,
    R: Vec<Vector3<f64>>,
    Omega: Vec<Vector3<f64>>,
}

impl StageDerivative {
    fn zeros(p: &SystemParams) -> Self {
        let (n, nq) = (p.n(), p.n_q());
        Self {
            x0: Vector3::zeros(),
            v0: Vector3::zeros(),
            q: vec![Vector3::zeros(); n],
            omega: vec![Vector3::zeros(); n],
            R: vec![Vector3::zeros(); nq],
            Omega: vec![Vector3::zeros(); nq],
        }
    }
}

/// RKMK4 with its workspace; generic over the dynamics formulation.
#[derive(Debug, Clone)]
pub struct Rkmk4<D> {
    dynamics: D,
    k: [StageDerivative; 4],
    stage: State,
    u: Vec<Vector3<f64>>,
    acc: Accelerations,
    theta_q: Vec<Vector3<f64>>,
    theta_R: Vec<Vector3<f64>>,
    stage_inputs: Inputs,
}

/// Stage weights: stage s is evaluated at Θ = h·C[s]·k_{s−1} (classical RK4 tableau).
const C: [f64; 4] = [0.0, 0.5, 0.5, 1.0];
const B: [f64; 4] = [1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0];

impl<D: Dynamics> Rkmk4<D> {
    /// An integrator for systems shaped like `p` (the workspace is sized once).
    pub fn new(p: &SystemParams, dynamics: D) -> Self {
        let z = StageDerivative::zeros(p);
        Self {
            dynamics,
            k: [z.clone(), z.clone(), z.clone(), z],
            stage: State::hanging_straight(p, Vector3::zeros()),
            u: vec![Vector3::zeros(); p.n() + 1],
            acc: Accelerations::zeros(p),
            theta_q: vec![Vector3::zeros(); p.n()],
            theta_R: vec![Vector3::zeros(); p.n_q()],
            stage_inputs: Inputs::zeros(p.n_q()),
        }
    }

    /// The dynamics formulation (e.g. to read tensions of the last evaluation).
    pub fn dynamics(&self) -> &D {
        &self.dynamics
    }

    /// Advances `state` by `h` under `inputs` and optional per-point `external` forces.
    /// On [`Solve::Singular`] the state is left unchanged.
    pub fn step(
        &mut self,
        p: &SystemParams,
        state: &mut State,
        inputs: &Inputs,
        external: &[Vector3<f64>],
        h: f64,
    ) -> Solve {
        self.stage_inputs.clone_from(inputs);
        self.step_stages(p, state, h, external, None)
    }

    /// Advances `state` from time `t` by `h`, asking `law` for the inputs at every stage
    /// (times t, t + h/2, t + h/2, t + h). On [`Solve::Singular`] the state is unchanged.
    pub fn step_with(
        &mut self,
        p: &SystemParams,
        state: &mut State,
        t: f64,
        h: f64,
        law: &mut dyn InputLaw,
        external: &[Vector3<f64>],
    ) -> Solve {
        self.step_stages(p, state, h, external, Some((t, law)))
    }

    fn step_stages(
        &mut self,
        p: &SystemParams,
        state: &mut State,
        h: f64,
        external: &[Vector3<f64>],
        mut law: Option<(f64, &mut dyn InputLaw)>,
    ) -> Solve {
        for s in 0..4 {
            if s == 0 {
                self.stage.clone_from(state);
            } else {
                let c = h * C[s];
                self.move_stage(state, s - 1, c);
            }
            if let Some((t, law)) = law.as_mut() {
                law.inputs(*t + h * C[s], &self.stage, &mut self.stage_inputs);
            }
            if self.evaluate(p, external, s) == Solve::Singular {
                return Solve::Singular;
            }
        }
        self.finish(state, h);
        Solve::Solved
    }

    /// Stage state Y = Y0 ⊕ c·k_prev, storing the Θ used (needed by dexp⁻¹ at this stage).
    fn move_stage(&mut self, y0: &State, prev: usize, c: f64) {
        let k = &self.k[prev];
        let st = &mut self.stage;
        st.x0 = y0.x0 + k.x0 * c;
        st.v0 = y0.v0 + k.v0 * c;
        for i in 0..y0.q.len() {
            self.theta_q[i] = k.q[i] * c;
            st.q[i] = so3::rotate(&self.theta_q[i], &y0.q[i]);
            st.omega[i] = y0.omega[i] + k.omega[i] * c;
        }
        for j in 0..y0.R.len() {
            self.theta_R[j] = k.R[j] * c;
            st.R[j] = y0.R[j] * so3::exp(&self.theta_R[j]);
            st.Omega[j] = y0.Omega[j] + k.Omega[j] * c;
        }
    }

    fn evaluate(&mut self, p: &SystemParams, external: &[Vector3<f64>], s: usize) -> Solve {
        let st = &self.stage;
        let inputs = &self.stage_inputs;
        point_forces(p, st, inputs, external, &mut self.u);
        if self.dynamics.accelerations(p, st, &self.u, &inputs.M, &mut self.acc) == Solve::Singular {
            return Solve::Singular;
        }
        let k = &mut self.k[s];
        k.x0 = st.v0;
        k.v0 = self.acc.v0_dot;
        for i in 0..st.q.len() {
            k.q[i] = if s == 0 { st.omega[i] } else { so3::dexp_inv_rk4(&self.theta_q[i], &st.omega[i]) };
            k.omega[i] = self.acc.omega_dot[i];
        }
        for j in 0..st.R.len() {
            k.R[j] = if s == 0 { st.Omega[j] } else { so3::dexp_inv_rk4(&(-self.theta_R[j]), &st.Omega[j]) };
            k.Omega[j] = self.acc.Omega_dot[j];
        }
        Solve::Solved
    }

    fn finish(&mut self, y: &mut State, h: f64) {
        let comb = |f: &dyn Fn(&StageDerivative) -> Vector3<f64>| -> Vector3<f64> {
            (0..4).map(|s| f(&self.k[s]) * (B[s] * h)).sum()
        };
        y.x0 += comb(&|k| k.x0);
        y.v0 += comb(&|k| k.v0);
        for i in 0..y.q.len() {
            let theta = comb(&|k| k.q[i]);
            y.q[i] = so3::rotate(&theta, &y.q[i]);
            y.omega[i] += comb(&|k| k.omega[i]);
        }
        for j in 0..y.R.len() {
            let theta = comb(&|k| k.R[j]);
            y.R[j] *= so3::exp(&theta);
            y.Omega[j] += comb(&|k| k.Omega[j]);
        }
        y.project_omega();
    }
}
