//! The pure MAVLink codec: MAVLink messages ↔ domain types in model frames (ENU/FLU), and
//! raw frames ↔ messages. No sockets here; the async tasks only move the bytes.
#![allow(non_snake_case)]

use mavlink::dialects::common::{AttitudeTargetTypemask, MavFrame, MavMessage, MavModeFlag, SET_ATTITUDE_TARGET_DATA};
use mavlink::{MavHeader, MavlinkVersion};
use nalgebra::{Matrix3, Vector3};
use thiserror::Error;

use super::frames::{attitude_from_mavlink, attitude_to_mavlink, flu_to_frd, frd_to_flu, ned_to_enu};
pub use super::vehicle_messages::{attitude_quaternion, highres_imu, local_position, odometry, px4_heartbeat};
use crate::estimate::{Measurement, Observation};

/// PX4's OFFBOARD main mode (defined with PX4's other mode facts in `profile`).
pub use super::profile::PX4_MAIN_MODE_OFFBOARD;

/// A message that cannot be turned into domain data.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum LinkError {
    /// A field is NaN or infinite.
    #[error("{message}.{field} = {value}: not finite")]
    NotFinite {
        /// The message.
        message: &'static str,
        /// The field.
        field: &'static str,
        /// Its value.
        value: f32,
    },
    /// The attitude quaternion is zero or not finite.
    #[error("{message}.q = {q:?}: not a rotation")]
    BadQuaternion {
        /// The message.
        message: &'static str,
        /// The quaternion (w, x, y, z).
        q: [f32; 4],
    },
    /// A field is outside its range.
    #[error("{message}.{field} = {value}: out of range")]
    OutOfRange {
        /// The message.
        message: &'static str,
        /// The field.
        field: &'static str,
        /// Its value.
        value: f32,
    },
    /// A valid message in a form the ground station does not handle.
    #[error("{message}: {what} not supported")]
    Unsupported {
        /// The message.
        message: &'static str,
        /// What.
        what: &'static str,
    },
    /// The bytes are not a MAVLink frame of the common dialect (bad CRC, truncated, unknown).
    #[error("undecodable frame: {0}")]
    Frame(String),
}

/// What a vehicle's message says, in model frames. Times are the vehicle's boot clock \[s\].
#[derive(Debug, Clone, PartialEq)]
pub enum Telemetry {
    /// ATTITUDE_QUATERNION: attitude R_ENU←FLU and body rates (FLU).
    Attitude {
        /// Vehicle time \[s\].
        t: f64,
        /// Attitude.
        R: Matrix3<f64>,
        /// Body rates \[rad/s\].
        Omega: Vector3<f64>,
    },
    /// LOCAL_POSITION_NED: position and velocity (ENU).
    LocalPosition {
        /// Vehicle time \[s\].
        t: f64,
        /// Position \[m\].
        position: Vector3<f64>,
        /// Velocity \[m/s\].
        velocity: Vector3<f64>,
    },
    /// HIGHRES_IMU: accelerometer specific force and gyro rates (FLU).
    Imu {
        /// Vehicle time \[s\].
        t: f64,
        /// Specific force \[m/s²\] (+g along body z at rest, level).
        specific_force: Vector3<f64>,
        /// Gyro rates \[rad/s\].
        gyro: Vector3<f64>,
    },
    /// ATTITUDE_TARGET: the attitude and normalised collective thrust the autopilot is
    /// applying now (in every mode: its own position hold's too), which is what the hose
    /// filter needs as the vehicle's input.
    AttitudeTarget {
        /// Vehicle time \[s\].
        t: f64,
        /// Attitude setpoint R_ENU←FLU.
        R: Matrix3<f64>,
        /// Normalised thrust in \[0, 1\].
        thrust: f64,
    },
    /// ODOMETRY (PX4: pose in LOCAL_NED, velocity and rates in BODY_FRD), in model frames:
    /// the same estimate as LOCAL_POSITION_NED + ATTITUDE_QUATERNION, so the hose filter does
    /// not take it twice (it feeds no measurement).
    Odometry {
        /// Vehicle time \[s\].
        t: f64,
        /// Position (ENU) \[m\].
        position: Vector3<f64>,
        /// Velocity (ENU) \[m/s\].
        velocity: Vector3<f64>,
        /// Attitude R_ENU←FLU.
        R: Matrix3<f64>,
        /// Body rates (FLU) \[rad/s\].
        Omega: Vector3<f64>,
    },
    /// TIMESYNC answer: the vehicle's clock `tc1` and our request's `ts1` mirrored \[ns\].
    TimeSync {
        /// Vehicle time \[ns\].
        tc1: i64,
        /// Our request's time \[ns\].
        ts1: i64,
    },
    /// HEARTBEAT of a vehicle.
    Heartbeat {
        /// The autopilot's custom mode (read through [`super::profile::Profile`]).
        custom_mode: u32,
        /// Armed flag.
        armed: bool,
    },
    /// A well-formed message the ground station does not use.
    Other,
}

