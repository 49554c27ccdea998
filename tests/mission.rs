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

/// The assessment of a mission checked at every `dt` along the whole trajectory (holds
/// included): the reference the validator's adaptive sampling is measured against.
fn densely_assessed(p: &skyhose::model::SystemParams, plan: &skyhose::mission::Plan, dt: f64) -> (f64, f64, f64) {
    let (mut tilt, mut thrust, mut lowest) = (0.0_f64, 0.0_f64, f64::INFINITY);
    let max_thrust: Vec<f64> = p.quads().iter().map(|q| DEFAULT_THRUST_FACTOR * q.mass * p.g()).collect();
    let n = (plan.duration / dt).ceil() as usize;
    for k in 0..=n {
        let d = plan.trajectory.sample(p, plan.duration * k as f64 / n as f64).unwrap();
        lowest = d.x.iter().map(|x| x.z).fold(lowest, f64::min);
        for (j, q) in d.quads.iter().enumerate() {
            thrust = thrust.max(q.f / max_thrust[j]);
            tilt = tilt.max((q.R * Vector3::z()).z.clamp(-1.0, 1.0).acos().to_degrees());
        }
    }
    (tilt, thrust, lowest)
}

#[test]
fn validation_samples_adaptively_and_agrees_with_dense_sampling() {
    use skyhose::mission::{MAX_SAMPLES, sample_times};
    let sc = common::scenario("setpoint-2quad");
    let (p, eq) = (&sc.system, sc.equilibrium.clone().unwrap());
    let start = formation_x0(p, &eq, [0.0, 0.0], 2.5);
    let max_thrust: Vec<f64> = p.quads().iter().map(|q| DEFAULT_THRUST_FACTOR * q.mass * p.g()).collect();
    // The demo plus a long hold, a slow 120 s move and a slow 300 s track.
    let mut m = demo();
    m.steps.insert(4, Step::Hold { formation: None, duration: 600.0 });
    m.steps.insert(5, Step::Move { formation: Formation { x0: None, offset: Some([0.0, 2.0, 0.0]) }, duration: 120.0 });
    m.steps.insert(
        6,
        Step::Track {
            trajectory: TrackTrajectory::Paper { scale: 0.25, speed: 0.2 },
            duration: 300.0,
            ramp: Some(5.0),
        },
    );
    let plan = compile(p, &eq, start, &m).unwrap();
    let times = sample_times(&plan).unwrap();
    let dense = (plan.duration / 0.05) as usize;
    eprintln!("{} samples for {:.0} s (every 0.05 s: {dense})", times.len(), plan.duration);
    assert!(times.len() < dense / 3, "{} samples", times.len());
    let limits = Limits { endurance: 1e5, ..Limits::default() };
    let a = validate(p, &plan, &limits, &max_thrust, None).unwrap();
    let (tilt, thrust, lowest) = densely_assessed(p, &plan, 0.05);
    eprintln!("adaptive {a:?}\ndense tilt {tilt} thrust {thrust} lowest {lowest}");
    assert!((a.peak_tilt_deg - tilt).abs() <= 0.01 * tilt, "tilt {} vs {tilt}", a.peak_tilt_deg);
    assert!((a.peak_thrust_fraction - thrust).abs() <= 0.001 * thrust);
    assert!((a.lowest_point - lowest).abs() <= 1e-3);
    // A mission whose check would need too many samples is refused before any is taken.
    let fast = Mission {
        name: None,
        steps: vec![Step::Track {
            trajectory: TrackTrajectory::Sines {
                axes: [vec![skyhose::mission::Sine { amplitude: 0.01, frequency: 5.0, phase: 0.0 }], vec![], vec![]],
            },
            duration: 1500.0,
            ramp: Some(3.0),
        }],
    };
    let plan = compile(p, &eq, start, &fast).unwrap();
    let e = sample_times(&plan).unwrap_err().to_string();
    assert!(e.starts_with("mission: steps = ") && e.contains(&MAX_SAMPLES.to_string()), "{e}");
}

#[test]
fn the_battery_is_checked_before_the_trajectory_is_sampled() {
    // An hour's hold: the battery refuses it, whatever sampling would find. A take-off too
    // high for the geofence would fail the sampled checks, so the battery's error coming
    // first shows the order.
    let m = Mission { name: None, steps: vec![Step::Hold { formation: None, duration: 3600.0 }] };
    let limits = Limits { geofence_max: [50.0, 50.0, 0.5], ..Limits::default() };
    let e = rejection(&m, &limits, None);
    assert!(e.contains("battery = 100 % left"), "{e}");
    let many = Mission { name: None, steps: vec![Step::Hold { formation: None, duration: 1.0 }; 201] };
    let e = rejection(&many, &Limits::default(), None);
    assert!(e.starts_with("mission: steps = 201 steps: a mission has at most 200 steps"), "{e}");
}
