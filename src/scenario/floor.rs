//! The closed-loop floor of a scenario's flight on the EKF (module `estimate::floor`): its
//! telemetry (sensors, noise, rate), the filter's process noise and the controller's gain,
//! about the desired state at time `t`.
#![allow(non_snake_case)]

use nalgebra::DMatrix;

use super::FlightError;
use crate::config::Scenario;
use crate::control::fine::EngageRadius;
use crate::control::{Controller, LqrWeights, solve_time_invariant};
use crate::estimate::floor::{Floor, FloorError, closed_loop_floor};
use crate::estimate::observability::SensorKind;
use crate::estimate::{EkfConfig, telemetry::SensorSet};
use crate::linearize::linearize;

/// The sensor kinds a set holds.
pub fn sensor_kinds(s: &SensorSet) -> Vec<SensorKind> {
    [
        (s.position, SensorKind::Position),
        (s.velocity, SensorKind::Velocity),
        (s.attitude, SensorKind::Attitude),
        (s.body_rates, SensorKind::BodyRates),
        (s.specific_force, SensorKind::SpecificForce),
    ]
    .into_iter()
    .filter_map(|(on, k)| on.then_some(k))
    .collect()
}

/// The floor of `controller` flown on the EKF `ekf` at `t`; None when the scenario has no
/// trajectory or the law no gain.
pub fn floor_at(
    sc: &Scenario,
    controller: &dyn Controller,
    ekf: &EkfConfig,
    t: f64,
) -> Option<Result<Floor, FloorError>> {
    let d = sc.trajectory.as_ref()?.sample(&sc.system, t).ok()?;
    let K = controller.gain_at(t)?;
    let tel = &sc.telemetry;
    Some(closed_loop_floor(&sc.system, &d, &K, &sensor_kinds(&tel.sensors), &tel.noise, &ekf.process, 1.0 / tel.rate))
}

/// The δx_0 weights `noise_aware` tries: the paper's 0.5 × 10^(k/2), k = 0..=10 (0.5 to 5e4).
pub fn x0_weight_grid() -> Vec<f64> {
    (0..=10).map(|k| 0.5 * 10f64.powf(k as f64 / 2.0)).collect()
}

/// How many standard deviations of command noise must fit in the actuators' headroom.
pub const COMMAND_SIGMAS: f64 = 3.0;

/// The noise-aware choice: the weights flown and the floor they reach, and every candidate.
#[derive(Debug, Clone)]
pub struct NoiseAwareChoice {
    /// The scenario's weights with the chosen δx_0 weight.
    pub weights: LqrWeights,
    /// The chosen δx_0 weight.
    pub x0_weight: f64,
    /// The position error inside which its gain takes over from the configured one, over
    /// the flight (`Lqr::with_fine_gain`): the error whose answer through it takes
    /// [`ERROR_ROOM`] of the thrust's room at the time.
    pub engage: EngageRadius,
    /// Its least value \[m\].
    pub engage_radius: f64,
    /// Its floor.
    pub floor: Floor,
    /// (weight, floor or why none, admissible, engage radius) for every candidate.
    pub candidates: Vec<(f64, Result<Floor, FloorError>, bool, f64)>,
}

