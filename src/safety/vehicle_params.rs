//! The vehicle settings a hose team's safety depends on, read from each vehicle before it
//! is armed or commanded, and the rule for each. A team is flown only when every vehicle's
//! settings pass; otherwise the refusal names the vehicle, the parameter and its value.
//!
//! - PX4: `COM_OF_LOSS_T`, how long a vehicle keeps flying the last attitude setpoint after
//!   the stream stops, at most [`MAX_OFFBOARD_LOSS_TIMEOUT`]; `COM_OBL_RC_ACT`, what it does
//!   then: Position, Altitude, Land or Hold (not Manual with nobody on the sticks, not Return,
//!   which flies each vehicle alone and tears the hose, not Terminate or Disarm, which drop it).
//! - ArduPilot Copter: `GUID_OPTIONS` bit 3 (8), without which SET_ATTITUDE_TARGET's thrust
//!   is a climb rate (0.5 holds the height: the LQR's thrust would send the team up or
//!   down); `FS_GCS_ENABLE` = 5 (Land) so that a vehicle that loses the ground lands where
//!   it is (disabled, it levels and drifts; the RTL family flies it away under the hose).

use std::collections::BTreeMap;

use crate::link::profile::Profile;

/// The longest offboard-loss timeout accepted \[s\].
pub const MAX_OFFBOARD_LOSS_TIMEOUT: f64 = 2.0;

/// PX4's COM_OBL_RC_ACT values: 0 Position, 1 Altitude, 2 Manual, 3 Return, 4 Land, 5 Hold,
/// 6 Terminate, 7 Disarm.
const PX4_OBL_ACTIONS: [&str; 8] = ["Position", "Altitude", "Manual", "Return", "Land", "Hold", "Terminate", "Disarm"];

/// ArduPilot's FS_GCS_ENABLE values.
const ARDUPILOT_FS_GCS: [&str; 8] = [
    "disabled",
    "RTL",
    "continue in AUTO",
    "SmartRTL or RTL",
    "SmartRTL or Land",
    "Land",
    "DO_LAND_START or RTL",
    "brake or Land",
];

/// The parameters read from a vehicle of `profile` before flying it.
pub fn required(profile: Profile) -> Vec<&'static str> {
    match profile {
        Profile::Px4 => vec!["COM_OF_LOSS_T", "COM_OBL_RC_ACT"],
        Profile::ArduPilot => vec!["GUID_OPTIONS", "FS_GCS_ENABLE"],
    }
}

/// A setting that would fly the team unsafely.
#[derive(Debug, Clone, PartialEq, thiserror::Error, serde::Serialize, utoipa::ToSchema)]
#[error("{param} = {value}: {reason}")]
pub struct UnsafeSetting {
    /// The parameter.
    pub param: String,
    /// Its value.
    pub value: f64,
    /// Why it is refused, and what to set.
    pub reason: String,
}

fn named(table: &[&str], v: f64) -> String {
    table.get(v as usize).filter(|_| v >= 0.0 && v.fract() == 0.0).map_or_else(|| format!("{v}"), |n| (*n).to_string())
}

/// The first of `values` (as read from a vehicle of `profile`) that would fly it unsafely.
pub fn check(profile: Profile, values: &BTreeMap<String, f64>) -> Result<(), UnsafeSetting> {
    let refuse = |param: &str, value: f64, reason: String| Err(UnsafeSetting { param: param.into(), value, reason });
    for name in required(profile) {
        let Some(&v) = values.get(name) else {
            return refuse(name, f64::NAN, "not read from the vehicle".into());
        };
        match (profile, name) {
            (Profile::Px4, "COM_OF_LOSS_T") if !(v > 0.0 && v <= MAX_OFFBOARD_LOSS_TIMEOUT) => {
                return refuse(
                    name,
                    v,
                    format!(
                        "the vehicle would fly its last setpoint for {v} s after losing the ground; set it within (0, {MAX_OFFBOARD_LOSS_TIMEOUT}] s"
                    ),
                );
            }
            (Profile::Px4, "COM_OBL_RC_ACT") if !matches!(v as i64, 0 | 1 | 4 | 5) || v.fract() != 0.0 => {
                return refuse(
                    name,
                    v,
                    format!(
                        "offboard loss would {}; set 0 (Position), 1 (Altitude), 4 (Land) or 5 (Hold)",
                        named(&PX4_OBL_ACTIONS, v)
                    ),
                );
            }
            (Profile::ArduPilot, "GUID_OPTIONS") if (v as i64) & 8 == 0 => {
                return refuse(
                    name,
                    v,
                    "bit 3 (8) is clear: SET_ATTITUDE_TARGET's thrust would be taken as a climb rate; set bit 3".into(),
                );
            }
            (Profile::ArduPilot, "FS_GCS_ENABLE") if v != 5.0 => {
                return refuse(
                    name,
                    v,
                    format!(
                        "a vehicle that loses the ground would {}; set 5 (Land)",
                        match v as i64 {
                            0 => "level and drift (GCS failsafe disabled)".to_string(),
                            _ => format!("run {}", named(&ARDUPILOT_FS_GCS, v)),
                        }
                    ),
                );
            }
            _ => {}
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values(pairs: &[(&str, f64)]) -> BTreeMap<String, f64> {
        pairs.iter().map(|(k, v)| ((*k).to_string(), *v)).collect()
    }

    #[test]
    fn defaults_pass_on_px4_and_unsafe_settings_are_named() {
        assert!(check(Profile::Px4, &values(&[("COM_OF_LOSS_T", 1.0), ("COM_OBL_RC_ACT", 0.0)])).is_ok());
        let e = check(Profile::Px4, &values(&[("COM_OF_LOSS_T", 1.0), ("COM_OBL_RC_ACT", 3.0)])).unwrap_err();
        assert!(e.to_string().starts_with("COM_OBL_RC_ACT = 3: offboard loss would Return"), "{e}");
        let e = check(Profile::Px4, &values(&[("COM_OF_LOSS_T", 5.0), ("COM_OBL_RC_ACT", 0.0)])).unwrap_err();
        assert_eq!(e.param, "COM_OF_LOSS_T");
        let e = check(Profile::Px4, &values(&[("COM_OF_LOSS_T", 1.0)])).unwrap_err();
        assert!(e.to_string().contains("not read"), "{e}");
        // ArduPilot's own defaults (GUID_OPTIONS 0, FS_GCS_ENABLE 0) are refused.
        let e = check(Profile::ArduPilot, &values(&[("GUID_OPTIONS", 0.0), ("FS_GCS_ENABLE", 0.0)])).unwrap_err();
        assert!(e.to_string().starts_with("GUID_OPTIONS = 0: bit 3"), "{e}");
        let e = check(Profile::ArduPilot, &values(&[("GUID_OPTIONS", 8.0), ("FS_GCS_ENABLE", 1.0)])).unwrap_err();
        assert!(e.to_string().contains("run RTL"), "{e}");
        assert!(check(Profile::ArduPilot, &values(&[("GUID_OPTIONS", 9.0), ("FS_GCS_ENABLE", 5.0)])).is_ok());
    }
}
