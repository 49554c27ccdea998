//! The cascaded controller: thrust-vector LQR on the hose, attitude tracked onboard by the
//! emulated PX4-like autopilots, commands at 50 Hz as attitude + thrust setpoints.
#![allow(non_snake_case)]

mod common;

use skyhose::control::cascade::{ThrustVectorLqr, thrust_vector_system};
use skyhose::emulator::{Fleet, Mode};
use skyhose::link::codec::{AttitudeSetpoint, attitude_target, px4_set_mode_offboard};

const RATE: usize = 20;

#[test]
fn the_thrust_vector_input_matrix_reproduces_the_attitude_form() {
    // B_F [R e3 | −f R ê3] must equal [B_δf | A_η] on the translational rows.
    let sc = common::scenario("setpoint-2quad");
    let d = sc.trajectory.as_ref().unwrap().sample(&sc.system, 0.0).unwrap();
    let (A, B) = thrust_vector_system(&sc.system, &d);
    assert_eq!((A.nrows(), B.ncols()), (66, 6));
    let lin = skyhose::linearize::linearize(&sc.system, &d);
    let L = lin.layout;
    for (j, q) in d.quads.iter().enumerate() {
        let e3 = nalgebra::Vector3::z();
        let Bj = B.columns(3 * j, 3).into_owned();
        let via_f = &Bj * (q.R * e3);
        let via_eta = &Bj * (-q.R * skyhose::math::so3::hat(&e3) * q.f);
        for r in 0..66 {
            assert!((via_f[r] - lin.B[(r, L.df(j))]).abs() < 1e-9);
            for k in 0..3 {
                assert!((via_eta[(r, k)] - lin.A[(r, L.eta(j) + k)]).abs() < 1e-9);
            }
        }
    }
}

#[test]
fn the_cascade_holds_the_formation_through_onboard_attitude_loops() {
    let sc = common::scenario("setpoint-2quad");
    let p = &sc.system;
    let traj = sc.trajectory.clone().unwrap();
    let mut ctrl = ThrustVectorLqr::new(p, &traj, &ThrustVectorLqr::paper_weights(p), 5.0, 0.01, 25.0).unwrap();
    let mut fleet = Fleet::new(p, sc.initial.clone(), 1, 2.5);
    let max_thrust: Vec<f64> = p.quads().iter().map(|q| 2.5 * q.mass * p.g()).collect();
    let gcs = (255, 190);
    let d = traj.sample(p, 0.0).unwrap();
    let dt = 1e-3;
    for k in 0..12_000 {
        let t = k as f64 * dt;
        if k % RATE == 0 {
            let cmds = ctrl.commands(t, fleet.state()).unwrap();
            for (j, c) in cmds.iter().enumerate() {
                let sp = AttitudeSetpoint { R: c.R, Omega: None, thrust: c.f / max_thrust[j] };
                fleet.receive(j, gcs, &attitude_target(&sp, 1 + j as u8, (t * 1e3) as u32));
            }
        }
        if k == 1100 {
            for j in 0..2 {
                fleet.receive(j, gcs, &px4_set_mode_offboard(1 + j as u8));
            }
            assert!(fleet.autopilots().iter().all(|a| a.mode() == Mode::Offboard));
        }
        assert!(fleet.step(dt));
    }
    let s = fleet.state();
    let x0 = (s.x0 - d.x[0]).norm();
    let psi_q = s.q.iter().zip(&d.q).map(|(q, qd)| 1.0 - qd.dot(q)).fold(0.0, f64::max);
    eprintln!("cascade at 12 s (offboard from 1.1 s): |x0 - x0d| = {x0:.3e} m, max Psi_q = {psi_q:.3e}");
    assert!(x0 < 0.02 && psi_q < 1e-3, "{x0} {psi_q}");
}

#[test]
fn the_latency_benchmark_loop_flies_on_the_estimate_through_mavlink_frames() {
    // The loop `skyhose bench latency` times: frames → decode → EKF → cascade → frames, with
    // three emulated vehicles. Its figures only mean something if it actually holds the hose.
    let f = skyhose::bench::link::service_latency(20.0, false).unwrap();
    eprintln!(
        "bench loop: {} ticks, {:.1} frames/tick, |x0 - x0d| at 20 s = {:.3e} m",
        f.ticks, f.frames_per_tick, f.final_x0_error
    );
    assert_eq!(f.ticks, 2000);
    assert!(f.frames_per_tick > 3.0, "{}", f.frames_per_tick);
    assert!(f.final_x0_error < 0.05, "{}", f.final_x0_error);
}

