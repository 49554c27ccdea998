//! Energy and momentum of a state (eq. pe1, ke1): used by tests as conservation laws and by
//! the trace output.
#![allow(non_snake_case)]

use nalgebra::Vector3;

use super::{State, SystemParams};

/// Kinetic energy 𝒯 = Σ ½ m̄_k |v_k|² + Σ ½ Ω_j·J_jΩ_j (eq. ke1) \[J\].
pub fn kinetic(p: &SystemParams, s: &State) -> f64 {
    let v = s.velocities(p);
    let translational: f64 = v.iter().zip(p.m_bar()).map(|(v, m)| 0.5 * m * v.norm_squared()).sum();
    let rotational: f64 = p.quads().iter().zip(&s.Omega).map(|(q, W)| 0.5 * W.dot(&(q.J * W))).sum();
    translational + rotational
}

/// Gravitational potential 𝒰 = Σ m̄_k g x_k·e3 (eq. pe1) \[J\].
pub fn potential(p: &SystemParams, s: &State) -> f64 {
    s.positions(p).iter().zip(p.m_bar()).map(|(x, m)| m * p.g() * x.z).sum()
}

/// Total mechanical energy 𝒯 + 𝒰 \[J\].
pub fn total(p: &SystemParams, s: &State) -> f64 {
    kinetic(p, s) + potential(p, s)
}

/// Potential −Σ_k F_k·x_k of constant world-frame forces F_k on the points (`forces` over
/// k ∈ {0..n}): with it, 𝒯 + 𝒰 + this is conserved when those forces are constant.
pub fn constant_force_potential(p: &SystemParams, s: &State, forces: &[Vector3<f64>]) -> f64 {
    -s.positions(p).iter().zip(forces).map(|(x, f)| f.dot(x)).sum::<f64>()
}

/// A scale for relative energy errors: the work to lift the whole system by one hose length
/// against gravity, m g L \[J\]. (Total energy itself has an arbitrary zero.)
pub fn energy_scale(p: &SystemParams) -> f64 {
    p.total_mass() * p.g() * p.hose_length()
}

/// Linear momentum Σ m̄_k v_k \[kg m/s\].
pub fn linear_momentum(p: &SystemParams, s: &State) -> Vector3<f64> {
    s.velocities(p).iter().zip(p.m_bar()).map(|(v, m)| v * *m).sum()
}

/// Angular momentum about the world origin: Σ m̄_k x_k × v_k + Σ R_j J_j Ω_j \[kg m²/s\].
pub fn angular_momentum(p: &SystemParams, s: &State) -> Vector3<f64> {
    let (x, v) = (s.positions(p), s.velocities(p));
    let orbital: Vector3<f64> = (0..=p.n()).map(|k| x[k].cross(&v[k]) * p.m_bar()[k]).sum();
    let spin: Vector3<f64> = p.quads().iter().enumerate().map(|(j, q)| s.R[j] * (q.J * s.Omega[j])).sum();
    orbital + spin
}

/// Centre of mass Σ m̄_k x_k / Σ m̄_k \[m\].
pub fn centre_of_mass(p: &SystemParams, s: &State) -> Vector3<f64> {
    let x = s.positions(p);
    x.iter().zip(p.m_bar()).map(|(x, m)| x * *m).sum::<Vector3<f64>>() / p.total_mass()
}
