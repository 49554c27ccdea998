//! The figures of a flight: final and peak errors, settling times, thrust use.

use serde::Serialize;

use super::FlightRecord;
use crate::sim::RunOutcome;

/// ‖x_0 − x_0d‖ counts as settled below this \[m\].
pub const SETTLED_POSITION: f64 = 0.01;
/// max Ψ_q counts as settled below this.
pub const SETTLED_PSI_Q: f64 = 1e-4;
/// The "late" window at the end of a run, for residual swing \[s\].
pub const LATE_WINDOW: f64 = 2.0;
/// The window of [`Summary::late_x0_rms`] \[s\].
pub const RMS_WINDOW: f64 = 5.0;

/// The summary written to `summary.json`.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Summary {
    /// Scenario.
    pub scenario: String,
    /// Controller.
    pub controller: String,
    /// "completed" or "diverged at t = …".
    pub outcome: String,
    /// Simulated time \[s\].
    pub duration: f64,
    /// ‖x_0 − x_0d‖ at the end \[m\].
    pub final_x0_error: f64,
    /// Its peak \[m\].
    pub peak_x0_error: f64,
    /// Largest ‖x_j − x_jd‖ over quadrotors at the end \[m\].
    pub final_quad_error: f64,
    /// max_i Ψ_q at the end.
    pub final_psi_q: f64,
    /// Its peak.
    pub peak_psi_q: f64,
    /// max_j Ψ_R at the end.
    pub final_psi_R: f64,
    /// Its peak.
    pub peak_psi_R: f64,
    /// Largest max Ψ_q over the last 2 s (a persisting swing).
    pub late_psi_q: f64,
    /// Largest ‖x_0 − x_0d‖ over the last 2 s \[m\].
    pub late_x0_error: f64,
    /// RMS of ‖x_0 − x_0d‖ over the last 5 s \[m\] (what a held formation wanders).
    pub late_x0_rms: f64,
    /// Time from which ‖x_0 − x_0d‖ stays ≤ 1 cm \[s\] (none if it does not settle).
    pub settling_time_x0: Option<f64>,
    /// Time from which max Ψ_q stays ≤ 1e-4 \[s\].
    pub settling_time_psi_q: Option<f64>,
    /// Peak commanded thrust per quadrotor \[N\].
    pub peak_thrust: Vec<f64>,
    /// f_max per quadrotor \[N\].
    pub max_thrust: Vec<f64>,
    /// Fraction of samples with some thrust at its limit.
    pub saturated_fraction: f64,
    /// What the controller was fed: "truth", "ekf" or "quasi-static".
    pub estimator: String,
    /// RMS link-angle estimation error at the end \[deg\].
    pub final_estimate_link_rms: f64,
    /// Its largest value after the first second \[deg\].
    pub peak_estimate_link_rms_after_1s: f64,
    /// ‖x̂_0 − x_0‖ at the end \[m\].
    pub final_estimate_x0_error: f64,
    /// The closed-loop floor's RMS ‖x_0 − x_0d‖ on the EKF \[m\] (module
    /// `estimate::floor`; set by the caller that computes it).
    pub floor_x0_rms: Option<f64>,
    /// Wall time of the flight \[s\] (set by the caller that owns a clock).
    pub wall_time: Option<f64>,
    /// Wall time of the controller design (Riccati) \[s\].
    pub design_time: Option<f64>,
}

fn max_over(series: &[Vec<f64>], k: usize) -> f64 {
    series.iter().map(|s| s[k]).fold(0.0, f64::max)
}

fn settling(t: &[f64], v: impl Fn(usize) -> f64, bound: f64) -> Option<f64> {
    let n = t.len();
    if n == 0 || v(n - 1) > bound {
        return None;
    }
    let last_bad = (0..n).rev().find(|&k| v(k) > bound);
    Some(last_bad.map_or(t[0], |k| t[(k + 1).min(n - 1)]))
}

/// Summarises a flight record.
pub fn summarize(r: &FlightRecord) -> Summary {
    let n = r.t.len();
    let end = n.saturating_sub(1);
    let duration = r.t.last().copied().unwrap_or(0.0);
    let late: Vec<usize> = (0..n).filter(|&k| r.t[k] >= duration - LATE_WINDOW).collect();
    let psi_q = |k: usize| max_over(&r.psi_q, k);
    let psi_R = |k: usize| max_over(&r.psi_R, k);
    let peak = |f: &dyn Fn(usize) -> f64| (0..n).map(f).fold(0.0, f64::max);
    let saturated = (0..n)
        .filter(|&k| r.thrust.iter().zip(&r.max_thrust).any(|(s, m)| s[k] >= m * (1.0 - 1e-12) || s[k] <= 0.0))
        .count();
    Summary {
        scenario: r.scenario.clone(),
        controller: r.controller.to_string(),
        outcome: match r.outcome {
            RunOutcome::Completed { .. } => "completed".into(),
            RunOutcome::Diverged { t } => format!("diverged at t = {t} s"),
        },
        duration,
        final_x0_error: r.x0_error.get(end).copied().unwrap_or(f64::NAN),
        peak_x0_error: peak(&|k| r.x0_error[k]),
        final_quad_error: if n > 0 { max_over(&r.quad_error, end) } else { f64::NAN },
        final_psi_q: if n > 0 { psi_q(end) } else { f64::NAN },
        peak_psi_q: peak(&psi_q),
        final_psi_R: if n > 0 { psi_R(end) } else { f64::NAN },
        peak_psi_R: peak(&psi_R),
        late_psi_q: late.iter().map(|&k| psi_q(k)).fold(0.0, f64::max),
        late_x0_error: late.iter().map(|&k| r.x0_error[k]).fold(0.0, f64::max),
        late_x0_rms: {
            let w: Vec<f64> = (0..n).filter(|&k| r.t[k] >= duration - RMS_WINDOW).map(|k| r.x0_error[k]).collect();
            if w.is_empty() { 0.0 } else { (w.iter().map(|e| e * e).sum::<f64>() / w.len() as f64).sqrt() }
        },
        settling_time_x0: settling(&r.t, |k| r.x0_error[k], SETTLED_POSITION),
        settling_time_psi_q: settling(&r.t, psi_q, SETTLED_PSI_Q),
        peak_thrust: r.thrust.iter().map(|s| s.iter().copied().fold(0.0, f64::max)).collect(),
        max_thrust: r.max_thrust.clone(),
        saturated_fraction: if n > 0 { saturated as f64 / n as f64 } else { 0.0 },
        estimator: match r.estimator {
            super::EstimatorKind::Truth => "truth",
            super::EstimatorKind::Ekf => "ekf",
            super::EstimatorKind::QuasiStatic => "quasi-static",
        }
        .into(),
        final_estimate_link_rms: r.estimate_link_rms.last().copied().unwrap_or(0.0),
        peak_estimate_link_rms_after_1s: (0..n)
            .filter(|&k| r.t[k] >= 1.0)
            .map(|k| r.estimate_link_rms[k])
            .fold(0.0, f64::max),
        final_estimate_x0_error: r.estimate_x0_error.last().copied().unwrap_or(0.0),
        floor_x0_rms: None,
        wall_time: None,
        design_time: None,
    }
}
