//! JSON documents for users who analyse the system elsewhere (an edge: serde DTOs only).
//!
//! Vectors are `[x, y, z]` (SI, z up); matrices row major `[[r00, r01, r02], …]`.
#![allow(non_snake_case)]

use nalgebra::{Matrix3, Vector3};
use serde::Serialize;

use crate::flatness::{Equilibrium, FlatSample};

fn v3(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

fn m3(m: &Matrix3<f64>) -> [[f64; 3]; 3] {
    [0, 1, 2].map(|r| [m[(r, 0)], m[(r, 1)], m[(r, 2)]])
}

fn list(vs: &[Vector3<f64>]) -> Vec<[f64; 3]> {
    vs.iter().map(v3).collect()
}

/// `skyhose equilibrium`: the static hanging shape.
#[derive(Debug, Serialize)]
pub struct EquilibriumDoc {
    /// Points x_0..x_n, (n + 1) × 3.
    pub x: Vec<[f64; 3]>,
    /// Link directions q_1..q_n, n × 3.
    pub q: Vec<[f64; 3]>,
    /// Tensions, `T[i − 1]` = T_i, the force link i exerts on point i − 1, n × 3.
    pub T: Vec<[f64; 3]>,
    /// The quadrotors.
    pub quads: Vec<QuadAtRestDoc>,
}

/// One quadrotor at rest.
#[derive(Debug, Serialize)]
pub struct QuadAtRestDoc {
    /// Attachment point.
    pub index: usize,
    /// Position.
    pub position: [f64; 3],
    /// f_j R_j e3 \[N\].
    pub thrust_vector: [f64; 3],
    /// f_j \[N\].
    pub f: f64,
    /// R_j, row major.
    pub R: [[f64; 3]; 3],
}

impl From<&Equilibrium> for EquilibriumDoc {
    fn from(eq: &Equilibrium) -> Self {
        Self {
            x: list(&eq.x),
            q: list(&eq.q),
            T: list(&eq.T),
            quads: eq
                .quads
                .iter()
                .map(|q| QuadAtRestDoc {
                    index: q.index,
                    position: v3(&q.position),
                    thrust_vector: v3(&q.thrust_vector),
                    f: q.f,
                    R: m3(&q.R),
                })
                .collect(),
        }
    }
}

/// One sample of `skyhose plan`.
#[derive(Debug, Serialize)]
pub struct PlanSampleDoc {
    /// Time \[s\].
    pub t: f64,
    /// x_k, v_k, a_k for k = 0..n.
    pub x: Vec<[f64; 3]>,
    /// Point velocities.
    pub v: Vec<[f64; 3]>,
    /// Point accelerations.
    pub a: Vec<[f64; 3]>,
    /// q_i, i = 1..n.
    pub q: Vec<[f64; 3]>,
    /// ω_i.
    pub omega: Vec<[f64; 3]>,
    /// ω̇_i.
    pub omega_dot: Vec<[f64; 3]>,
    /// T_i.
    pub T: Vec<[f64; 3]>,
    /// The quadrotors.
    pub quads: Vec<PlanQuadDoc>,
}

/// One quadrotor in a plan sample.
#[derive(Debug, Serialize)]
pub struct PlanQuadDoc {
    /// Attachment point.
    pub index: usize,
    /// Thrust f \[N\].
    pub f: f64,
    /// R, row major.
    pub R: [[f64; 3]; 3],
    /// Ω \[rad/s\], body frame.
    pub Omega: [f64; 3],
    /// M \[N m\], body frame.
    pub M: [f64; 3],
}

impl From<&FlatSample> for PlanSampleDoc {
    fn from(s: &FlatSample) -> Self {
        Self {
            t: s.t,
            x: list(&s.x),
            v: list(&s.v),
            a: list(&s.a),
            q: list(&s.q),
            omega: list(&s.omega),
            omega_dot: list(&s.omega_dot),
            T: list(&s.T),
            quads: s
                .quads
                .iter()
                .map(|q| PlanQuadDoc { index: q.index, f: q.f, R: m3(&q.R), Omega: v3(&q.Omega), M: v3(&q.M) })
                .collect(),
        }
    }
}

/// Parses `t0:dt:t1` into the sample times t0, t0 + dt, … ≤ t1 (+ round-off).
pub fn parse_times(spec: &str) -> Result<Vec<f64>, String> {
    let parts: Vec<&str> = spec.split(':').collect();
    let [a, b, c] = parts.as_slice() else {
        return Err(format!("--times {spec:?}: expected t0:dt:t1"));
    };
    let num = |s: &str, name: &str| {
        s.trim().parse::<f64>().map_err(|_| format!("--times {spec:?}: {name} = {s:?} is not a number"))
    };
    let (t0, dt, t1) = (num(a, "t0")?, num(b, "dt")?, num(c, "t1")?);
    if !(t0.is_finite() && t1.is_finite() && dt.is_finite() && dt > 0.0 && t1 >= t0) {
        return Err(format!("--times {spec:?}: needs finite t0 <= t1 and dt > 0"));
    }
    let count = ((t1 - t0) / dt + 1e-9).floor() as usize + 1;
    if count > 10_000_000 {
        return Err(format!("--times {spec:?}: {count} samples is too many"));
    }
    Ok((0..count).map(|i| t0 + dt * i as f64).collect())
}

fn rows(m: &nalgebra::DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows()).map(|r| m.row(r).iter().copied().collect()).collect()
}

/// `skyhose linearize`: A, B, C at one time, full and reduced, with the orderings spelled out.
#[derive(Debug, Serialize)]
pub struct LinearizationDoc {
    /// Time \[s\].
    pub t: f64,
    /// Names of the entries of δx (see README).
    pub state: Vec<String>,
    /// Names of the entries of δu.
    pub input: Vec<String>,
    /// A, n_x × n_x, row major.
    pub A: Vec<Vec<f64>>,
    /// B, n_x × n_u.
    pub B: Vec<Vec<f64>>,
    /// C, 2n × n_x (C δx = 0 on admissible errors).
    pub C: Vec<Vec<f64>>,
    /// The reduced system.
    pub reduced: ReducedDoc,
}

/// The tangent-space reduction.
#[derive(Debug, Serialize)]
pub struct ReducedDoc {
    /// Names of the entries of z.
    pub state: Vec<String>,
    /// T: z → δx, n_x × n_z.
    pub T: Vec<Vec<f64>>,
    /// Reduced A, n_z × n_z.
    pub A: Vec<Vec<f64>>,
    /// Reduced B, n_z × n_u.
    pub B: Vec<Vec<f64>>,
    /// Reference axis e of each link's basis (b1 = e × q / |e × q|, b2 = q × b1).
    pub reference_axes: Vec<[f64; 3]>,
}

impl LinearizationDoc {
    /// Linearises `p` about `d` and documents it.
    pub fn new(p: &crate::model::SystemParams, d: &FlatSample) -> Self {
        let lin = crate::linearize::linearize(p, d);
        let r = crate::linearize::reduce(&lin, d, None);
        Self {
            t: d.t,
            state: lin.layout.state_names(),
            input: lin.layout.input_names(),
            A: rows(&lin.A),
            B: rows(&lin.B),
            C: rows(&lin.C),
            reduced: ReducedDoc {
                state: lin.layout.reduced_state_names(),
                T: rows(&r.T),
                A: rows(&r.A),
                B: rows(&r.B),
                reference_axes: list(&r.reference_axes),
            },
        }
    }
}
