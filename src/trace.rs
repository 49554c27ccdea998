//! The simulation trace as CSV: one header line, one row per sample, SI units, z up.
//!
//! Columns: `t`; `x{k}_{x,y,z}` then `v{k}_{x,y,z}` for every point k = 0..n; per quadrotor j
//! (0-based, in increasing attachment index) `R{j}_{w,x,y,z}` (unit quaternion, body to
//! world, w ≥ 0) and `Omega{j}_{x,y,z}` (body rates); `energy` (𝒯 + 𝒰 \[J\]);
//! `constraint_err` (largest of | |q_i| − 1 |, |q_i·ω_i|, ‖R_jᵀR_j − I‖).

use std::io::{self, Write};

use crate::math::so3;
use crate::model::SystemParams;
use crate::sim::Sample;

/// The CSV header for a system.
pub fn header(p: &SystemParams) -> String {
    let mut cols = vec!["t".to_string()];
    for prefix in ["x", "v"] {
        for k in 0..=p.n() {
            for c in ["x", "y", "z"] {
                cols.push(format!("{prefix}{k}_{c}"));
            }
        }
    }
    for j in 0..p.n_q() {
        for c in ["w", "x", "y", "z"] {
            cols.push(format!("R{j}_{c}"));
        }
        for c in ["x", "y", "z"] {
            cols.push(format!("Omega{j}_{c}"));
        }
    }
    cols.push("energy".into());
    cols.push("constraint_err".into());
    cols.join(",")
}

/// Writes CSV rows of samples to `out`.
pub struct TraceWriter<W: Write> {
    out: W,
}

impl<W: Write> TraceWriter<W> {
    /// Writes the header and returns the writer.
    pub fn new(mut out: W, p: &SystemParams) -> io::Result<Self> {
        writeln!(out, "{}", header(p))?;
        Ok(Self { out })
    }

    /// Appends one sample.
    pub fn write(&mut self, p: &SystemParams, s: &Sample) -> io::Result<()> {
        let mut row = String::with_capacity(64 * (p.n() + 4));
        let mut push = |v: f64| {
            if !row.is_empty() {
                row.push(',');
            }
            row.push_str(&format!("{v:.12e}"));
        };
        push(s.t);
        for x in s.state.positions(p) {
            x.iter().for_each(|c| push(*c));
        }
        for v in s.state.velocities(p) {
            v.iter().for_each(|c| push(*c));
        }
        for (rot, rate) in s.state.R.iter().zip(&s.state.Omega) {
            so3::quaternion_wxyz(rot).iter().for_each(|c| push(*c));
            rate.iter().for_each(|c| push(*c));
        }
        push(s.energy);
        push(s.constraint_err);
        writeln!(self.out, "{row}")
    }

    /// Flushes and returns the inner writer.
    pub fn finish(mut self) -> io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}