fn finite(message: &'static str, fields: &[(&'static str, f32)]) -> Result<(), LinkError> {
    match fields.iter().find(|(_, v)| !v.is_finite()) {
        Some(&(field, value)) => Err(LinkError::NotFinite { message, field, value }),
        None => Ok(()),
    }
}

fn v3(x: f32, y: f32, z: f32) -> Vector3<f64> {
    Vector3::new(x.into(), y.into(), z.into())
}

impl Telemetry {
    /// The vehicle's clock stamp \[s\], for the messages that carry one.
    pub fn stamp(&self) -> Option<f64> {
        match self {
            Self::Attitude { t, .. }
            | Self::LocalPosition { t, .. }
            | Self::Imu { t, .. }
            | Self::AttitudeTarget { t, .. }
            | Self::Odometry { t, .. } => Some(*t),
            Self::Heartbeat { .. } | Self::TimeSync { .. } | Self::Other => None,
        }
    }
}

/// DO_SET_MODE (COMMAND_LONG) asking vehicle `target` for PX4's OFFBOARD main mode.
pub fn px4_set_mode_offboard(target: u8) -> MavMessage {
    MavMessage::COMMAND_LONG(super::profile::Profile::Px4.offboard_request(target))
}

/// Decodes a message into model-frame telemetry; non-finite values are errors naming the
/// field.
pub fn decode(msg: &MavMessage) -> Result<Telemetry, LinkError> {
    Ok(match msg {
        MavMessage::ATTITUDE_QUATERNION(a) => {
            let m = "ATTITUDE_QUATERNION";
            finite(m, &[("rollspeed", a.rollspeed), ("pitchspeed", a.pitchspeed), ("yawspeed", a.yawspeed)])?;
            let q = [a.q1, a.q2, a.q3, a.q4];
            let R = attitude_from_mavlink(q).ok_or(LinkError::BadQuaternion { message: m, q })?;
            let Omega = frd_to_flu(&v3(a.rollspeed, a.pitchspeed, a.yawspeed));
            Telemetry::Attitude { t: f64::from(a.time_boot_ms) * 1e-3, R, Omega }
        }
        MavMessage::LOCAL_POSITION_NED(p) => {
            let fields = [("x", p.x), ("y", p.y), ("z", p.z), ("vx", p.vx), ("vy", p.vy), ("vz", p.vz)];
            finite("LOCAL_POSITION_NED", &fields)?;
            Telemetry::LocalPosition {
                t: f64::from(p.time_boot_ms) * 1e-3,
                position: ned_to_enu(&v3(p.x, p.y, p.z)),
                velocity: ned_to_enu(&v3(p.vx, p.vy, p.vz)),
            }
        }
        MavMessage::HIGHRES_IMU(i) => {
            let fields = [
                ("xacc", i.xacc),
                ("yacc", i.yacc),
                ("zacc", i.zacc),
                ("xgyro", i.xgyro),
                ("ygyro", i.ygyro),
                ("zgyro", i.zgyro),
            ];
            finite("HIGHRES_IMU", &fields)?;
            Telemetry::Imu {
                t: i.time_usec as f64 * 1e-6,
                specific_force: frd_to_flu(&v3(i.xacc, i.yacc, i.zacc)),
                gyro: frd_to_flu(&v3(i.xgyro, i.ygyro, i.zgyro)),
            }
        }
        MavMessage::ATTITUDE_TARGET(a) => {
            let m = "ATTITUDE_TARGET";
            finite(m, &[("thrust", a.thrust)])?;
            if !(0.0..=1.0).contains(&a.thrust) {
                return Err(LinkError::OutOfRange { message: m, field: "thrust", value: a.thrust });
            }
            let q = a.q;
            let R = attitude_from_mavlink(q).ok_or(LinkError::BadQuaternion { message: m, q })?;
            Telemetry::AttitudeTarget { t: f64::from(a.time_boot_ms) * 1e-3, R, thrust: a.thrust.into() }
        }
        MavMessage::ODOMETRY(o) => {
            let m = "ODOMETRY";
            let fields = [
                ("x", o.x),
                ("y", o.y),
                ("z", o.z),
                ("vx", o.vx),
                ("vy", o.vy),
                ("vz", o.vz),
                ("rollspeed", o.rollspeed),
                ("pitchspeed", o.pitchspeed),
                ("yawspeed", o.yawspeed),
            ];
            finite(m, &fields)?;
            if o.frame_id != MavFrame::MAV_FRAME_LOCAL_NED || o.child_frame_id != MavFrame::MAV_FRAME_BODY_FRD {
                return Err(LinkError::Unsupported { message: m, what: "frames other than LOCAL_NED / BODY_FRD" });
            }
            let q = o.q;
            let R = attitude_from_mavlink(q).ok_or(LinkError::BadQuaternion { message: m, q })?;
            Telemetry::Odometry {
                t: o.time_usec as f64 * 1e-6,
                position: ned_to_enu(&v3(o.x, o.y, o.z)),
                velocity: R * frd_to_flu(&v3(o.vx, o.vy, o.vz)),
                R,
                Omega: frd_to_flu(&v3(o.rollspeed, o.pitchspeed, o.yawspeed)),
            }
        }
        MavMessage::TIMESYNC(ts) if ts.tc1 != 0 => Telemetry::TimeSync { tc1: ts.tc1, ts1: ts.ts1 },
        MavMessage::HEARTBEAT(h) => Telemetry::Heartbeat {
            custom_mode: h.custom_mode,
            armed: h.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED),
        },
        _ => Telemetry::Other,
    })
}

