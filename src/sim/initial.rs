//! Initial errors for the paper's scenarios.

use nalgebra::Vector3;

use crate::model::State;

/// The authors' "perturb-cable" error: q_i ← normalise(q_i + c_i (0, δ, 0)) with c_i = +1 for
/// i < n/2, 0 for i = ⌈n/2⌉ and −1 otherwise (links numbered 1..n; for n = 10: links 1–4
/// pushed +y, link 5 unchanged, 6–10 pushed −y), δ = `magnitude` (0.5 in the paper's code).
/// Rates are untouched, then re-projected onto the new tangent planes.
pub fn perturb_cable(state: &mut State, magnitude: f64) {
    let n = state.q.len();
    let middle = n.div_ceil(2);
    for i in 1..=n {
        let c = if 2 * i < n {
            1.0
        } else if i == middle {
            0.0
        } else {
            -1.0
        };
        let q = &mut state.q[i - 1];
        *q = (*q + Vector3::new(0.0, c * magnitude, 0.0)).normalize();
    }
    state.project_omega();
}
