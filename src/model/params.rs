//! The system description: hose links and point masses, the quadrotors attached to it, and
//! gravity. Validated once at construction ([`SystemParams::new`]); the rest of the core
//! trusts it.
//!
//! Indexing follows the paper: points (joints) k ∈ S = {0..n}, links i ∈ {1..n}. In vectors
//! over links the entry `[i - 1]` belongs to link i.
#![allow(non_snake_case)]

use nalgebra::{Matrix3, Vector3};
use thiserror::Error;

/// An invalid system description. Every variant names the field (as spelled in the TOML
/// configuration) and the offending value.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ModelError {
    /// The hose needs at least one link.
    #[error("lengths: the hose needs at least one link (n >= 1), got n = 0")]
    NoLinks,
    /// `masses` must have one entry per point, n + 1.
    #[error("masses: expected {expected} entries (n + 1 points), got {got}")]
    MassCount {
        /// n + 1.
        expected: usize,
        /// Entries given.
        got: usize,
    },
    /// A scalar that must be finite and strictly positive.
    #[error("{field} = {value}: must be finite and > 0")]
    NotPositive {
        /// The field, e.g. `lengths[3]`.
        field: String,
        /// The value given.
        value: f64,
    },
    /// m_0 = 0 is only allowed when the start of the hose is tethered (fixed).
    #[error("masses[0] = {value}: a free hose needs m_0 > 0 (m_0 = 0 only when tethered)")]
    StartMassZero {
        /// The value given.
        value: f64,
    },
    /// A quadrotor attached outside {0..n}.
    #[error("quadrotors[{quad}].index = {index}: out of range 0..={n}")]
    AttachmentOutOfRange {
        /// Position in the quadrotor list.
        quad: usize,
        /// The index given.
        index: usize,
        /// Number of links.
        n: usize,
    },
    /// Two quadrotors at one point.
    #[error("quadrotors[{quad}].index = {index}: another quadrotor is already attached there")]
    DuplicateAttachment {
        /// Position in the quadrotor list.
        quad: usize,
        /// The repeated index.
        index: usize,
    },
    /// J must be symmetric positive definite.
    #[error("quadrotors[{quad}].inertia = {inertia:?}: must be symmetric positive definite")]
    InertiaNotSpd {
        /// Position in the quadrotor list.
        quad: usize,
        /// The matrix given, row major.
        inertia: [[f64; 3]; 3],
    },
    /// A team needs at least one quadrotor.
    #[error("quadrotors: at least one quadrotor is needed, got none")]
    NoQuadrotor,
    /// A vector field with a non-finite entry.
    #[error("{field} = {value:?}: must be finite")]
    NotFinite {
        /// The field.
        field: String,
        /// The value given.
        value: [f64; 3],
    },
}

/// One quadrotor as given by the user: where it attaches and its rigid-body properties.
#[derive(Debug, Clone, PartialEq)]
pub struct QuadrotorSpec {
    /// Attachment point k ∈ {0..n}.
    pub index: usize,
    /// m_Q \[kg\].
    pub mass: f64,
    /// J, body frame \[kg m²\].
    pub inertia: Matrix3<f64>,
}

/// Everything needed to build [`SystemParams`], unvalidated.
#[derive(Debug, Clone, PartialEq)]
pub struct SystemSpec {
    /// l_1..l_n \[m\].
    pub lengths: Vec<f64>,
    /// m_0..m_n \[kg\] (hose point masses, without the quadrotors).
    pub masses: Vec<f64>,
    /// The quadrotors, in any order.
    pub quadrotors: Vec<QuadrotorSpec>,
    /// Gravitational acceleration g \[m/s²\], acting along −e3.
    pub gravity: f64,
    /// `Some(x_0)`: the start of the hose is fixed there (the paper's tethered variant).
    pub tether: Option<Vector3<f64>>,
}

/// A validated quadrotor.
#[derive(Debug, Clone, PartialEq)]
pub struct Quadrotor {
    /// Attachment point k ∈ {0..n}.
    pub index: usize,
    /// m_Q \[kg\].
    pub mass: f64,
    /// J \[kg m²\].
    pub J: Matrix3<f64>,
    /// J⁻¹.
    pub J_inv: Matrix3<f64>,
}

