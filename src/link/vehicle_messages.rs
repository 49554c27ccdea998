//! The messages a PX4 vehicle sends, built from model-frame values (frames converted here):
//! what the emulator streams and what tests feed the codec.
#![allow(non_snake_case)]

use mavlink::dialects::common::{
    ATTITUDE_QUATERNION_DATA, HEARTBEAT_DATA, HIGHRES_IMU_DATA, LOCAL_POSITION_NED_DATA, MavEstimatorType, MavFrame,
    MavMessage, MavModeFlag, ODOMETRY_DATA,
};
use nalgebra::{Matrix3, Vector3};

use super::frames::{attitude_to_mavlink, flu_to_frd};
use super::profile::{PX4_MAIN_MODE_SHIFT, PX4_SUB_MODE_SHIFT};

/// ATTITUDE: the attitude as roll, pitch and yaw (NED/FRD, ZYX) and body rates (what
/// MAVSDK's attitude_euler and MAVProxy's status read).
pub fn attitude_euler(t: f64, R: &Matrix3<f64>, Omega: &Vector3<f64>) -> MavMessage {
    let q = attitude_to_mavlink(R);
    let (w, x, y, z) = (f64::from(q[0]), f64::from(q[1]), f64::from(q[2]), f64::from(q[3]));
    let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
    let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
    let rates = flu_to_frd(Omega);
    MavMessage::ATTITUDE(mavlink::dialects::common::ATTITUDE_DATA {
        time_boot_ms: (t * 1e3).round() as u32,
        roll: roll as f32,
        pitch: pitch as f32,
        yaw: yaw as f32,
        rollspeed: rates.x as f32,
        pitchspeed: rates.y as f32,
        yawspeed: rates.z as f32,
    })
}

/// ATTITUDE_QUATERNION: attitude and body rates (model frames).
pub fn attitude_quaternion(t: f64, R: &Matrix3<f64>, Omega: &Vector3<f64>) -> MavMessage {
    let q = attitude_to_mavlink(R);
    let w = flu_to_frd(Omega);
    MavMessage::ATTITUDE_QUATERNION(ATTITUDE_QUATERNION_DATA {
        time_boot_ms: (t * 1e3).round() as u32,
        q1: q[0],
        q2: q[1],
        q3: q[2],
        q4: q[3],
        rollspeed: w.x as f32,
        pitchspeed: w.y as f32,
        yawspeed: w.z as f32,
        repr_offset_q: [0.0; 4],
    })
}

/// LOCAL_POSITION_NED of a model-frame position and velocity.
pub fn local_position(t: f64, x: &Vector3<f64>, v: &Vector3<f64>) -> MavMessage {
    let (p, u) = (super::frames::enu_to_ned(x), super::frames::enu_to_ned(v));
    MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
        time_boot_ms: (t * 1e3).round() as u32,
        x: p.x as f32,
        y: p.y as f32,
        z: p.z as f32,
        vx: u.x as f32,
        vy: u.y as f32,
        vz: u.z as f32,
    })
}

/// ODOMETRY as PX4 sends it: pose in LOCAL_NED, velocity and rates in BODY_FRD.
pub fn odometry(t: f64, x: &Vector3<f64>, v: &Vector3<f64>, R: &Matrix3<f64>, Omega: &Vector3<f64>) -> MavMessage {
    let (p, v_body, w) = (super::frames::enu_to_ned(x), flu_to_frd(&(R.transpose() * v)), flu_to_frd(Omega));
    let mut unknown = [0.0f32; 21];
    unknown[0] = f32::NAN; // "covariance unknown" per the MAVLink spec
    MavMessage::ODOMETRY(ODOMETRY_DATA {
        time_usec: (t * 1e6).round() as u64,
        x: p.x as f32,
        y: p.y as f32,
        z: p.z as f32,
        q: attitude_to_mavlink(R),
        vx: v_body.x as f32,
        vy: v_body.y as f32,
        vz: v_body.z as f32,
        rollspeed: w.x as f32,
        pitchspeed: w.y as f32,
        yawspeed: w.z as f32,
        pose_covariance: unknown,
        velocity_covariance: unknown,
        frame_id: MavFrame::MAV_FRAME_LOCAL_NED,
        child_frame_id: MavFrame::MAV_FRAME_BODY_FRD,
        reset_counter: 0,
        estimator_type: MavEstimatorType::MAV_ESTIMATOR_TYPE_AUTOPILOT,
        quality: 100,
    })
}

/// HIGHRES_IMU of a model-frame specific force and gyro rate.
pub fn highres_imu(t: f64, specific_force: &Vector3<f64>, gyro: &Vector3<f64>) -> MavMessage {
    let (a, w) = (flu_to_frd(specific_force), flu_to_frd(gyro));
    MavMessage::HIGHRES_IMU(HIGHRES_IMU_DATA {
        time_usec: (t * 1e6).round() as u64,
        xacc: a.x as f32,
        yacc: a.y as f32,
        zacc: a.z as f32,
        xgyro: w.x as f32,
        ygyro: w.y as f32,
        zgyro: w.z as f32,
        ..Default::default()
    })
}

/// A HEARTBEAT as PX4 sends it (quadrotor, PX4 autopilot) in `main_mode`, armed or not.
pub fn px4_heartbeat(main_mode: u8, sub_mode: u8, armed: bool) -> MavMessage {
    use mavlink::dialects::common::{MavAutopilot, MavState, MavType};
    let mut base_mode = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
    if armed {
        base_mode |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
    }
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: (u32::from(main_mode) << PX4_MAIN_MODE_SHIFT) | (u32::from(sub_mode) << PX4_SUB_MODE_SHIFT),
        mavtype: MavType::MAV_TYPE_QUADROTOR,
        autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
        base_mode,
        system_status: if armed { MavState::MAV_STATE_ACTIVE } else { MavState::MAV_STATE_STANDBY },
        mavlink_version: 3,
    })
}

/// The HEARTBEAT of an ArduPilot Copter in custom mode `custom_mode`.
pub fn ardupilot_heartbeat(custom_mode: u32, armed: bool) -> MavMessage {
    use mavlink::dialects::common::{MavAutopilot, MavState, MavType};
    let mut base_mode = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
    if armed {
        base_mode |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
    }
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode,
        mavtype: MavType::MAV_TYPE_QUADROTOR,
        autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
        base_mode,
        system_status: if armed { MavState::MAV_STATE_ACTIVE } else { MavState::MAV_STATE_STANDBY },
        mavlink_version: 3,
    })
}