/// The estimator's measurements in a telemetry message from quadrotor `quad`, stamped `t`
/// (the ground clock, after the vehicle's clock is mapped to it).
pub fn measurements(telemetry: &Telemetry, quad: usize, t: f64) -> Vec<Measurement> {
    let m = |observation| Measurement { t, quad, observation };
    match telemetry {
        Telemetry::Attitude { R, Omega, .. } => vec![m(Observation::Attitude(*R)), m(Observation::BodyRates(*Omega))],
        Telemetry::LocalPosition { position, velocity, .. } => {
            vec![m(Observation::Position(*position)), m(Observation::Velocity(*velocity))]
        }
        Telemetry::Imu { specific_force, .. } => vec![m(Observation::SpecificForce(*specific_force))],
        Telemetry::AttitudeTarget { .. }
        | Telemetry::Odometry { .. }
        | Telemetry::TimeSync { .. }
        | Telemetry::Heartbeat { .. }
        | Telemetry::Other => vec![],
    }
}

/// An attitude and collective-thrust setpoint in model frames.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeSetpoint {
    /// Desired attitude R_ENU←FLU.
    pub R: Matrix3<f64>,
    /// Body-rate feed-forward (FLU) \[rad/s\]; `None` ignores rates (mask 7).
    pub Omega: Option<Vector3<f64>>,
    /// Normalised collective thrust in \[0, 1\].
    pub thrust: f64,
}

/// SET_ATTITUDE_TARGET for `target_system` (PX4 semantics: attitude + thrust, type mask 7
/// when rates are ignored, 0 with rate feed-forward; thrust also as thrust_body = (0, 0, −T)).
pub fn attitude_target(sp: &AttitudeSetpoint, target_system: u8, time_boot_ms: u32) -> MavMessage {
    let rates = sp.Omega.map(|w| flu_to_frd(&w)).unwrap_or_else(Vector3::zeros);
    let mask = if sp.Omega.is_some() {
        AttitudeTargetTypemask::empty()
    } else {
        AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
            | AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
            | AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE
    };
    let thrust = sp.thrust.clamp(0.0, 1.0) as f32;
    MavMessage::SET_ATTITUDE_TARGET(SET_ATTITUDE_TARGET_DATA {
        time_boot_ms,
        q: attitude_to_mavlink(&sp.R),
        body_roll_rate: rates.x as f32,
        body_pitch_rate: rates.y as f32,
        body_yaw_rate: rates.z as f32,
        thrust,
        target_system,
        target_component: 1,
        type_mask: mask,
        thrust_body: [0.0, 0.0, -thrust],
    })
}

/// Serialises one message as a MAVLink 2 frame.
pub fn to_frame(header: MavHeader, msg: &MavMessage) -> Vec<u8> {
    let mut out = Vec::with_capacity(64);
    // Writing into a Vec cannot fail.
    let _ = mavlink::write_versioned_msg(&mut out, MavlinkVersion::V2, header, msg);
    out
}

/// Parses one MAVLink 2 frame (the whole slice).
pub fn from_frame(bytes: &[u8]) -> Result<(MavHeader, MavMessage), LinkError> {
    let mut reader = mavlink::MavlinkReader::new(bytes);
    reader.read_message(MavlinkVersion::V2).map_err(|e| LinkError::Frame(format!("{e:?}")))
}
