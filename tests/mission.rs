//! Missions: compiled to one flat trajectory that is smooth and lands where each step says,
//! validated against the safety limits along the whole trajectory, and invalid ones rejected
//! with the step, the field, its value and the reason.

mod common;

use nalgebra::Vector3;
use skyhose::control::DEFAULT_THRUST_FACTOR;
use skyhose::mission::{Formation, Mission, Step, TrackTrajectory, compile, formation_x0, validate};
use skyhose::safety::Limits;

fn demo() -> Mission {
    serde_json::from_str(
        r#"{"name": "demo", "steps": [
            {"kind": "takeoff", "height": 2.5},
            {"kind": "hold", "duration": 3},
            {"kind": "move", "formation": {"offset": [1, 0, 0]}, "duration": 8},
            {"kind": "track", "trajectory": {"kind": "paper", "scale": 0.25, "speed": 0.5}, "duration": 16, "ramp": 4},
            {"kind": "land"}]}"#,
    )
    .unwrap()
}

#[test]
fn the_demo_mission_compiles_to_a_smooth_trajectory_that_passes_validation() {
    let sc = common::scenario("setpoint-2quad");
    let (p, eq) = (&sc.system, sc.equilibrium.clone().unwrap());
    let start = formation_x0(p, &eq, [0.0, 0.0], 2.5);
    let plan = compile(p, &eq, start, &demo()).unwrap();
    plan.trajectory.validate(p).unwrap();
    assert_eq!((plan.takeoff, plan.land, plan.segments.len()), (Some(2.5), true, 3));
    assert!((plan.duration - 27.0).abs() < 1e-12);
    // Where each step ends: the move 1 m along x; the track back where it started.
    let at = |tau: f64| plan.trajectory.sample(p, tau).unwrap();
    let d0 = at(0.0);
    assert!((d0.x[0] - start).norm() < 1e-12);
    let quad_z: Vec<f64> = p.quads().iter().map(|q| d0.x[q.index].z).collect();
    assert!(quad_z.iter().all(|z| (z - 2.5).abs() < 1e-9), "{quad_z:?}");
    assert!((at(11.0).x[0] - start - Vector3::x()).norm() < 1e-12);
    assert!((at(27.0).x[0] - start - Vector3::x()).norm() < 1e-9);
    assert!((at(19.0).x[0] - start - Vector3::x()).norm() > 0.05, "the track moves the team");
    // x_0's derivatives against central differences of the next lower one, across the step
    // boundaries and inside the fades (the envelope product).
    for tau in [3.0, 6.0, 11.0, 12.0, 14.5, 19.0, 25.0, 26.9] {
        let jet = |t: f64| plan.trajectory.x0.jet(t, 4);
        let h = 1e-4;
        for k in 1..4 {
            let fd = (jet(tau + h).derivative(k - 1) - jet(tau - h).derivative(k - 1)) / (2.0 * h);
            let exact = jet(tau).derivative(k);
            assert!((fd - exact).norm() < 1e-5 * (1.0 + exact.norm()), "τ = {tau}, order {k}: {fd} vs {exact}");
        }
    }
    let max_thrust: Vec<f64> = p.quads().iter().map(|q| DEFAULT_THRUST_FACTOR * q.mass * p.g()).collect();
    let a = validate(p, &plan, &Limits::default(), &max_thrust, Some(0.9)).unwrap();
    eprintln!("{a:?}");
    assert!(a.peak_tilt_deg > 0.5 && a.peak_tilt_deg < 35.0, "{a:?}");
    assert!(a.lowest_point > 0.2 && a.min_separation > 0.3);
    assert!((a.duration - (27.0 + 2.0 * 2.5 / 0.5)).abs() < 1e-9);
}

