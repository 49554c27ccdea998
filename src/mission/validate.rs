//! Checks a compiled mission against the safety limits along its whole flat trajectory
//! (sampled every [`SAMPLE_DT`] and at every step's end): every desired state reachable by
//! the flatness map, every hose point and vehicle inside the geofence and above the ground,
//! thrust within its margin, tilt, separation, the battery, and the dynamics residual of
//! the desired motion (exact flatness, or the long-hose planner: [`Method`]). The first
//! failure is reported with its step, the quantity, its value and the limit.

use nalgebra::Vector3;
use serde::Serialize;

use super::plan::{MissionError, Plan, Segment};
use crate::flatness::closure::RESIDUAL_TOLERANCE;
use crate::flatness::{Equilibrium, FlatSample, Method};
use crate::model::SystemParams;
use crate::safety::Limits;

/// Sampling step of the validation \[s\].
pub const SAMPLE_DT: f64 = 0.05;

/// Most samples of one move (a move over 50 s is sampled more coarsely).
pub const MOVE_SAMPLES: usize = 1000;

/// Samples per period of a track's fastest sine.
pub const SAMPLES_PER_PERIOD: f64 = 32.0;

/// Coarsest sampling step of a track \[s\].
pub const MAX_SAMPLE_DT: f64 = 1.0;

/// Most samples checked along one mission: a bound on validation's cost (each is one
/// evaluation of the flatness map, tens of microseconds at n = 10).
pub const MAX_SAMPLES: usize = 20_000;

/// Step of the five-point stencil the dynamics residual is measured with \[s\].
pub const RESIDUAL_STEP: f64 = 0.01;

/// Exact flatness's residual is measured at every this-many validation samples (the
/// planner's at every one).
pub const RESIDUAL_STRIDE: usize = 8;

/// Climb and descent speed assumed for take-off and landing time estimates \[m/s\].
pub const VERTICAL_SPEED: f64 = 0.5;

/// What validation found (the extremes along the flown trajectory).
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct Assessment {
    /// Largest tilt of any vehicle \[deg\].
    pub peak_tilt_deg: f64,
    /// Largest thrust as a fraction of the vehicle's maximum.
    pub peak_thrust_fraction: f64,
    /// Smallest distance between vehicles \[m\].
    pub min_separation: f64,
    /// Lowest hose point in flight \[m\].
    pub lowest_point: f64,
    /// Bounding box of every point: min and max corners \[m\].
    pub extent: [[f64; 3]; 2],
    /// Estimated duration, take-off and landing included \[s\].
    pub duration: f64,
    /// Estimated battery used (fraction of a full one).
    pub battery_use: f64,
    /// How the desired states were computed: exact flatness, or the long-hose planner.
    pub method: Method,
    /// Largest dynamics residual of the desired motion over the samples \[m/s²\]: how far
    /// the hose points' accelerations are from those that balance their forces
    /// ([`crate::flatness::dynamics_residual`]); refused above
    /// [`RESIDUAL_TOLERANCE`].
    pub dynamics_residual: f64,
}

