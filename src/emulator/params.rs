//! The parameter protocol of an emulated vehicle (<https://mavlink.io/en/services/parameter.html>):
//! PARAM_REQUEST_LIST streams every PARAM_VALUE with its index and the count;
//! PARAM_REQUEST_READ answers one by name or index; PARAM_SET changes a value and answers
//! with the value taken. Each autopilot's own parameters, names, types and defaults as its
//! parameter reference publishes them, and its own encoding of integers in the float field:
//! PX4 bytewise (the int32's bits), ArduPilot by a C cast. Pure.

use mavlink::dialects::common::{MavMessage, MavParamType, PARAM_VALUE_DATA};

use crate::link::params::{decode, name_of};
use crate::link::profile::Profile;

/// One parameter: its name, type and value.
#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    /// Its name (at most 16 characters).
    pub name: &'static str,
    /// INT32 or REAL32.
    pub kind: MavParamType,
    /// Its value.
    pub value: f64,
}

/// A vehicle's parameters, in index order.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamTable {
    profile: Profile,
    params: Vec<Param>,
    /// Counts the changes (the onboard loops re-read their gains when it moves).
    generation: u64,
}

/// Climb rate of a take-off \[m/s\] (PX4 MPC_TKO_SPEED, set low on a hose team: measured in
/// virtual time on setpoint-2quad, a 1 m/s climb leaves the hose swinging 10–20° off its
/// hanging shape at 0.3–1 m/s and the filter resetting every second; 0.3 m/s leaves 5–10°
/// and no reset; tests/takeoff_mission.rs).
pub const TAKEOFF_SPEED: f64 = 0.3;
/// Descent rate when landing \[m/s\] (PX4 MPC_LAND_SPEED).
pub const LAND_SPEED: f64 = 0.5;
/// Take-off height above the current position when none is given (PX4 MIS_TAKEOFF_ALT) \[m\].
pub const DEFAULT_TAKEOFF_HEIGHT: f64 = 2.5;

const INT: MavParamType = MavParamType::MAV_PARAM_TYPE_INT32;
const REAL: MavParamType = MavParamType::MAV_PARAM_TYPE_REAL32;

