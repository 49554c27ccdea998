//! Per-vehicle thrust map: the thrust fraction g_j(u) a vehicle produces for a normalised
//! thrust command u ∈ [0, 1], as the fraction of its configured full thrust. The service
//! first assumes it linear (g = u). Where an autopilot's own thrust model does not match its
//! motors (PX4 THR_MDL_FAC, ArduPilot MOT_THST_EXPO set for other propellers) it is not, and
//! a vehicle 30 % off its thrust at hover is flown from the first setpoint. The map is taken
//! as g(u) = (1 − b) u + b u², which holds g(0) = 0 and g(1) = 1 (the configured full
//! thrust), and b is fitted to the one point each vehicle knows of it: its hover thrust
//! u_h (the command that holds it alone, PX4 MPC_THR_HOVER, ArduPilot MOT_THST_HOVER) gives
//! the fraction m_Q g / f_max. What the quadratic misses, and a vehicle weaker than its
//! hover figure, is left to the accelerometer's κ_j (`thrust_effectiveness`). Pure.

/// The curve factor stays within these: beyond them g is not monotone on [0, 1].
pub const CURVE_BOUNDS: (f64, f64) = (-1.0, 1.0);

/// The maps of a team.
#[derive(Debug, Clone, PartialEq)]
pub struct ThrustMap {
    curve: Vec<f64>,
}

impl ThrustMap {
    /// Every vehicle linear (b = 0).
    pub fn linear(vehicles: usize) -> Self {
        Self { curve: vec![0.0; vehicles] }
    }

    /// b of vehicle `j` (0 for an unknown one).
    pub fn curve(&self, j: usize) -> f64 {
        self.curve.get(j).copied().unwrap_or(0.0)
    }

    /// The thrust fraction vehicle `j` produces for command `u`: g(u).
    pub fn fraction(&self, j: usize, u: f64) -> f64 {
        let b = self.curve(j);
        (1.0 - b) * u + b * u * u
    }

    /// The command that gives vehicle `j` thrust fraction `s` (g⁻¹, on [0, 1]).
    pub fn command(&self, j: usize, s: f64) -> f64 {
        let b = self.curve(j);
        let s = s.clamp(0.0, 1.0);
        if b.abs() < 1e-9 {
            return s;
        }
        // b u² + (1 − b) u − s = 0, the root in [0, 1].
        let a = 1.0 - b;
        let den = a + (a * a + 4.0 * b * s).max(0.0).sqrt();
        if den <= 0.0 {
            return 0.0;
        }
        (2.0 * s / den).clamp(0.0, 1.0)
    }

    /// Fits vehicle `j`'s map through its hover point: command `u_hover` gives fraction
    /// `share` (m_Q g / f_max). Returns b; refused, with the reason, for figures that are
    /// not a thrust or a b out of [`CURVE_BOUNDS`].
    pub fn fit_hover(&mut self, j: usize, u_hover: f64, share: f64) -> Result<f64, String> {
        let Some(slot) = self.curve.get_mut(j) else { return Err(format!("no vehicle {j}")) };
        if !(u_hover.is_finite() && u_hover > 0.0 && u_hover < 1.0) {
            return Err(format!("hover thrust {u_hover} is not within (0, 1)"));
        }
        if !(share.is_finite() && share > 0.0 && share < 1.0) {
            return Err(format!("the configured hover share {share} is not within (0, 1)"));
        }
        // (1 − b) u + b u² = s  ⇒  b = (s − u) / (u² − u).
        let b = (share - u_hover) / (u_hover * u_hover - u_hover);
        if !(CURVE_BOUNDS.0..=CURVE_BOUNDS.1).contains(&b) {
            return Err(format!(
                "a thrust curve b = {b:.3} (hover at {u_hover:.3} against {share:.3} of full thrust) is outside [{}, {}]",
                CURVE_BOUNDS.0, CURVE_BOUNDS.1
            ));
        }
        *slot = b;
        Ok(b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The autopilot's model a_m inverted onto motors of curve a: the map the service sees.
    fn true_map(a_model: f64, a: f64, u: f64) -> f64 {
        // Command c with (1 − a_m) c + a_m c² = u, then the motors' (1 − a) c + a c².
        let c = ThrustMap { curve: vec![a_model] }.command(0, u);
        (1.0 - a) * c + a * c * c
    }

    #[test]
    fn the_inverse_inverts_and_the_hover_fit_passes_through_the_hover_point() {
        let mut m = ThrustMap::linear(2);
        for b in [-1.0, -0.4, 0.0, 0.3, 1.0] {
            m.curve[1] = b;
            for s in [0.0, 0.1, 0.4, 0.77, 1.0] {
                assert!((m.fraction(1, m.command(1, s)) - s).abs() < 1e-12, "b {b} s {s}");
            }
        }
        // Motors 0.5 with a linear model (PX4 THR_MDL_FAC 0), and linear motors under a model
        // of 0.5: fitted at hover (0.4 of full thrust), the map holds within 4 % of full
        // thrust over the range a hose team flies (0.3 to 0.7), where the linear one misses
        // by up to 30 %. The concave case is the worse (3.5 % at 0.64, the hose's hover).
        for (a_model, a) in [(0.0, 0.5), (0.5, 0.0)] {
            let share = 0.4;
            let u_h = ThrustMap { curve: vec![a] }.command(0, share);
            let u_h = (1.0 - a_model) * u_h + a_model * u_h * u_h;
            let b = m.fit_hover(0, u_h, share).unwrap();
            assert!((m.fraction(0, u_h) - share).abs() < 1e-12);
            for k in 0..=8 {
                let s = 0.3 + 0.05 * f64::from(k);
                let u = m.command(0, s);
                let truth = true_map(a_model, a, u);
                assert!((truth - s).abs() < 0.04, "model {a_model} motors {a}: b {b:.3}, s {s} gives {truth:.4}");
            }
        }
        assert_eq!(m.curve(1), 1.0, "the other vehicle untouched");
        assert!(m.fit_hover(0, f64::NAN, 0.4).is_err() && m.fit_hover(0, 0.4, 1.2).is_err());
        let err = m.fit_hover(0, 0.95, 0.2).unwrap_err();
        assert!(err.contains("outside"), "{err}");
    }
}