/// A validated system: hose, quadrotors (sorted by attachment index), gravity.
#[derive(Debug, Clone, PartialEq)]
pub struct SystemParams {
    l: Vec<f64>,
    m: Vec<f64>,
    m_bar: Vec<f64>,
    quads: Vec<Quadrotor>,
    quad_at: Vec<Option<usize>>,
    g: f64,
    tether: Option<Vector3<f64>>,
}

fn positive(field: impl FnOnce() -> String, value: f64) -> Result<(), ModelError> {
    if value.is_finite() && value > 0.0 { Ok(()) } else { Err(ModelError::NotPositive { field: field(), value }) }
}

fn is_spd(J: &Matrix3<f64>) -> bool {
    let symmetric = (J - J.transpose()).norm() <= 1e-12 * J.norm();
    symmetric && J.iter().all(|v| v.is_finite()) && J.cholesky().is_some()
}

impl SystemParams {
    /// Validates a [`SystemSpec`]: n ≥ 1; lengths, g finite and > 0; masses finite and > 0
    /// (m_0 may be 0 only when tethered); attachment indices unique and in 0..=n; each J
    /// symmetric positive definite; at least one quadrotor.
    pub fn new(spec: SystemSpec) -> Result<Self, ModelError> {
        let n = spec.lengths.len();
        if n == 0 {
            return Err(ModelError::NoLinks);
        }
        for (i, &l) in spec.lengths.iter().enumerate() {
            positive(|| format!("lengths[{i}]"), l)?;
        }
        if spec.masses.len() != n + 1 {
            return Err(ModelError::MassCount { expected: n + 1, got: spec.masses.len() });
        }
        for (k, &m) in spec.masses.iter().enumerate() {
            if k == 0 && m == 0.0 {
                continue; // checked below, once attachments are known
            }
            positive(|| format!("masses[{k}]"), m)?;
        }
        positive(|| "gravity".to_string(), spec.gravity)?;
        if let Some(x) = spec.tether {
            if !x.iter().all(|v| v.is_finite()) {
                return Err(ModelError::NotFinite { field: "tether".into(), value: x.into() });
            }
        }
        let quads = Self::validate_quads(&spec.quadrotors, n)?;
        let mut quad_at = vec![None; n + 1];
        for (j, q) in quads.iter().enumerate() {
            quad_at[q.index] = Some(j);
        }
        let m_bar: Vec<f64> = (0..=n).map(|k| spec.masses[k] + quad_at[k].map_or(0.0, |j| quads[j].mass)).collect();
        if m_bar[0] == 0.0 && spec.tether.is_none() {
            return Err(ModelError::StartMassZero { value: spec.masses[0] });
        }
        Ok(Self { l: spec.lengths, m: spec.masses, m_bar, quads, quad_at, g: spec.gravity, tether: spec.tether })
    }

    fn validate_quads(specs: &[QuadrotorSpec], n: usize) -> Result<Vec<Quadrotor>, ModelError> {
        if specs.is_empty() {
            return Err(ModelError::NoQuadrotor);
        }
        let mut seen = vec![false; n + 1];
        let mut quads = Vec::with_capacity(specs.len());
        for (j, s) in specs.iter().enumerate() {
            if s.index > n {
                return Err(ModelError::AttachmentOutOfRange { quad: j, index: s.index, n });
            }
            if std::mem::replace(&mut seen[s.index], true) {
                return Err(ModelError::DuplicateAttachment { quad: j, index: s.index });
            }
            positive(|| format!("quadrotors[{j}].mass"), s.mass)?;
            if !is_spd(&s.inertia) {
                let J = s.inertia;
                let inertia = [0, 1, 2].map(|r| [J[(r, 0)], J[(r, 1)], J[(r, 2)]]);
                return Err(ModelError::InertiaNotSpd { quad: j, inertia });
            }
            let J_inv = s.inertia.try_inverse().ok_or(ModelError::InertiaNotSpd { quad: j, inertia: [[0.0; 3]; 3] })?;
            quads.push(Quadrotor { index: s.index, mass: s.mass, J: s.inertia, J_inv });
        }
        quads.sort_by_key(|q| q.index);
        Ok(quads)
    }