fn rejection(m: &Mission, limits: &Limits, battery: Option<f64>) -> String {
    let sc = common::scenario("setpoint-2quad");
    let (p, eq) = (&sc.system, sc.equilibrium.clone().unwrap());
    let start = formation_x0(p, &eq, [0.0, 0.0], 2.5);
    let max_thrust: Vec<f64> = p.quads().iter().map(|q| DEFAULT_THRUST_FACTOR * q.mass * p.g()).collect();
    let e = compile(p, &eq, start, m).and_then(|plan| validate(p, &plan, limits, &max_thrust, battery).map(|_| ()));
    e.unwrap_err().to_string()
}

#[test]
fn invalid_missions_are_rejected_naming_the_step_and_the_reason() {
    let mut m = demo();
    m.steps[2] = Step::Move { formation: Formation { x0: None, offset: Some([0.0, 0.0, 30.0]) }, duration: 100.0 };
    let e = rejection(&m, &Limits::default(), None);
    assert!(e.starts_with("step 2 (move): geofence = point") && e.contains("outside"), "{e}");

    let mut m = demo();
    m.steps[3] =
        Step::Track { trajectory: TrackTrajectory::Paper { scale: 1.0, speed: 3.0 }, duration: 14.0, ramp: None };
    let e = rejection(&m, &Limits { geofence_min: [-50.0; 3], geofence_max: [50.0; 3], ..Limits::default() }, None);
    assert!(e.starts_with("step 3 (track): ") && (e.contains("tilt") || e.contains("thrust")), "{e}");

    let e = rejection(&demo(), &Limits { min_separation: 100.0, ..Limits::default() }, None);
    assert!(e.starts_with("step 1 (hold): separation = vehicles 0 and 1"), "{e}");

    let e = rejection(&demo(), &Limits::default(), Some(0.2));
    assert!(e.contains("battery = 20 % left"), "{e}");

    let mut m = demo();
    m.steps.swap(0, 1);
    assert!(
        rejection(&m, &Limits::default(), None)
            .starts_with("step 1 (takeoff): kind = takeoff: take-off can only be the first step")
    );
    let mut m = demo();
    m.steps.swap(3, 4);
    assert!(rejection(&m, &Limits::default(), None).starts_with("step 3 (land)"));
    let mut m = demo();
    m.steps[1] = Step::Hold { formation: Some(Formation { x0: Some([5.0, 0.0, 1.0]), offset: None }), duration: 1.0 };
    let e = rejection(&m, &Limits::default(), None);
    assert!(e.starts_with("step 1 (hold): formation = [5, 0, 1]: is ") && e.contains("move there first"), "{e}");
    let mut m = demo();
    m.steps[1] = Step::Hold { formation: None, duration: f64::NAN };
    assert!(rejection(&m, &Limits::default(), None).starts_with("step 1 (hold): duration = NaN"));
    let e = rejection(&Mission { name: None, steps: vec![] }, &Limits::default(), None);
    assert!(e.starts_with("mission: steps = []"), "{e}");
    // A take-off too low for the hose to hang free.
    let mut m = demo();
    m.steps[0] = Step::Takeoff { height: 0.5 };
    let sc = common::scenario("setpoint-2quad");
    let (p, eq) = (&sc.system, sc.equilibrium.clone().unwrap());
    let plan = compile(p, &eq, formation_x0(p, &eq, [0.0, 0.0], 0.5), &m).unwrap();
    let max_thrust = vec![DEFAULT_THRUST_FACTOR * p.quads()[0].mass * p.g(); 2];
    let e = validate(p, &plan, &Limits::default(), &max_thrust, None).unwrap_err().to_string();
    assert!(e.starts_with("step 1 (hold): ground_clearance = lowest hose point"), "{e}");
    // Unknown fields and kinds are refused by the parser, naming them.
    let e = serde_json::from_str::<Mission>(r#"{"steps": [{"kind": "hover", "duration": 1}]}"#).unwrap_err();
    assert!(e.to_string().contains("hover"), "{e}");
}