#[test]
fn a_nan_estimate_gives_commands_that_are_flagged_non_finite() {
    // The service withholds non-finite setpoints (ControlCore::tick → CoreError::NonFinite);
    // this checks the flag it relies on, from a NaN state through the real controller.
    let sc = common::scenario("setpoint-2quad");
    let p = &sc.system;
    let traj = sc.trajectory.clone().unwrap();
    let mut ctrl = ThrustVectorLqr::new(p, &traj, &ThrustVectorLqr::paper_weights(p), 5.0, 0.01, 25.0).unwrap();
    let good = ctrl.commands(0.0, &sc.initial).unwrap();
    assert!(good.iter().all(|c| c.is_finite()));
    let mut bad = sc.initial.clone();
    bad.x0.x = f64::NAN;
    let cmds = ctrl.commands(0.01, &bad).unwrap();
    assert!(cmds.iter().any(|c| !c.is_finite()));
}

/// Dual mode (the service's cascade): the fine gain's answer to a position error of its
/// engage radius takes at most `FINE_THRUST_SHARE` of a vehicle's thrust room, and all of
/// it along the worst direction (checked on the commands over 500 directions); outside the
/// radius the law is the coarse gain's command for command; inside, the fine gain blends
/// in over FINE_BLEND and stays in the hysteresis band.
#[test]
fn the_fine_gain_engages_inside_its_radius_where_it_takes_the_stated_share_of_the_thrust_room() {
    use skyhose::control::fine::FINE_BLEND;
    use skyhose::service::core::{
        CASCADE_R, FINE_GAINS, FINE_THRUST_SHARE, fine_weights, service_cascade, service_weights,
    };
    let sc = common::scenario("setpoint-2quad");
    let p = &sc.system;
    let traj = sc.trajectory.clone().unwrap();
    let max_thrust: Vec<f64> = p.quads().iter().map(|q| 2.5 * q.mass * p.g()).collect();
    let d = traj.sample(p, 0.0).unwrap();
    let desired: Vec<_> = d.quads.iter().map(|q| q.thrust_vector).collect();
    let fine = ThrustVectorLqr::new(p, &traj, &fine_weights(p, FINE_GAINS[0].0), CASCADE_R, 0.01, 25.0).unwrap();
    let r = ThrustVectorLqr::engage_radius(fine.gain(), &desired, &max_thrust, FINE_THRUST_SHARE);
    assert!(r > 0.01 && r < 0.5, "engage radius {r} m");
    let offset = |v: nalgebra::Vector3<f64>| {
        let mut x = d.state();
        x.x0 += v;
        x
    };
    let mut used = 0.0f64;
    let n = 500;
    for k in 0..n {
        // A Fibonacci sphere of directions.
        let z = 1.0 - 2.0 * (k as f64 + 0.5) / n as f64;
        let phi = k as f64 * std::f64::consts::PI * (3.0 - 5f64.sqrt());
        let v = nalgebra::Vector3::new((1.0 - z * z).sqrt() * phi.cos(), (1.0 - z * z).sqrt() * phi.sin(), z);
        let cmds = fine.clone().commands(0.0, &offset(v * r)).unwrap();
        for (j, c) in cmds.iter().enumerate() {
            used = used.max((c.F - desired[j]).norm() / (max_thrust[j] - desired[j].norm()));
        }
    }
    eprintln!("engage radius {r:.4} m; the fine answer there takes {used:.4} of the thrust room at most");
    assert!(used <= FINE_THRUST_SHARE + 1e-9 && used > 0.97 * FINE_THRUST_SHARE, "{used}");

    let (dual, designs) = service_cascade(p, &traj, &max_thrust, &[]).unwrap();
    assert_eq!(designs[0].radius, r);
    let mut dual = dual.with_fine_gain(designs[0].K.clone(), r);
    let mut coarse = ThrustVectorLqr::new(p, &traj, &service_weights(p), CASCADE_R, 0.01, 25.0).unwrap();
    let dt = 0.02;
    let far = offset(nalgebra::Vector3::x() * 3.0 * r);
    for k in 0..75 {
        let t = k as f64 * dt;
        let (a, b) = (dual.commands(t, &far).unwrap(), coarse.commands(t, &far).unwrap());
        assert_eq!(dual.fine_share(), 0.0);
        assert!(a.iter().zip(&b).all(|(a, b)| (a.F - b.F).norm() < 1e-12));
    }
    let near = offset(nalgebra::Vector3::x() * 0.5 * r);
    let t0 = 75.0 * dt;
    let share_at = |dual: &mut ThrustVectorLqr, t: f64, x| {
        dual.commands(t, x).unwrap();
        dual.fine_share()
    };
    for k in 0..=25 {
        let s = share_at(&mut dual, t0 + k as f64 * dt, &near);
        assert!((s - (k + 1) as f64 * dt / FINE_BLEND).abs() < 1e-9, "share {s} after {} s", (k + 1) as f64 * dt);
    }
    for k in 26..=60 {
        share_at(&mut dual, t0 + k as f64 * dt, &near);
    }
    assert_eq!(dual.fine_share(), 1.0);
    let band = offset(nalgebra::Vector3::x() * 1.5 * r);
    assert_eq!(share_at(&mut dual, t0 + 61.0 * dt, &band), 1.0);
    let out = offset(nalgebra::Vector3::x() * 2.5 * r);
    assert!(share_at(&mut dual, t0 + 62.0 * dt, &out) < 1.0);
}