impl ParamTable {
    /// The defaults of `profile` (the emulated vehicle's own figures where they are ours:
    /// take-off and landing speeds, hover thrust).
    pub fn defaults(profile: Profile, sysid: u8) -> Self {
        let p = |name, kind, value: f64| Param { name, kind, value };
        let params = match profile {
            Profile::Px4 => vec![
                p("COM_OF_LOSS_T", REAL, 1.0),
                p("COM_OBL_RC_ACT", INT, 0.0),
                p("COM_DISARM_LAND", REAL, 2.0),
                p("NAV_DLL_ACT", INT, 0.0),
                p("MPC_THR_HOVER", REAL, 0.5),
                p("MPC_TKO_SPEED", REAL, TAKEOFF_SPEED),
                p("MPC_LAND_SPEED", REAL, LAND_SPEED),
                p("MIS_TAKEOFF_ALT", REAL, DEFAULT_TAKEOFF_HEIGHT),
                p("MAV_SYS_ID", INT, f64::from(sysid)),
                p("SYS_AUTOSTART", INT, 4001.0),
                // The multicopter attitude and rate loops (PX4's parameter reference).
                p("MC_ROLL_P", REAL, 6.5),
                p("MC_PITCH_P", REAL, 6.5),
                p("MC_YAW_P", REAL, 2.8),
                p("MC_YAW_WEIGHT", REAL, 0.4),
                p("MC_ROLLRATE_MAX", REAL, 220.0),
                p("MC_PITCHRATE_MAX", REAL, 220.0),
                p("MC_YAWRATE_MAX", REAL, 200.0),
                p("MC_ROLLRATE_P", REAL, 0.15),
                p("MC_ROLLRATE_I", REAL, 0.2),
                p("MC_ROLLRATE_D", REAL, 0.003),
                p("MC_ROLLRATE_FF", REAL, 0.0),
                p("MC_ROLLRATE_K", REAL, 1.0),
                p("MC_RR_INT_LIM", REAL, 0.3),
                p("MC_PITCHRATE_P", REAL, 0.15),
                p("MC_PITCHRATE_I", REAL, 0.2),
                p("MC_PITCHRATE_D", REAL, 0.003),
                p("MC_PITCHRATE_FF", REAL, 0.0),
                p("MC_PITCHRATE_K", REAL, 1.0),
                p("MC_PR_INT_LIM", REAL, 0.3),
                p("MC_YAWRATE_P", REAL, 0.2),
                p("MC_YAWRATE_I", REAL, 0.1),
                p("MC_YAWRATE_D", REAL, 0.0),
                p("MC_YAWRATE_FF", REAL, 0.0),
                p("MC_YAWRATE_K", REAL, 1.0),
                p("MC_YR_INT_LIM", REAL, 0.3),
                p("IMU_DGYRO_CUTOFF", REAL, 30.0),
                p("THR_MDL_FAC", REAL, 0.0),
            ],
            Profile::ArduPilot => vec![
                p("GUID_OPTIONS", INT, 0.0),
                p("GUID_TIMEOUT", REAL, 3.0),
                p("FS_GCS_ENABLE", INT, 0.0),
                p("FS_GCS_TIMEOUT", REAL, 5.0),
                p("MOT_THST_HOVER", REAL, 0.35),
                p("PILOT_SPEED_UP", INT, 250.0),
                p("LAND_SPEED", INT, 50.0),
                p("PILOT_TKOFF_ALT", INT, 0.0),
                p("SYSID_THISMAV", INT, f64::from(sysid)),
                p("FRAME_CLASS", INT, 1.0),
                // Attitude control (AC_AttitudeControl's and AC_PID's defaults).
                p("ATC_INPUT_TC", REAL, 0.15),
                p("ATC_ACCEL_R_MAX", REAL, 110_000.0),
                p("ATC_ACCEL_P_MAX", REAL, 110_000.0),
                p("ATC_ACCEL_Y_MAX", REAL, 27_000.0),
                p("ATC_ANG_RLL_P", REAL, 4.5),
                p("ATC_ANG_PIT_P", REAL, 4.5),
                p("ATC_ANG_YAW_P", REAL, 4.5),
                p("ATC_RAT_RLL_P", REAL, 0.135),
                p("ATC_RAT_RLL_I", REAL, 0.135),
                p("ATC_RAT_RLL_D", REAL, 0.0036),
                p("ATC_RAT_RLL_IMAX", REAL, 0.5),
                p("ATC_RAT_RLL_FLTT", REAL, 20.0),
                p("ATC_RAT_RLL_FLTE", REAL, 0.0),
                p("ATC_RAT_RLL_FLTD", REAL, 20.0),
                p("ATC_RAT_PIT_P", REAL, 0.135),
                p("ATC_RAT_PIT_I", REAL, 0.135),
                p("ATC_RAT_PIT_D", REAL, 0.0036),
                p("ATC_RAT_PIT_IMAX", REAL, 0.5),
                p("ATC_RAT_PIT_FLTT", REAL, 20.0),
                p("ATC_RAT_PIT_FLTE", REAL, 0.0),
                p("ATC_RAT_PIT_FLTD", REAL, 20.0),
                p("ATC_RAT_YAW_P", REAL, 0.18),
                p("ATC_RAT_YAW_I", REAL, 0.018),
                p("ATC_RAT_YAW_D", REAL, 0.0),
                p("ATC_RAT_YAW_IMAX", REAL, 0.5),
                p("ATC_RAT_YAW_FLTT", REAL, 20.0),
                p("ATC_RAT_YAW_FLTE", REAL, 2.5),
                p("ATC_RAT_YAW_FLTD", REAL, 0.0),
                p("MOT_THST_EXPO", REAL, 0.65),
            ],
        };
        Self { profile, params, generation: 0 }
    }

    /// The value of `name`, if it is one of ours.
    pub fn get(&self, name: &str) -> Option<f64> {
        self.params.iter().find(|p| p.name == name).map(|p| p.value)
    }

    /// Sets `name` (its type's rounding applied); false if it is not one of ours or the value
    /// is not finite.
    pub fn set(&mut self, name: &str, value: f64) -> bool {
        match self.params.iter_mut().find(|p| p.name == name) {
            Some(p) if value.is_finite() => {
                p.value = if p.kind == INT { value.round() } else { f64::from(value as f32) };
                self.generation += 1;
                true
            }
            _ => false,
        }
    }

    /// How many changes there have been since the defaults.
    pub fn generation(&self) -> u64 {
        self.generation
    }

    /// How many there are.
    pub fn len(&self) -> usize {
        self.params.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.params.is_empty()
    }

