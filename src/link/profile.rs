//! What differs between autopilots on the same messages: how to ask for the mode that takes
//! attitude + thrust setpoints, and how to read the mode back from HEARTBEAT.custom_mode.
//!
//! - PX4: OFFBOARD (main mode 6 in bits 16–23), thrust normalised 0..1.
//! - ArduPilot Copter: GUIDED_NOGPS (custom mode 20). SET_ATTITUDE_TARGET's thrust is a
//!   climb-rate demand unless parameter GUID_OPTIONS has bit 3 (value 8) set, which makes it
//!   normalised thrust as skyhose sends it: GUID_OPTIONS = 8 on every ArduPilot vehicle, which
//!   the service reads and checks before flying it (`safety::vehicle_params`).

use mavlink::dialects::common::{COMMAND_LONG_DATA, MavCmd};

/// PX4 keeps its main mode in bits 16–23 of HEARTBEAT.custom_mode.
pub(crate) const PX4_MAIN_MODE_SHIFT: u32 = 16;
/// PX4 custom_mode: sub mode in bits 24–31.
pub(crate) const PX4_SUB_MODE_SHIFT: u32 = 24;
/// PX4's OFFBOARD main mode.
pub const PX4_MAIN_MODE_OFFBOARD: u8 = 6;

/// ArduPilot Copter's GUIDED_NOGPS mode number.
pub const ARDUPILOT_GUIDED_NOGPS: u32 = 20;

/// A vehicle's autopilot family.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Profile {
    /// PX4 (the emulated vehicles are PX4-like).
    #[default]
    Px4,
    /// ArduPilot Copter (GUID_OPTIONS = 8).
    ArduPilot,
}

impl std::str::FromStr for Profile {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "px4" => Ok(Profile::Px4),
            "ardupilot" => Ok(Profile::ArduPilot),
            _ => Err(format!("profile {s:?}: expected \"px4\" or \"ardupilot\"")),
        }
    }
}

/// PX4's main mode in a HEARTBEAT custom_mode.
pub fn px4_main_mode(custom_mode: u32) -> u8 {
    ((custom_mode >> PX4_MAIN_MODE_SHIFT) & 0xff) as u8
}

/// PX4's sub mode in a HEARTBEAT custom_mode.
pub fn px4_sub_mode(custom_mode: u32) -> u8 {
    ((custom_mode >> PX4_SUB_MODE_SHIFT) & 0xff) as u8
}

/// DO_SET_MODE with a custom main mode and sub mode.
fn set_mode(target: u8, mode: f32, sub: f32) -> COMMAND_LONG_DATA {
    COMMAND_LONG_DATA {
        command: MavCmd::MAV_CMD_DO_SET_MODE,
        param1: 1.0, // MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        param2: mode,
        param3: sub,
        target_system: target,
        target_component: 1,
        ..Default::default()
    }
}

