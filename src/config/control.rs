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
    /// Whether the hose filter estimates a horizontal disturbance force per vehicle and the
    /// controller cancels it (`[control] offset_free`, default false: the paper's model
    /// only; see docs/robustness.md for what each costs).
    pub offset_free: bool,
    /// Whether the LQR's δx_0 weight is chosen against the telemetry's noise
    /// (`[control.lqr] noise_aware`, module `scenario::floor`).
    pub noise_aware: bool,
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
    Ok(ControlSettings {
        controller: c.controller,
        rate,
        limits,
        lqr,
        ff,
        offset_free: c.offset_free.unwrap_or(false),
        noise_aware: c.lqr.noise_aware.unwrap_or(false),
    })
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

/// Validates `[sensors]` into the telemetry settings of simulated runs.
pub(super) fn telemetry(
    f: &super::schema::SensorsFile,
) -> Result<crate::estimate::telemetry::TelemetryConfig, ConfigError> {
    use crate::estimate::telemetry::{SensorSet, TelemetryConfig};
    let d = TelemetryConfig::default();
    let nonneg = |field: &str, v: Option<f64>, default: f64| -> Result<f64, ConfigError> {
        let v = v.unwrap_or(default);
        if v.is_finite() && v >= 0.0 { Ok(v) } else { Err(invalid(field, v, "must be finite and >= 0")) }
    };
    let loss = nonneg("sensors.loss", f.loss, d.loss)?;
    if loss >= 1.0 {
        return Err(invalid("sensors.loss", loss, "must be < 1"));
    }
    let mut noise = d.noise;
    noise.position = nonneg("sensors.position_sigma", f.position_sigma, noise.position)?;
    noise.velocity = nonneg("sensors.velocity_sigma", f.velocity_sigma, noise.velocity)?;
    noise.attitude =
        nonneg("sensors.attitude_sigma_deg", f.attitude_sigma_deg, noise.attitude.to_degrees())?.to_radians();
    noise.body_rates =
        nonneg("sensors.body_rate_sigma_deg", f.body_rate_sigma_deg, noise.body_rates.to_degrees())?.to_radians();
    noise.specific_force = nonneg("sensors.specific_force_sigma", f.specific_force_sigma, noise.specific_force)?;
    Ok(TelemetryConfig {
        rate: positive("sensors.rate", f.rate, d.rate)?,
        latency: nonneg("sensors.latency", f.latency, d.latency)?,
        loss,
        noise,
        sensors: SensorSet { specific_force: f.accelerometer.unwrap_or(true), ..SensorSet::default() },
        seed: f.seed.unwrap_or(d.seed),
    })
}