/// Issue 18, item 4: the LQR's δx_0 weight chosen against the filter's actual error. The
/// flown error on the estimate is the estimate's noise fed through the gain; the floor
/// (module `estimate::floor`) gives, for each candidate weight, both the steady ‖x_0 − x_0d‖
/// and the command noise. The choice is the weight of least floor whose command noise keeps
/// [`COMMAND_SIGMAS`] standard deviations inside the limits on every axis (moment within
/// `max_moment`, thrust within f_max − f_d): beyond that the loop saturates on noise alone
/// (measured: 5e4 on setpoint-2quad has 1.3 N m per axis RMS against 2 N m and diverges).
/// The floor is taken about the desired state at the run's end (the hold being judged);
/// each candidate is a time-invariant design about that state.
pub fn noise_aware_weights(sc: &Scenario, ekf: &EkfConfig) -> Result<NoiseAwareChoice, FlightError> {
    let traj = sc.trajectory.as_ref().ok_or(FlightError::NoTrajectory)?;
    let p = &sc.system;
    let d = traj.sample(p, sc.run.duration).map_err(|e| FlightError::NoiseAware(format!("{e:?}")))?;
    let lin = linearize(p, &d);
    let tel = &sc.telemetry;
    let base = &sc.control.lqr;
    let (thrust_room, moment_room, room_series) = headroom(sc, traj)?;
    let mut candidates = Vec::new();
    let mut gains = Vec::new();
    for w in x0_weight_grid() {
        let weights = with_x0_weight(base, w);
        let Q = DMatrix::from_diagonal(&weights.Q);
        let R = DMatrix::from_diagonal(&weights.R);
        let P_T = DMatrix::identity(Q.nrows(), Q.nrows()) * weights.P_T;
        let schedule = solve_time_invariant(&lin.A, &lin.B, &Q, &R, &P_T, weights.horizon, weights.grid.max(0.1))
            .map_err(FlightError::Riccati)?;
        let mut K = DMatrix::zeros(lin.B.ncols(), lin.A.nrows());
        schedule.gain_into(0.0, &mut K);
        let floor = closed_loop_floor(p, &d, &K, &sensor_kinds(&tel.sensors), &tel.noise, &ekf.process, 1.0 / tel.rate);
        let ok = floor.as_ref().is_ok_and(|f| {
            COMMAND_SIGMAS * f.moment_axis_rms <= moment_room && COMMAND_SIGMAS * f.thrust_rms <= thrust_room
        });
        candidates.push((w, floor, ok, limit_for(&K, p, thrust_room)));
        gains.push(K);
    }
    let best = candidates
        .iter()
        .zip(&gains)
        .filter(|(c, _)| c.2)
        .filter_map(|((w, f, _, r), K)| f.as_ref().ok().map(|f| (*w, f.clone(), *r, K)))
        .min_by(|a, b| a.1.x0_rms.total_cmp(&b.1.x0_rms));
    let Some((x0_weight, floor, engage_radius, K)) = best else {
        return Err(FlightError::NoiseAware(format!(
            "no δx_0 weight of {:?} keeps {COMMAND_SIGMAS} σ of command noise within the limits",
            x0_weight_grid()
        )));
    };
    let weights = with_x0_weight(base, x0_weight);
    let engage =
        EngageRadius { step: HEADROOM_STEP, values: room_series.iter().map(|room| limit_for(K, p, *room)).collect() };
    Ok(NoiseAwareChoice { weights, x0_weight, engage, engage_radius, floor, candidates })
}

/// Spacing of the samples [`headroom`] takes along the trajectory \[s\].
const HEADROOM_STEP: f64 = 0.02;

/// The least room the desired inputs leave to the limits over the flight: (thrust: the
/// nearer of 0 and f_max from f_jd, moment: max_moment − |M_jd| on the worst axis), and
/// the thrust's room at every [`HEADROOM_STEP`].
fn headroom(sc: &Scenario, traj: &crate::flatness::FlatTrajectory) -> Result<(f64, f64, Vec<f64>), FlightError> {
    let (p, limits) = (&sc.system, &sc.control.limits);
    let steps = (sc.run.duration / HEADROOM_STEP).ceil() as usize;
    let mut moment = f64::INFINITY;
    let mut series = Vec::with_capacity(steps + 1);
    for k in 0..=steps {
        let t = (k as f64 * HEADROOM_STEP).min(sc.run.duration);
        let d = traj.sample(p, t).map_err(|e| FlightError::NoiseAware(format!("{e:?}")))?;
        let mut thrust = f64::INFINITY;
        for (j, q) in d.quads.iter().enumerate() {
            thrust = thrust.min(limits.max_thrust[j] - q.f).min(q.f);
            moment = moment.min(limits.max_moment - q.M.amax());
        }
        series.push(thrust);
    }
    let thrust = series.iter().copied().fold(f64::INFINITY, f64::min);
    Ok((thrust, moment, series))
}

/// The share of the inputs' room a position error may take (the rest for the hose's
/// other errors and the noise).
pub const ERROR_ROOM: f64 = 0.5;

/// The ‖δx_0‖ whose answer through `K` takes [`ERROR_ROOM`] of the room on the most
/// sensitive input (thrust or a moment axis of any vehicle).
fn limit_for(K: &DMatrix<f64>, p: &crate::model::SystemParams, thrust_room: f64) -> f64 {
    let L = crate::linearize::Layout::of(p);
    let gain = |row: usize| K.view((row, 0), (1, 3)).norm();
    let mut limit = f64::INFINITY;
    for j in 0..p.n_q() {
        limit = limit.min(thrust_room / gain(L.df(j)));
    }
    ERROR_ROOM * limit
}

/// `base` with the weight `w` on each δx_0 coordinate (the first three of Q).
fn with_x0_weight(base: &LqrWeights, w: f64) -> LqrWeights {
    let mut weights = base.clone();
    weights.Q.iter_mut().take(3).for_each(|q| *q = w);
    weights
}