impl Profile {
    /// The parameter holding its hover thrust, the normalised thrust that holds the vehicle
    /// alone in the air (PX4 MPC_THR_HOVER; ArduPilot MOT_THST_HOVER, which MOT_HOVER_LEARN
    /// keeps learnt).
    pub fn hover_thrust_param(self) -> &'static str {
        match self {
            Profile::Px4 => "MPC_THR_HOVER",
            Profile::ArduPilot => "MOT_THST_HOVER",
        }
    }

    /// DO_SET_MODE asking vehicle `target` for the setpoint-taking mode.
    pub fn offboard_request(self, target: u8) -> COMMAND_LONG_DATA {
        let mode = match self {
            Profile::Px4 => f32::from(PX4_MAIN_MODE_OFFBOARD),
            Profile::ArduPilot => ARDUPILOT_GUIDED_NOGPS as f32,
        };
        COMMAND_LONG_DATA {
            command: MavCmd::MAV_CMD_DO_SET_MODE,
            param1: 1.0, // MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            param2: mode,
            target_system: target,
            target_component: 1,
            ..Default::default()
        }
    }

    /// DO_SET_MODE asking vehicle `target` to hold where it is on its own (PX4 AUTO.LOITER;
    /// ArduPilot LOITER), the team's safe state when the ground station stops.
    pub fn hold_request(self, target: u8) -> COMMAND_LONG_DATA {
        match self {
            Profile::Px4 => set_mode(target, 4.0, 3.0),
            Profile::ArduPilot => set_mode(target, 5.0, 0.0),
        }
    }

    /// DO_SET_MODE asking vehicle `target` to land on its own (PX4 AUTO.LAND; ArduPilot
    /// LAND): a vertical descent, then disarm on touchdown.
    pub fn land_request(self, target: u8) -> COMMAND_LONG_DATA {
        match self {
            Profile::Px4 => set_mode(target, 4.0, 6.0),
            Profile::ArduPilot => set_mode(target, 9.0, 0.0),
        }
    }

    /// The name ([`Self::mode_name`]) of the mode [`Self::hold_request`] asks for.
    pub fn hold_name(self) -> &'static str {
        match self {
            Profile::Px4 => "AUTO.LOITER",
            Profile::ArduPilot => "LOITER",
        }
    }

    /// The name of the mode [`Self::land_request`] asks for.
    pub fn land_name(self) -> &'static str {
        match self {
            Profile::Px4 => "AUTO.LAND",
            Profile::ArduPilot => "LAND",
        }
    }

    /// Whether `custom_mode` is the setpoint-taking mode.
    pub fn is_offboard(self, custom_mode: u32) -> bool {
        match self {
            Profile::Px4 => px4_main_mode(custom_mode) == PX4_MAIN_MODE_OFFBOARD,
            Profile::ArduPilot => custom_mode == ARDUPILOT_GUIDED_NOGPS,
        }
    }

    /// A ground station's name for `custom_mode` (QGroundControl's for PX4, MAVProxy's for
    /// ArduPilot Copter).
    pub fn mode_name(self, custom_mode: u32) -> String {
        match self {
            Profile::Px4 => match (px4_main_mode(custom_mode), px4_sub_mode(custom_mode)) {
                (1, _) => "MANUAL".into(),
                (2, _) => "ALTCTL".into(),
                (3, _) => "POSCTL".into(),
                (4, 2) => "AUTO.TAKEOFF".into(),
                (4, 3) => "AUTO.LOITER".into(),
                (4, 6) => "AUTO.LAND".into(),
                (4, s) => format!("AUTO.{s}"),
                (5, _) => "ACRO".into(),
                (6, _) => "OFFBOARD".into(),
                (7, _) => "STABILIZED".into(),
                (m, _) => format!("PX4 mode {m}"),
            },
            Profile::ArduPilot => match custom_mode {
                0 => "STABILIZE".into(),
                2 => "ALT_HOLD".into(),
                4 => "GUIDED".into(),
                5 => "LOITER".into(),
                6 => "RTL".into(),
                9 => "LAND".into(),
                17 => "BRAKE".into(),
                20 => "GUIDED_NOGPS".into(),
                m => format!("ArduCopter mode {m}"),
            },
        }
    }

    /// The vehicle-side settings flying depends on, as said at start-up (the service reads
    /// and checks them: `safety::vehicle_params`).
    pub fn requirement(self) -> &'static str {
        match self {
            Profile::Px4 => {
                "PX4: COM_OF_LOSS_T within (0, 2] s and COM_OBL_RC_ACT Position, Altitude, Land or Hold are read from each vehicle before it is flown"
            }
            Profile::ArduPilot => {
                "ArduPilot: GUID_OPTIONS = 8 (thrust is thrust) and FS_GCS_ENABLE = 5 (Land) are read from each vehicle before it is flown"
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mode_requests_and_names_per_autopilot() {
        let px4 = Profile::Px4.offboard_request(3);
        assert_eq!(
            (px4.command, px4.param1, px4.param2, px4.target_system),
            (MavCmd::MAV_CMD_DO_SET_MODE, 1.0, 6.0, 3)
        );
        let ap = Profile::ArduPilot.offboard_request(2);
        assert_eq!((ap.param2, ap.target_system), (20.0, 2));
        assert!(Profile::Px4.is_offboard(6 << 16) && !Profile::Px4.is_offboard(3 << 16));
        assert!(Profile::ArduPilot.is_offboard(20) && !Profile::ArduPilot.is_offboard(4));
        assert_eq!(Profile::Px4.mode_name((4 << 16) | (6 << 24)), "AUTO.LAND");
        assert_eq!(Profile::ArduPilot.mode_name(20), "GUIDED_NOGPS");
        assert_eq!("ArduPilot".parse::<Profile>(), Ok(Profile::ArduPilot));
        assert!("inav".parse::<Profile>().unwrap_err().contains("inav"));
    }
}
