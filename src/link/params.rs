//! The ground station's side of the parameter protocol: reading the parameters a vehicle's
//! safe flight depends on (PARAM_REQUEST_READ by name, retried until each PARAM_VALUE is in),
//! and each autopilot's encoding of integers in the float field (PX4 bytewise, ArduPilot by a
//! C cast), shared with the emulated vehicles. Pure: time is an argument.

use std::collections::BTreeMap;

use mavlink::dialects::common::{MavMessage, MavParamType, PARAM_REQUEST_READ_DATA};

use super::profile::Profile;

/// Between repeated reads of a parameter not yet answered \[s\].
pub const READ_RETRY: f64 = 0.5;
/// A parameter not answered this long after the first read is reported missing \[s\].
pub const READ_TIMEOUT: f64 = 3.0;

/// The float field's bits for `value` of type `kind`: PX4 puts an int32's bits there
/// (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE), ArduPilot casts.
pub fn encode(profile: Profile, kind: MavParamType, value: f64) -> f32 {
    match (profile, kind) {
        (Profile::Px4, MavParamType::MAV_PARAM_TYPE_INT32) => f32::from_bits(value as i32 as u32),
        _ => value as f32,
    }
}

/// The value in a float field sent as type `kind` by an autopilot of `profile`.
pub fn decode(profile: Profile, kind: MavParamType, raw: f32) -> f64 {
    match (profile, kind) {
        (Profile::Px4, MavParamType::MAV_PARAM_TYPE_INT32) => f64::from(raw.to_bits() as i32),
        _ => f64::from(raw),
    }
}

/// A parameter name from its 16-byte field.
pub fn name_of(id: &[u8]) -> String {
    id.iter().take_while(|b| **b != 0).map(|b| char::from(*b)).collect()
}

/// Reads a fixed list of parameters from one vehicle.
#[derive(Debug, Clone)]
pub struct ParamReader {
    profile: Profile,
    sysid: u8,
    wanted: Vec<&'static str>,
    values: BTreeMap<String, f64>,
    /// When the reading started, and when each name was last asked for.
    started: Option<f64>,
    asked: BTreeMap<&'static str, f64>,
}

impl ParamReader {
    /// Reads `wanted` from vehicle `sysid` of `profile`.
    pub fn new(profile: Profile, sysid: u8, wanted: Vec<&'static str>) -> Self {
        Self { profile, sysid, wanted, values: BTreeMap::new(), started: None, asked: BTreeMap::new() }
    }

    /// A message from the vehicle: a PARAM_VALUE of one of ours is kept.
    pub fn heard(&mut self, msg: &MavMessage) {
        if let MavMessage::PARAM_VALUE(v) = msg {
            let name = name_of(&v.param_id[..]);
            if self.wanted.iter().any(|w| *w == name) && v.param_value.is_finite() {
                self.values.insert(name, decode(self.profile, v.param_type, v.param_value));
            }
        }
    }

    /// The reads to send at `t` (the vehicle heard from): each name not yet answered, at most
    /// every [`READ_RETRY`].
    pub fn outgoing(&mut self, t: f64) -> Vec<MavMessage> {
        self.started.get_or_insert(t);
        let mut out = Vec::new();
        for name in &self.wanted {
            if self.values.contains_key(*name) || self.asked.get(name).is_some_and(|a| t - a < READ_RETRY) {
                continue;
            }
            self.asked.insert(name, t);
            out.push(MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
                param_index: -1,
                target_system: self.sysid,
                target_component: 1,
                param_id: (*name).into(),
            }));
        }
        out
    }

    /// The values read so far.
    pub fn values(&self) -> &BTreeMap<String, f64> {
        &self.values
    }

    /// Whether every wanted parameter is in.
    pub fn complete(&self) -> bool {
        self.wanted.iter().all(|w| self.values.contains_key(*w))
    }

    /// The first wanted parameter still unanswered [`READ_TIMEOUT`] after reading began.
    pub fn missing(&self, t: f64) -> Option<&'static str> {
        let late = self.started.is_some_and(|s| t - s >= READ_TIMEOUT);
        self.wanted.iter().copied().find(|w| late && !self.values.contains_key(*w))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::PARAM_VALUE_DATA;

    #[test]
    fn reads_retry_decode_per_autopilot_and_time_out() {
        let mut r = ParamReader::new(Profile::Px4, 2, vec!["COM_OF_LOSS_T", "COM_OBL_RC_ACT"]);
        assert_eq!(r.outgoing(0.0).len(), 2);
        assert!(r.outgoing(0.2).is_empty(), "not again before the retry interval");
        let value = |name: &str, kind, raw: f32| {
            MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
                param_id: name.into(),
                param_type: kind,
                param_value: raw,
                ..Default::default()
            })
        };
        r.heard(&value("COM_OBL_RC_ACT", MavParamType::MAV_PARAM_TYPE_INT32, f32::from_bits(4)));
        r.heard(&value("SOMETHING_ELSE", MavParamType::MAV_PARAM_TYPE_REAL32, 1.0));
        assert_eq!(r.outgoing(0.6).len(), 1, "only the one unanswered");
        assert_eq!(r.values().get("COM_OBL_RC_ACT"), Some(&4.0));
        assert_eq!((r.complete(), r.missing(2.0), r.missing(3.0)), (false, None, Some("COM_OF_LOSS_T")));
        r.heard(&value("COM_OF_LOSS_T", MavParamType::MAV_PARAM_TYPE_REAL32, 1.0));
        assert!(r.complete() && r.missing(9.0).is_none());
        let mut a = ParamReader::new(Profile::ArduPilot, 1, vec!["GUID_OPTIONS"]);
        a.heard(&value("GUID_OPTIONS", MavParamType::MAV_PARAM_TYPE_INT32, 8.0));
        assert_eq!(a.values().get("GUID_OPTIONS"), Some(&8.0));
        assert_eq!(
            decode(
                Profile::Px4,
                MavParamType::MAV_PARAM_TYPE_INT32,
                encode(Profile::Px4, MavParamType::MAV_PARAM_TYPE_INT32, -7.0)
            ),
            -7.0
        );
    }
}
