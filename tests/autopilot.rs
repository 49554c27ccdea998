//! The emulated PX4-like autopilot: the offboard handshake, acknowledgements, the loss
//! failsafe, and the onboard attitude loop.
#![allow(non_snake_case)]

use mavlink::dialects::common::{COMMAND_LONG_DATA, MavCmd, MavMessage, MavResult};
use nalgebra::{Matrix3, Vector3};
use skyhose::emulator::{Airframe, Autopilot, Mode, VehicleState};
use skyhose::link::codec::{AttitudeSetpoint, PX4_MAIN_MODE_OFFBOARD, Telemetry, attitude_target, decode};
use skyhose::math::so3;

fn airframe() -> Airframe {
    Airframe {
        motor_tau: 0.0,
        ..Airframe::new(0.85, Matrix3::from_diagonal(&Vector3::new(0.0557, 0.0557, 0.1050)), 20.0)
    }
}

fn rest() -> VehicleState {
    VehicleState { x: Vector3::zeros(), v: Vector3::zeros(), R: Matrix3::identity(), Omega: Vector3::zeros() }
}

fn command(cmd: MavCmd, p1: f32, p2: f32) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        command: cmd,
        param1: p1,
        param2: p2,
        target_system: 2,
        target_component: 1,
        ..Default::default()
    })
}

fn result(replies: &[MavMessage]) -> MavResult {
    match replies {
        [MavMessage::COMMAND_ACK(a)] => a.result,
        other => panic!("expected one COMMAND_ACK, got {other:?}"),
    }
}

fn setpoint(R: Matrix3<f64>, thrust: f64) -> MavMessage {
    attitude_target(&AttitudeSetpoint { R, Omega: None, thrust }, 2, 0)
}

#[test]
fn offboard_needs_a_fresh_setpoint_and_every_command_is_acknowledged() {
    let mut ap = Autopilot::new(2, airframe(), Vector3::zeros());
    let gcs = (255, 190);
    assert_eq!(
        result(&ap.handle(0.0, gcs, &command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0), &rest())),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert!(ap.armed());
    let offboard = command(MavCmd::MAV_CMD_DO_SET_MODE, 1.0, PX4_MAIN_MODE_OFFBOARD as f32);
    assert_eq!(
        result(&ap.handle(0.1, gcs, &offboard, &rest())),
        MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
        "no stream yet"
    );
    // PX4's rule: one setpoint fresher than COM_OF_LOSS_T (1 s) makes OFFBOARD available.
    ap.handle(0.2, gcs, &setpoint(Matrix3::identity(), 0.42), &rest());
    assert_eq!(
        result(&ap.handle(1.25, gcs, &offboard, &rest())),
        MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
        "the setpoint is 1.05 s old"
    );
    ap.handle(1.24, gcs, &setpoint(Matrix3::identity(), 0.42), &rest());
    assert_eq!(result(&ap.handle(1.25, gcs, &offboard, &rest())), MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(ap.mode(), Mode::Offboard);
    assert_eq!(
        decode(&ap.heartbeat()).unwrap(),
        Telemetry::Heartbeat { custom_mode: u32::from(PX4_MAIN_MODE_OFFBOARD) << 16, armed: true }
    );
    assert_eq!(
        result(&ap.handle(1.3, gcs, &command(MavCmd::MAV_CMD_DO_REPOSITION, 0.0, 0.0), &rest())),
        MavResult::MAV_RESULT_UNSUPPORTED
    );
    // SET_MESSAGE_INTERVAL and REQUEST_MESSAGE are the fleet's (it owns the streams):
    // tests/fleet.rs.
    // Setpoints for another vehicle are ignored.
    let mut other = setpoint(Matrix3::identity(), 0.9);
    if let MavMessage::SET_ATTITUDE_TARGET(sp) = &mut other {
        sp.target_system = 3;
    }
    assert!(ap.handle(1.3, gcs, &other, &rest()).is_empty());
}

#[test]
fn losing_the_setpoint_stream_holds_then_lands() {
    let mut ap = Autopilot::new(2, airframe(), Vector3::zeros());
    let gcs = (255, 190);
    ap.handle(0.0, gcs, &command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0), &rest());
    for k in 0..60 {
        ap.handle(k as f64 * 0.02, gcs, &setpoint(Matrix3::identity(), 0.42), &rest());
    }
    ap.handle(1.2, gcs, &command(MavCmd::MAV_CMD_DO_SET_MODE, 1.0, 6.0), &rest());
    assert_eq!(ap.mode(), Mode::Offboard);
    // The stream stops at 1.18 s.
    ap.tick(2.0, &rest());
    assert_eq!(ap.mode(), Mode::Offboard, "within the 1 s loss time");
    ap.tick(2.25, &rest());
    assert_eq!(ap.mode(), Mode::Hold);
    ap.tick(7.0, &rest());
    assert_eq!(ap.mode(), Mode::Hold);
    ap.tick(7.3, &rest());
    assert_eq!(ap.mode(), Mode::Land);
}

