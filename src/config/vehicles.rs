//! A vehicles file: the real fleet's links, one `[[vehicle]]` per quadrotor in the scenario's
//! order of quadrotors, and their autopilot:
//!
//! ```toml
//! profile = "px4"            # or "ardupilot" (needs GUID_OPTIONS = 8 on the vehicles)
//! [[vehicle]]
//! listen = "0.0.0.0:14540"   # the local UDP address its telemetry is sent to
//! sysid = 1
//! ```

use std::net::SocketAddr;
use std::path::Path;

use super::ConfigError;
use crate::link::profile::Profile;

/// One vehicle's link: the local address its telemetry comes to, and the system id expected
/// from it (frames from any other are counted and dropped).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleEndpoint {
    /// Local UDP address (e.g. 0.0.0.0:14540).
    pub listen: SocketAddr,
    /// Its MAVLink system id.
    pub sysid: u8,
}

impl VehicleEndpoint {
    /// PX4 SITL style: vehicle j on 127.0.0.1:(port_base + j) with sysid (sysid_base + j);
    /// None when the ports or ids run out.
    pub fn sitl(n: usize, port_base: u16, sysid_base: u8) -> Option<Vec<VehicleEndpoint>> {
        (0..n)
            .map(|j| {
                let port = port_base.checked_add(u16::try_from(j).ok()?)?;
                let sysid = sysid_base.checked_add(u8::try_from(j).ok()?)?;
                Some(VehicleEndpoint { listen: SocketAddr::from(([127, 0, 0, 1], port)), sysid })
            })
            .collect()
    }
}

/// A parsed vehicles file.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehiclesFile {
    /// Their autopilot.
    #[serde(default)]
    pub profile: Profile,
    /// The links.
    pub vehicle: Vec<VehicleEndpoint>,
}

impl VehiclesFile {
    /// Reads and checks a vehicles file: at least one vehicle, distinct addresses and sysids,
    /// sysid not 0 (broadcast) nor 255 (the ground station's own).
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|error| ConfigError::Io { path: path.to_owned(), error })?;
        Self::from_toml(&text)
    }

    /// Parses and checks vehicles TOML.
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        let file: VehiclesFile = toml::from_str(text)?;
        let invalid =
            |field: String, value: String, reason: &str| ConfigError::Invalid { field, value, reason: reason.into() };
        if file.vehicle.is_empty() {
            return Err(invalid("vehicle".into(), "[]".into(), "list at least one [[vehicle]]"));
        }
        for (k, v) in file.vehicle.iter().enumerate() {
            if v.sysid == 0 || v.sysid == crate::link::gcs::GCS_SYSID {
                return Err(invalid(
                    format!("vehicle[{k}].sysid"),
                    v.sysid.to_string(),
                    "0 is broadcast and 255 the ground station",
                ));
            }
            if let Some(o) = file.vehicle[..k].iter().position(|w| w.sysid == v.sysid) {
                return Err(invalid(
                    format!("vehicle[{k}].sysid"),
                    v.sysid.to_string(),
                    &format!("also vehicle[{o}]'s"),
                ));
            }
            if let Some(o) = file.vehicle[..k].iter().position(|w| w.listen == v.listen) {
                return Err(invalid(
                    format!("vehicle[{k}].listen"),
                    v.listen.to_string(),
                    &format!("also vehicle[{o}]'s"),
                ));
            }
        }
        Ok(file)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_names_the_bad_field() {
        let ok = VehiclesFile::from_toml(
            "profile = \"ardupilot\"\n[[vehicle]]\nlisten = \"0.0.0.0:14540\"\nsysid = 1\n[[vehicle]]\nlisten = \"0.0.0.0:14541\"\nsysid = 2\n",
        )
        .unwrap();
        assert_eq!((ok.profile, ok.vehicle.len(), ok.vehicle[1].sysid), (Profile::ArduPilot, 2, 2));
        let dup = VehiclesFile::from_toml(
            "[[vehicle]]\nlisten = \"0.0.0.0:1\"\nsysid = 3\n[[vehicle]]\nlisten = \"0.0.0.0:2\"\nsysid = 3\n",
        );
        assert!(dup.unwrap_err().to_string().contains("vehicle[1].sysid = 3"));
        let gcs = VehiclesFile::from_toml("[[vehicle]]\nlisten = \"0.0.0.0:1\"\nsysid = 255\n");
        assert!(gcs.unwrap_err().to_string().contains("vehicle[0].sysid = 255"));
        let addr = VehiclesFile::from_toml("[[vehicle]]\nlisten = \"localhost\"\nsysid = 1\n");
        assert!(addr.unwrap_err().to_string().contains("listen"), "a bad address names the field");
        let extra = VehiclesFile::from_toml("[[vehicle]]\nlisten = \"0.0.0.0:1\"\nsysid = 1\nport = 3\n");
        assert!(extra.unwrap_err().to_string().contains("port"));
    }
}
