//! Vehicle status messages in MAVLink's units (what the emulated vehicles send):
//! SYS_STATUS, BATTERY_STATUS, GLOBAL_POSITION_INT from the home point, ATTITUDE_TARGET.
#![allow(non_snake_case)]

use mavlink::dialects::common::{
    ATTITUDE_TARGET_DATA, AttitudeTargetTypemask, BATTERY_STATUS_DATA, GLOBAL_POSITION_INT_DATA, MavMessage,
    MavSysStatusSensor, SYS_STATUS_DATA,
};
use nalgebra::{Matrix3, Vector3};

use super::battery::Battery;

/// The home of the local frame (PX4 SITL's default): latitude, longitude \[deg\], altitude
/// AMSL \[m\].
pub const HOME: (f64, f64, f64) = (47.397_742, 8.545_594, 488.0);
use crate::link::frames::{attitude_to_mavlink, enu_to_ned};

/// Mean Earth radius for the local tangent-plane offsets \[m\].
const EARTH_RADIUS: f64 = 6_371_000.0;

/// SYS_STATUS with the battery fields.
pub fn sys_status(b: &Battery) -> MavMessage {
    // What a healthy PX4 multicopter reports present, enabled and healthy (a ground station
    // reads a missing health bit as a failure: MAVProxy says "fence breach" without GEOFENCE).
    use MavSysStatusSensor as S;
    let sensors = S::MAV_SYS_STATUS_SENSOR_3D_GYRO
        | S::MAV_SYS_STATUS_SENSOR_3D_ACCEL
        | S::MAV_SYS_STATUS_SENSOR_3D_MAG
        | S::MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
        | S::MAV_SYS_STATUS_SENSOR_GPS
        | S::MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
        | S::MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
        | S::MAV_SYS_STATUS_SENSOR_YAW_POSITION
        | S::MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
        | S::MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
        | S::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
        | S::MAV_SYS_STATUS_GEOFENCE
        | S::MAV_SYS_STATUS_AHRS
        | S::MAV_SYS_STATUS_SENSOR_BATTERY
        | S::MAV_SYS_STATUS_PREARM_CHECK;
    MavMessage::SYS_STATUS(SYS_STATUS_DATA {
        onboard_control_sensors_present: sensors,
        onboard_control_sensors_enabled: sensors,
        onboard_control_sensors_health: sensors,
        voltage_battery: (b.voltage() * 1e3) as u16,
        current_battery: (b.current * 100.0) as i16,
        battery_remaining: (b.remaining() * 100.0).round() as i8,
        ..Default::default()
    })
}

/// BATTERY_STATUS of a pack (total voltage in the first cell slot, others unknown).
pub fn battery_status(b: &Battery) -> MavMessage {
    let mut voltages = [u16::MAX; 10];
    voltages[0] = (b.voltage() * 1e3) as u16;
    MavMessage::BATTERY_STATUS(BATTERY_STATUS_DATA {
        current_consumed: b.used_mah as i32,
        current_battery: (b.current * 100.0) as i16,
        battery_remaining: (b.remaining() * 100.0).round() as i8,
        voltages,
        ..Default::default()
    })
}

/// GLOBAL_POSITION_INT of a model-frame (ENU) position relative to [`HOME`].
pub fn global_position(t: f64, x: &Vector3<f64>, v: &Vector3<f64>, R: &Matrix3<f64>) -> MavMessage {
    let (lat0, lon0, alt0) = HOME;
    let lat = lat0 + (x.y / EARTH_RADIUS).to_degrees();
    let lon = lon0 + (x.x / (EARTH_RADIUS * lat0.to_radians().cos())).to_degrees();
    let v_ned = enu_to_ned(v);
    // Heading of the body x axis, clockwise from north.
    let nose = R * Vector3::x();
    let hdg = (nose.x.atan2(nose.y).to_degrees().rem_euclid(360.0) * 100.0) as u16;
    MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
        time_boot_ms: (t * 1e3).round() as u32,
        lat: (lat * 1e7) as i32,
        lon: (lon * 1e7) as i32,
        alt: ((alt0 + x.z) * 1e3) as i32,
        relative_alt: (x.z * 1e3) as i32,
        vx: (v_ned.x * 100.0) as i16,
        vy: (v_ned.y * 100.0) as i16,
        vz: (v_ned.z * 100.0) as i16,
        hdg,
    })
}

/// ATTITUDE_TARGET echoing the attitude setpoint being tracked.
pub fn attitude_target_echo(t: f64, R: &Matrix3<f64>, thrust: f64) -> MavMessage {
    MavMessage::ATTITUDE_TARGET(ATTITUDE_TARGET_DATA {
        time_boot_ms: (t * 1e3).round() as u32,
        q: attitude_to_mavlink(R),
        thrust: thrust as f32,
        type_mask: AttitudeTargetTypemask::from_bits_truncate(7),
        ..Default::default()
    })
}