#[test]
fn the_attitude_loop_tracks_the_setpoint() {
    let mut ap = Autopilot::new(2, airframe(), Vector3::zeros());
    let gcs = (255, 190);
    ap.handle(0.0, gcs, &command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0), &rest());
    let target = so3::exp(&Vector3::new(0.3, -0.2, 0.5));
    let mut s = rest();
    let J = airframe().J;
    let dt = 1e-3;
    for k in 0..60 {
        ap.handle(k as f64 * 0.02, gcs, &setpoint(target, 0.5), &s);
    }
    ap.handle(1.2, gcs, &command(MavCmd::MAV_CMD_DO_SET_MODE, 1.0, 6.0), &s);
    let mut t: f64 = 1.2;
    let mut f = 0.0;
    while t < 2.2 {
        if ((t * 1000.0).round() as i64) % 20 == 0 {
            ap.handle(t, gcs, &setpoint(target, 0.5), &s);
        }
        let (thrust, M) = ap.control(&s, 9.81, dt);
        f = thrust;
        // Rigid-body attitude: J Ω̇ = M − Ω × JΩ, Ṙ = R Ω^.
        let W_dot = J.try_inverse().unwrap() * (M - s.Omega.cross(&(J * s.Omega)));
        s.Omega += W_dot * dt;
        s.R *= so3::exp(&(s.Omega * dt));
        t += dt;
    }
    let err = so3::log(&(target.transpose() * s.R)).norm();
    eprintln!("attitude error after 1 s of OFFBOARD: {err:.2e} rad");
    assert!(err < 1e-3, "{err}");
    assert!((f - 10.0).abs() < 1e-9, "thrust 0.5 of 20 N");
}

#[test]
fn rate_setpoints_and_thrust_body_follow_px4_semantics() {
    use mavlink::dialects::common::AttitudeTargetTypemask;
    let mut ap = Autopilot::new(2, airframe(), Vector3::zeros());
    let gcs = (255, 190);
    ap.handle(0.0, gcs, &command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0), &rest());
    // Rates + thrust (mask 128 | 32): FRD rates (0.5, 0, 0), thrust from thrust_body = (0, 0, −0.3).
    let rates = |t: f64, ap: &mut Autopilot, s: &VehicleState| {
        let mut msg = setpoint(Matrix3::identity(), 0.9);
        if let MavMessage::SET_ATTITUDE_TARGET(sp) = &mut msg {
            sp.type_mask = AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE
                | AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_THRUST_BODY_SET;
            (sp.body_roll_rate, sp.body_pitch_rate, sp.body_yaw_rate) = (0.5, 0.0, 0.0);
            sp.thrust_body = [0.0, 0.0, -0.3];
        }
        ap.handle(t, gcs, &msg, s);
    };
    let mut s = rest();
    for k in 0..60 {
        rates(k as f64 * 0.02, &mut ap, &s);
    }
    ap.handle(1.2, gcs, &command(MavCmd::MAV_CMD_DO_SET_MODE, 1.0, 6.0), &s);
    assert_eq!(ap.mode(), Mode::Offboard);
    let J = airframe().J;
    let mut f = 0.0;
    for k in 0..500 {
        if k % 20 == 0 {
            rates(1.2 + k as f64 * 1e-3, &mut ap, &s);
        }
        let (thrust, M) = ap.control(&s, 9.81, 1e-3);
        f = thrust;
        s.Omega += J.try_inverse().unwrap() * (M - s.Omega.cross(&(J * s.Omega))) * 1e-3;
        s.R *= so3::exp(&(s.Omega * 1e-3));
    }
    assert!((s.Omega - Vector3::new(0.5, 0.0, 0.0)).norm() < 1e-3, "roll rate 0.5 (FRD x = FLU x): {:?}", s.Omega);
    assert!((f - 6.0).abs() < 1e-5, "thrust_body z = −0.3 of 20 N, not the scalar 0.9: {f}");
}