    /// The PARAM_VALUE of the parameter at `index`.
    fn value(&self, index: usize) -> MavMessage {
        let p = &self.params[index];
        MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
            param_value: crate::link::params::encode(self.profile, p.kind, p.value),
            param_count: self.params.len() as u16,
            param_index: index as u16,
            param_id: p.name.into(),
            param_type: p.kind,
        })
    }

    /// The replies to a parameter message addressed to `sysid` (or broadcast); None if `msg`
    /// is not one.
    pub fn handle(&mut self, sysid: u8, msg: &MavMessage) -> Option<Vec<MavMessage>> {
        let ours = |target: u8| target == 0 || target == sysid;
        match msg {
            MavMessage::PARAM_REQUEST_LIST(r) if ours(r.target_system) => {
                Some((0..self.params.len()).map(|k| self.value(k)).collect())
            }
            MavMessage::PARAM_REQUEST_READ(r) if ours(r.target_system) => {
                let index = if r.param_index >= 0 {
                    Some(r.param_index as usize).filter(|k| *k < self.params.len())
                } else {
                    let name = name_of(&r.param_id[..]);
                    self.params.iter().position(|p| p.name == name)
                };
                Some(index.map(|k| self.value(k)).into_iter().collect())
            }
            MavMessage::PARAM_SET(s) if ours(s.target_system) => {
                let name = name_of(&s.param_id[..]);
                let Some(k) = self.params.iter().position(|p| p.name == name) else { return Some(vec![]) };
                let value = decode(self.profile, s.param_type, s.param_value);
                self.set(&name, value);
                Some(vec![self.value(k)])
            }
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::{PARAM_REQUEST_LIST_DATA, PARAM_REQUEST_READ_DATA, PARAM_SET_DATA};

    fn values(replies: &[MavMessage]) -> Vec<&PARAM_VALUE_DATA> {
        replies.iter().filter_map(|m| if let MavMessage::PARAM_VALUE(v) = m { Some(v) } else { None }).collect()
    }

    #[test]
    fn list_read_and_set_with_index_count_type_and_each_autopilots_encoding() {
        let mut px4 = ParamTable::defaults(Profile::Px4, 3);
        let list = px4.handle(3, &MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA::default())).unwrap();
        let v = values(&list);
        assert_eq!(v.len(), px4.len());
        assert!(v.iter().enumerate().all(|(k, p)| p.param_index as usize == k && p.param_count as usize == v.len()));
        // MAV_SYS_ID, an INT32, bytewise: the float's bits are the integer's.
        let id = v.iter().find(|p| name_of(&p.param_id[..]) == "MAV_SYS_ID").unwrap();
        assert_eq!((id.param_type, id.param_value.to_bits()), (INT, 3));
        let read = |t: &mut ParamTable, name: &str| {
            let r = PARAM_REQUEST_READ_DATA {
                param_index: -1,
                target_system: 3,
                param_id: name.into(),
                ..Default::default()
            };
            t.handle(3, &MavMessage::PARAM_REQUEST_READ(r)).unwrap()
        };
        let loss = read(&mut px4, "COM_OF_LOSS_T");
        assert_eq!(values(&loss)[0].param_value, 1.0);
        assert!(read(&mut px4, "NO_SUCH").is_empty(), "unknown names get no answer");
        let set = PARAM_SET_DATA {
            param_value: f32::from_bits(4),
            target_system: 3,
            param_id: "COM_OBL_RC_ACT".into(),
            param_type: INT,
            ..Default::default()
        };
        let echo = px4.handle(3, &MavMessage::PARAM_SET(set)).unwrap();
        assert_eq!(values(&echo)[0].param_value.to_bits(), 4);
        assert_eq!(px4.get("COM_OBL_RC_ACT"), Some(4.0));
        // Another vehicle's request is not ours; other messages are not parameter messages.
        assert_eq!(
            px4.handle(
                2,
                &MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA { target_system: 3, ..Default::default() })
            ),
            None
        );
        // ArduPilot casts: GUID_OPTIONS = 8 is 8.0 in the float.
        let mut ap = ParamTable::defaults(Profile::ArduPilot, 1);
        let set = PARAM_SET_DATA {
            param_value: 8.0,
            target_system: 1,
            param_id: "GUID_OPTIONS".into(),
            param_type: INT,
            ..Default::default()
        };
        let echo = ap.handle(1, &MavMessage::PARAM_SET(set)).unwrap();
        assert_eq!((values(&echo)[0].param_value, ap.get("GUID_OPTIONS")), (8.0, Some(8.0)));
    }
}