    /// The same team with the hose's point masses × `mass` and link lengths × `length` (a
    /// real hose against the configured one, or one filling with water); `self` unchanged
    /// if the scaled system is not valid (a factor ≤ 0).
    pub fn scaled(&self, mass: f64, length: f64) -> SystemParams {
        if mass == 1.0 && length == 1.0 {
            return self.clone();
        }
        SystemParams::new(SystemSpec {
            lengths: self.lengths().iter().map(|l| l * length).collect(),
            masses: self.hose_masses().iter().map(|m| m * mass).collect(),
            quadrotors: self
                .quads()
                .iter()
                .map(|q| QuadrotorSpec { index: q.index, mass: q.mass, inertia: q.J })
                .collect(),
            gravity: self.g(),
            tether: self.tether(),
        })
        .unwrap_or_else(|_| self.clone())
    }

    /// The same system with quadrotor `j` (in attachment order) of `mass` and inertia `J`
    /// (a real vehicle against the configured one).
    pub fn with_quadrotor(&self, j: usize, mass: f64, J: Matrix3<f64>) -> Result<SystemParams, ModelError> {
        SystemParams::new(SystemSpec {
            lengths: self.lengths().to_vec(),
            masses: self.hose_masses().to_vec(),
            quadrotors: self
                .quads()
                .iter()
                .enumerate()
                .map(|(k, q)| {
                    let (mass, inertia) = if k == j { (mass, J) } else { (q.mass, q.J) };
                    QuadrotorSpec { index: q.index, mass, inertia }
                })
                .collect(),
            gravity: self.g(),
            tether: self.tether(),
        })
    }

    /// Number of links n.
    pub fn n(&self) -> usize {
        self.l.len()
    }
    /// Number of quadrotors n_Q.
    pub fn n_q(&self) -> usize {
        self.quads.len()
    }
    /// Link length l_i, i ∈ {1..n}.
    #[inline]
    pub fn l(&self, i: usize) -> f64 {
        self.l[i - 1]
    }
    /// All link lengths, `[i - 1]` for link i.
    pub fn lengths(&self) -> &[f64] {
        &self.l
    }
    /// Hose point masses m_0..m_n (without quadrotors).
    pub fn hose_masses(&self) -> &[f64] {
        &self.m
    }
    /// Net masses m̄_k = m_k + m_Qk 1_I(k), k ∈ {0..n}.
    #[inline]
    pub fn m_bar(&self) -> &[f64] {
        &self.m_bar
    }
    /// Total mass of hose and quadrotors.
    pub fn total_mass(&self) -> f64 {
        self.m_bar.iter().sum()
    }
    /// Total hose length Σ l_i.
    pub fn hose_length(&self) -> f64 {
        self.l.iter().sum()
    }
    /// The quadrotors in increasing attachment index (the paper's j_1 < j_2 < …).
    pub fn quads(&self) -> &[Quadrotor] {
        &self.quads
    }
    /// Which quadrotor (position in [`Self::quads`]) is attached at point k, if any.
    #[inline]
    pub fn quad_at(&self, k: usize) -> Option<usize> {
        self.quad_at[k]
    }
    /// g \[m/s²\].
    pub fn g(&self) -> f64 {
        self.g
    }
    /// The fixed start point x_0 of a tethered hose.
    pub fn tether(&self) -> Option<Vector3<f64>> {
        self.tether
    }
    /// Whether x_0 is fixed.
    pub fn is_tethered(&self) -> bool {
        self.tether.is_some()
    }
    /// M_00 = Σ_k m̄_k (eq. mass_var).
    pub fn M00(&self) -> f64 {
        self.total_mass()
    }
    /// M_0i = M_i0 = l_i Σ_{k ≥ i} m̄_k (eq. mass_var).
    pub fn M0i(&self, i: usize) -> f64 {
        self.l(i) * self.m_bar[i..].iter().sum::<f64>()
    }
    /// M_ij = l_i l_j Σ_{k ≥ max(i, j)} m̄_k (eq. mass_var).
    pub fn Mij(&self, i: usize, j: usize) -> f64 {
        self.l(i) * self.l(j) * self.m_bar[i.max(j)..].iter().sum::<f64>()
    }
}
