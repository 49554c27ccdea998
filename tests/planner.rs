//! The long-hose planner (flatness/closure.rs) against exact flatness where both work, its
//! dynamics residual, and the mission plans it makes for the long-hose scenarios.

use nalgebra::Vector3;
use skyhose::bench::two_quad_system;
use skyhose::flatness::{
    Equilibrium, FlatSample, FlatTrajectory, Method, TransitionShape, dynamics_residual, required_order,
};
use skyhose::model::SystemParams;

mod common;

/// A move of `d` metres in `duration` s between two formations of the two-quadrotor hose.
fn move_of(p: &SystemParams, d: f64, duration: f64, smoothness: usize) -> FlatTrajectory {
    let span = 0.6;
    let a = Equilibrium::from_positions(p, &[Vector3::zeros(), Vector3::new(span, 0.0, 0.0)], &[0.0, 0.0]).unwrap();
    let b = Equilibrium::from_positions(p, &[Vector3::new(d, 0.0, 0.3), Vector3::new(d + span, 0.0, 0.3)], &[0.0, 0.0])
        .unwrap();
    FlatTrajectory::transition(p, &a, &b, 0.5, duration, TransitionShape::Polynomial { smoothness })
}

/// The largest difference of every state and input between two samples.
fn difference(a: &FlatSample, b: &FlatSample) -> f64 {
    let v = |x: &[Vector3<f64>], y: &[Vector3<f64>]| x.iter().zip(y).map(|(u, w)| (u - w).norm()).fold(0.0, f64::max);
    let mut d = v(&a.x, &b.x).max(v(&a.v, &b.v)).max(v(&a.q, &b.q)).max(v(&a.omega, &b.omega));
    for (qa, qb) in a.quads.iter().zip(&b.quads) {
        d = d.max((qa.R - qb.R).norm()).max((qa.Omega - qb.Omega).norm()).max((qa.f - qb.f).abs());
        d = d.max((qa.M - qb.M).norm());
    }
    d
}

fn samples(p: &SystemParams, traj: &FlatTrajectory, method: Method, t1: f64, h: f64) -> Vec<FlatSample> {
    let steps = (t1 / h).round() as usize;
    (0..=steps).map(|m| traj.sample_by(p, m as f64 * h, method).unwrap()).collect()
}

/// The planner against exact flatness on a 1 m move of the 10-link hose (order 22: exact
/// flatness is accurate there, the planner's order 16 closure is not trivially exact): every
/// state and input to 1e-6 over 8 s or more (4e-4 in 6 s), and both motions balanced to the residual's own precision.
#[test]
fn the_planner_reproduces_exact_flatness_where_both_work() {
    let (p, _, _) = two_quad_system(10, 1.0, 1.0);
    assert_eq!(Method::for_system(&p), Method::Exact);
    let planner = Method::Closed { order: skyhose::flatness::closure::CLOSURE_ORDER };
    for duration in [8.0, 10.0] {
        let traj = move_of(&p, 1.0, duration, required_order(&p));
        let exact = samples(&p, &traj, Method::Exact, duration + 1.0, 0.01);
        let planned = samples(&p, &traj, planner, duration + 1.0, 0.01);
        let worst = exact.iter().zip(&planned).map(|(a, b)| difference(a, b)).fold(0.0, f64::max);
        let (r_exact, _) = dynamics_residual(&exact, 0.01);
        let (r_planned, _) = dynamics_residual(&planned, 0.01);
        eprintln!(
            "1 m in {duration} s, n = 10: planner vs flatness {worst:.2e}; residual exact {r_exact:.2e}, planner {r_planned:.2e} m/s²"
        );
        assert!(worst < 1e-6, "{duration} s: {worst:e}");
        assert!(r_exact < 1e-6 && r_planned < 1e-6, "{r_exact:e} {r_planned:e}");
    }
    // A closure of too low an order is not: the comparison can fail.
    let traj = move_of(&p, 1.0, 8.0, required_order(&p));
    let exact = samples(&p, &traj, Method::Exact, 9.0, 0.01);
    let low = samples(&p, &traj, Method::Closed { order: 8 }, 9.0, 0.01);
    let worst = exact.iter().zip(&low).map(|(a, b)| difference(a, b)).fold(0.0, f64::max);
    let (r_low, _) = dynamics_residual(&low, 0.01);
    assert!(worst > 1e-4 && r_low > 1e-4, "order 8: {worst:e}, residual {r_low:e}");
}