/// Validates `plan` for system `p` (flying `formation`'s shape) against `limits`, vehicles
/// giving at most `max_thrust[j]` \[N\], with `battery` (fraction left, the lowest of the
/// team; None: unknown, taken as full).
pub fn validate(
    p: &SystemParams,
    plan: &Plan,
    limits: &Limits,
    max_thrust: &[f64],
    battery: Option<f64>,
) -> Result<Assessment, MissionError> {
    let mut a = Assessment {
        peak_tilt_deg: 0.0,
        peak_thrust_fraction: 0.0,
        min_separation: f64::INFINITY,
        lowest_point: f64::INFINITY,
        extent: [[f64::INFINITY; 3], [f64::NEG_INFINITY; 3]],
        duration: plan.duration,
        battery_use: 0.0,
        method: Method::for_system(p),
        dynamics_residual: 0.0,
    };
    // The cheap checks first: the battery (from the duration), then what sampling will cost.
    battery_check(p, plan, limits, battery, &mut a)?;
    let times = sample_times(plan)?;
    let max_tilt = limits.max_tilt_deg.to_radians();
    // The residual at every sample of the planner's motion; exact flatness is exact to
    // round-off, so every RESIDUAL_STRIDE-th of its samples (each costs four more).
    let stride = if a.method == Method::Exact { RESIDUAL_STRIDE } else { 1 };
    for (m, (tau, step, kind)) in times.into_iter().enumerate() {
        let fail = |field: &str, value: String, reason: String| {
            MissionError::at(step, kind, field, value, &format!("{reason} at τ = {tau:.2} s"))
        };
        let reachable = |e: crate::flatness::TrajectoryError| {
            fail("trajectory", "(flat outputs)".into(), format!("not reachable: {e}"))
        };
        let d = plan.trajectory.sample(p, tau).map_err(reachable)?;
        if m % stride == 0 {
            let around = [-2.0, -1.0, 0.0, 1.0, 2.0]
                .map(|k| if k == 0.0 { Ok(d.clone()) } else { plan.trajectory.sample(p, tau + k * RESIDUAL_STEP) })
                .into_iter()
                .collect::<Result<Vec<FlatSample>, _>>()
                .map_err(reachable)?;
            let (residual, _) = crate::flatness::dynamics_residual(&around, RESIDUAL_STEP);
            a.dynamics_residual = a.dynamics_residual.max(residual);
            if residual.is_nan() || residual > RESIDUAL_TOLERANCE {
                return Err(fail(
                    "dynamics_residual",
                    format!("{residual:.2e} m/s²"),
                    format!(
                        "the desired motion ({}) is off the hose's dynamics by more than {RESIDUAL_TOLERANCE} m/s²: \
                         make the step slower",
                        a.method.describe()
                    ),
                ));
            }
        }
        let d = &d;
        for (k, x) in d.x.iter().enumerate() {
            if !limits.inside(x, 0.0) {
                return Err(fail(
                    "geofence",
                    format!("point {k} at [{:.2}, {:.2}, {:.2}] m", x.x, x.y, x.z),
                    format!("outside {:?} .. {:?}", limits.geofence_min, limits.geofence_max),
                ));
            }
            for c in 0..3 {
                a.extent[0][c] = a.extent[0][c].min(x[c]);
                a.extent[1][c] = a.extent[1][c].max(x[c]);
            }
            a.lowest_point = a.lowest_point.min(x.z);
        }
        let lowest = d.x.iter().map(|x| x.z).fold(f64::INFINITY, f64::min);
        if lowest < limits.ground + limits.ground_clearance {
            return Err(fail(
                "ground_clearance",
                format!("lowest hose point {lowest:.2} m"),
                format!("below the ground ({}) + {} m", limits.ground, limits.ground_clearance),
            ));
        }
        for (j, q) in d.quads.iter().enumerate() {
            let fraction = q.f / max_thrust[j];
            a.peak_thrust_fraction = a.peak_thrust_fraction.max(fraction);
            if !(q.f > 0.0 && fraction <= 1.0 - limits.thrust_margin) {
                return Err(fail(
                    "thrust",
                    format!("vehicle {j}: {:.1} N = {:.0} % of its maximum", q.f, 100.0 * fraction),
                    format!("exceeds the {:.0} % allowed", 100.0 * (1.0 - limits.thrust_margin)),
                ));
            }
            let tilt = (q.R * Vector3::z()).z.clamp(-1.0, 1.0).acos();
            a.peak_tilt_deg = a.peak_tilt_deg.max(tilt.to_degrees());
            if tilt > max_tilt {
                return Err(fail(
                    "tilt",
                    format!("vehicle {j}: {:.1}°", tilt.to_degrees()),
                    format!("exceeds {}°", limits.max_tilt_deg),
                ));
            }
        }
        for j in 0..d.quads.len() {
            for k in j + 1..d.quads.len() {
                let s = (d.x[d.quads[j].index] - d.x[d.quads[k].index]).norm();
                a.min_separation = a.min_separation.min(s);
                if s < limits.min_separation {
                    return Err(fail(
                        "separation",
                        format!("vehicles {j} and {k}: {s:.2} m"),
                        format!("below {} m", limits.min_separation),
                    ));
                }
            }
        }
    }
    Ok(a)
}

