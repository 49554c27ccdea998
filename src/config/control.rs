//! `[control]` and `[plant]` validated into controller settings and the simulated plant.

use nalgebra::DVector;

use super::schema::{ControlFile, ControllerKind, DEFAULT_CONTROL_RATE, PlantFile};
use super::{ConfigError, invalid};
use crate::control::{BaselineGains, DEFAULT_MAX_MOMENT, DEFAULT_THRUST_FACTOR, Limits, LqrWeights};
use crate::linearize::Layout;
use crate::model::{SystemParams, SystemSpec};

/// Validated controller settings.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlSettings {
    /// Which controller.
    pub controller: ControllerKind,
    /// Control rate \[Hz\].
    pub rate: f64,
    /// Actuator limits.
    pub limits: Limits,
    /// LQR weights and horizon.
    pub lqr: LqrWeights,
    /// Baseline gains.
    pub ff: BaselineGains,
}

fn positive(field: &str, v: Option<f64>, default: f64) -> Result<f64, ConfigError> {
    let v = v.unwrap_or(default);
    if v.is_finite() && v > 0.0 { Ok(v) } else { Err(invalid(field, v, "must be finite and > 0")) }
}

/// Validates `[control]` for system `p` simulated at step `dt`.
pub(super) fn settings(c: &ControlFile, p: &SystemParams, dt: f64) -> Result<ControlSettings, ConfigError> {
    let rate = positive("control.rate", c.rate, DEFAULT_CONTROL_RATE)?;
    let ratio = 1.0 / (rate * dt);
    let control_every = ratio.round();
    if control_every < 1.0 || (ratio - control_every).abs() > 1e-6 {
        return Err(invalid("control.rate", rate, format!("must divide the plant rate {} Hz", 1.0 / dt)));
    }
    let limits = Limits::new(
        p,
        positive("control.thrust_factor", c.thrust_factor, DEFAULT_THRUST_FACTOR)?,
        positive("control.max_moment", c.max_moment, DEFAULT_MAX_MOMENT)?,
    );
    let L = Layout::of(p);
    let mut lqr = LqrWeights::paper(&L);
    if let Some(q) = &c.lqr.q {
        if q.len() != L.nx() || q.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
            return Err(invalid("control.lqr.q", q.len(), format!("needs {} finite entries >= 0", L.nx())));
        }
        lqr.Q = DVector::from_column_slice(q);
    }
    lqr.R = DVector::from_element(L.nu(), positive("control.lqr.r", c.lqr.r, 0.2)?);
    lqr.P_T = positive("control.lqr.p_terminal", c.lqr.p_terminal, lqr.P_T)?;
    lqr.horizon = positive("control.lqr.horizon", c.lqr.horizon, lqr.horizon)?;
    lqr.grid = positive("control.lqr.grid", c.lqr.grid, lqr.grid)?;
    let d = BaselineGains::default();
    let ff = BaselineGains {
        k_x: positive("control.ff.k_x", c.ff.k_x, d.k_x)?,
        k_v: positive("control.ff.k_v", c.ff.k_v, d.k_v)?,
        k_R: positive("control.ff.k_R", c.ff.k_R, d.k_R)?,
        k_Omega: positive("control.ff.k_Omega", c.ff.k_Omega, d.k_Omega)?,
    };
    Ok(ControlSettings { controller: c.controller, rate, limits, lqr, ff })
}

/// The simulated plant: the model with `[plant]`'s scales applied to the hose.
pub(super) fn plant(spec: &SystemSpec, f: &PlantFile) -> Result<SystemParams, ConfigError> {
    let mass = positive("plant.hose_mass_scale", f.hose_mass_scale, 1.0)?;
    let length = positive("plant.link_length_scale", f.link_length_scale, 1.0)?;
    let mut s = spec.clone();
    s.masses.iter_mut().for_each(|m| *m *= mass);
    s.lengths.iter_mut().for_each(|l| *l *= length);
    Ok(SystemParams::new(s)?)
}