/// The emulated vehicle's own loops (issue 19) answer the parameter protocol: a PARAM_SET of
/// a rate gain retunes the loop it flies, and the roll response changes as that gain says.
#[test]
fn a_param_set_retunes_the_native_loops_in_flight() {
    use mavlink::dialects::common::{MavParamType, PARAM_SET_DATA};
    use skyhose::emulator::onboard::{Law, Loops};
    use skyhose::link::profile::Profile;
    for (profile, name, value) in [(Profile::Px4, "MC_ROLLRATE_K", 2.0), (Profile::ArduPilot, "ATC_RAT_RLL_P", 0.27)] {
        let mut a = Autopilot::flying(2, airframe(), Vector3::zeros());
        a.set_profile(profile);
        a.set_loops(Loops::Native);
        let roll_gain = |a: &Autopilot| match a.native().unwrap().law() {
            Law::Px4(l) => l.gains().p.x,
            Law::ArduCopter(l) => l.gains().p.x,
        };
        let before = roll_gain(&a);
        // The loops read their gains at their next step.
        let _ = a.control(&rest(), 9.81, 1e-3);
        let set = MavMessage::PARAM_SET(PARAM_SET_DATA {
            param_value: value as f32,
            target_system: 2,
            target_component: 1,
            param_id: name.into(),
            param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
        });
        let replies = a.handle(0.0, (255, 190), &set, &rest());
        assert!(matches!(&replies[..], [MavMessage::PARAM_VALUE(v)] if (v.param_value - value as f32).abs() < 1e-6));
        let _ = a.control(&rest(), 9.81, 1e-3);
        let after = roll_gain(&a);
        let expected = if profile == Profile::Px4 { 2.0 * before } else { 0.27 };
        assert!((after - expected).abs() < 1e-6, "{profile:?}: roll rate P {before} → {after}, expected {expected}");
    }
}

/// The hover thrust an emulated vehicle reports (PX4 MPC_THR_HOVER, ArduPilot
/// MOT_THST_HOVER) is the command its loops, thrust model and motors need to hold its own
/// weight: checked by flying that command through the loops and motors.
#[test]
fn the_reported_hover_thrust_holds_the_vehicle_up() {
    use skyhose::emulator::onboard::{Goal, Loops, NativeLoops};
    use skyhose::link::profile::Profile;
    let J = Matrix3::from_diagonal(&Vector3::new(0.01, 0.01, 0.018));
    for (profile, curve, model) in [
        (Profile::Px4, 0.0, 0.0),
        (Profile::Px4, 0.5, 0.0),
        (Profile::Px4, 0.0, 0.5),
        (Profile::ArduPilot, 0.65, 0.65),
        (Profile::ArduPilot, 0.3, 0.65),
    ] {
        let frame = Airframe { thrust_curve: curve, ..Airframe::new(0.85, J, 2.5 * 0.85 * 9.81) };
        let mut a = Autopilot::flying(2, frame, Vector3::zeros());
        a.set_profile(profile);
        let model_name = if profile == Profile::Px4 { "THR_MDL_FAC" } else { "MOT_THST_EXPO" };
        assert!(a.params_mut().set(model_name, model));
        a.set_loops(Loops::Native);
        a.learn_hover(9.81);
        let u = a.params().get(profile.hover_thrust_param()).unwrap();
        let mut loops = NativeLoops::new(profile, a.params(), frame.rotors());
        let mut f = 0.0;
        for _ in 0..500 {
            f = loops
                .step(a.params(), Goal::Attitude(Matrix3::identity()), u, &Matrix3::identity(), &Vector3::zeros(), 1e-3)
                .0;
        }
        eprintln!("{profile:?} motors {curve} model {model}: hover thrust {u:.3} gives {f:.3} N");
        assert!(
            (f - 0.85 * 9.81).abs() < 1e-3 * 0.85 * 9.81,
            "{profile:?} motors {curve} model {model}: {u} gives {f} N"
        );
    }
    // The geometric loop flies thrust as asked: the configured share.
    let mut a = Autopilot::flying(2, Airframe::new(0.85, J, 2.5 * 0.85 * 9.81), Vector3::zeros());
    a.learn_hover(9.81);
    assert!((a.params().get("MPC_THR_HOVER").unwrap() - 0.4).abs() < 1e-6);
}