/// The battery the mission needs (its duration, take-off and landing included) against what
/// is left, less the reserve.
fn battery_check(
    p: &SystemParams,
    plan: &Plan,
    limits: &Limits,
    battery: Option<f64>,
    a: &mut Assessment,
) -> Result<(), MissionError> {
    // Take-off and landing: a vertical climb and descent of the vehicles' height.
    let quad_height = p.quads().iter().map(|q| formation_height(plan, p, q.index)).fold(0.0, f64::max) - limits.ground;
    let vertical =
        [plan.takeoff.is_some(), plan.land].iter().filter(|b| **b).count() as f64 * quad_height / VERTICAL_SPEED;
    a.duration = plan.duration + vertical;
    a.battery_use = a.duration / limits.endurance;
    let left = battery.unwrap_or(1.0);
    if a.battery_use > left - limits.battery_reserve {
        let (step, kind) = (plan.segments.last().map_or(0, |s| s.step), "mission");
        return Err(MissionError::at(
            step,
            kind,
            "battery",
            format!("{:.0} % left", 100.0 * left),
            &format!(
                "the mission needs ~{:.0} % ({:.0} s) and {:.0} % must remain",
                100.0 * a.battery_use,
                a.duration,
                100.0 * limits.battery_reserve
            ),
        ));
    }
    Ok(())
}

/// When to check the trajectory: (τ, step, kind), at most [`MAX_SAMPLES`].
///
/// - a hold: its start and end (the desired state is constant through it: every move and
///   every track's envelope has finished);
/// - a move: every [`SAMPLE_DT`], at most [`MOVE_SAMPLES`] (a move longer than 50 s is slow:
///   its k-th derivatives scale as duration^−k);
/// - a track: its ramps as moves, between them [`SAMPLES_PER_PERIOD`] per period of its fastest
///   sine, no finer than [`SAMPLE_DT`] and no coarser than [`MAX_SAMPLE_DT`].
///
/// A mission needing more is refused before any is taken, so checking costs at most
/// [`MAX_SAMPLES`] evaluations of the flatness map whatever the mission's length.
pub fn sample_times(plan: &Plan) -> Result<Vec<(f64, usize, &'static str)>, MissionError> {
    let spans = |s: &Segment| -> Vec<(f64, f64, usize)> {
        let len = s.end - s.start;
        let moving = |a: f64, b: f64| ((b - a) / SAMPLE_DT).ceil().clamp(1.0, MOVE_SAMPLES as f64) as usize;
        match s.kind {
            "hold" => vec![(s.start, s.end, 1)],
            "track" => {
                let (r, f) = (s.ramp.min(len / 2.0), s.max_frequency);
                let dt = if f > 0.0 {
                    (1.0 / (SAMPLES_PER_PERIOD * f)).clamp(SAMPLE_DT, MAX_SAMPLE_DT)
                } else {
                    MAX_SAMPLE_DT
                };
                let (a, b) = (s.start + r, s.end - r);
                let middle = ((b - a) / dt).ceil().max(1.0) as usize;
                vec![(s.start, a, moving(s.start, a)), (a, b, middle), (b, s.end, moving(b, s.end))]
            }
            _ => vec![(s.start, s.end, moving(s.start, s.end))],
        }
    };
    let all: Vec<(&Segment, (f64, f64, usize))> =
        plan.segments.iter().flat_map(|s| spans(s).into_iter().map(move |sp| (s, sp))).collect();
    let total: usize = all.iter().map(|(_, (_, _, n))| n + 1).sum();
    if total > MAX_SAMPLES {
        return Err(MissionError {
            step: None,
            kind: "mission",
            field: "steps".into(),
            value: format!("{total} samples to check"),
            reason: format!(
                "checking the mission's moves and tracks needs more than {MAX_SAMPLES} samples \
                 (tracks are checked {SAMPLES_PER_PERIOD} times per period of their fastest sine): \
                 shorten them, slow them or split the mission"
            ),
        });
    }
    let mut times = Vec::with_capacity(total);
    for (s, (a, b, n)) in all {
        times.extend((0..=n).map(|k| (a + (b - a) * k as f64 / n as f64, s.step, s.kind)));
    }
    if times.is_empty() {
        times.push((0.0, plan.segments.first().map_or(0, |s| s.step), "takeoff"));
    }
    Ok(times)
}

fn formation_height(plan: &Plan, p: &SystemParams, index: usize) -> f64 {
    plan.trajectory.sample(p, 0.0).map_or(0.0, |d| d.x[index].z)
}

/// The formation of `shape` (an equilibrium of the scenario) translated so that its
/// vehicles' mean is at horizontal position `xy` and height `z`: x_0 of that formation.
pub fn formation_x0(p: &SystemParams, shape: &Equilibrium, xy: [f64; 2], z: f64) -> Vector3<f64> {
    let n = p.n_q() as f64;
    let mean = p.quads().iter().map(|q| shape.x[q.index]).sum::<Vector3<f64>>() / n;
    shape.x[0] + Vector3::new(xy[0], xy[1], z) - mean
}