/// Holding a formation the planner is exact at any length: the sample is the hanging
/// equilibrium, point by point.
#[test]
fn holding_a_formation_the_planner_is_the_hanging_equilibrium() {
    for name in ["hose-10m-4quad", "hose-30m-6quad", "hose-50m-8quad"] {
        let sc = common::scenario(name);
        let p = &sc.system;
        assert!(matches!(Method::for_system(p), Method::Closed { .. }), "{name}");
        let eq = sc.equilibrium.clone().unwrap();
        let d = FlatTrajectory::hold(p, &eq).sample(p, 1.0).unwrap();
        let worst_x = d.x.iter().zip(&eq.x).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
        let worst_f = d.quads.iter().zip(&eq.quads).map(|(a, b)| (a.f - b.f).abs()).fold(0.0, f64::max);
        let still = d.v.iter().chain(&d.a).chain(&d.omega).map(|v| v.norm()).fold(0.0, f64::max);
        assert!(worst_x < 1e-9 && worst_f < 1e-9 && still < 1e-12, "{name}: {worst_x:e} {worst_f:e} {still:e}");
    }
}

fn move_mission(d: f64) -> skyhose::mission::Mission {
    serde_json::from_str(&format!(
        r#"{{"steps": [{{"kind": "hold", "duration": 3}}, {{"kind": "move", "formation": {{"offset": [5, 0, 0]}}, "duration": {d}}}, {{"kind": "hold", "duration": 3}}]}}"#
    ))
    .unwrap()
}

/// Issue 20's 5 m move planned for each long hose: accepted, by the planner, within the
/// residual tolerance when slow enough; refused naming the residual when too fast.
#[test]
fn long_hose_moves_are_planned_within_tolerance_and_refused_when_too_fast() {
    use skyhose::flatness::closure::RESIDUAL_TOLERANCE;
    for (name, too_fast, too_fast_field, slow) in [
        ("hose-10m-4quad", 10.0, "dynamics_residual", 15.0),
        ("hose-30m-6quad", 20.0, "dynamics_residual", 30.0),
        ("hose-50m-8quad", 30.0, "dynamics_residual", 40.0),
    ] {
        let sc = common::scenario(name);
        let p = &sc.system;
        let eq = sc.equilibrium.clone().unwrap();
        let mut limits = skyhose::safety::Limits::unbounded();
        limits.max_tilt_deg = 35.0;
        let plan_of = |d: f64| {
            let plan = skyhose::mission::compile(p, &eq, eq.x[0], &move_mission(d)).unwrap();
            skyhose::mission::validate(p, &plan, &limits, &sc.control.limits.max_thrust, None)
        };
        let t = std::time::Instant::now();
        let a = plan_of(slow).unwrap_or_else(|e| panic!("{name} in {slow} s: {e}"));
        eprintln!(
            "{name}: 5 m in {slow} s by {}: residual {:.2e} m/s², peak tilt {:.1}°, thrust {:.2} ({:.2} s to plan and check)",
            a.method.describe(),
            a.dynamics_residual,
            a.peak_tilt_deg,
            a.peak_thrust_fraction,
            t.elapsed().as_secs_f64()
        );
        assert!(matches!(a.method, Method::Closed { .. }));
        assert!(a.dynamics_residual > 0.0 && a.dynamics_residual <= RESIDUAL_TOLERANCE);
        let e = plan_of(too_fast).expect_err(name);
        eprintln!("{name}: 5 m in {too_fast} s: {e}");
        assert_eq!(e.field, too_fast_field, "{name}: {e}");
    }
}

/// The paper's systems keep exact flatness.
#[test]
fn the_paper_scenarios_keep_exact_flatness() {
    for name in ["setpoint-2quad", "setpoint-3quad", "trajectory-2quad"] {
        assert_eq!(Method::for_system(&common::scenario(name).system), Method::Exact, "{name}");
    }
}
