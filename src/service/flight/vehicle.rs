//! One vehicle as the flight manager knows it: its link session and the facts the team's
//! decisions read (home altitude, battery, the last request sent, whether it was armed, its
//! reboots, whether its link is lost).

use super::super::session::Session;

/// One vehicle of the team.
#[derive(Debug, Clone)]
pub struct Vehicle {
    /// Its MAVLink system id.
    pub sysid: u8,
    /// The link session with it (handshake, commands, reported mode).
    pub session: Session,
    /// Home altitude AMSL (GLOBAL_POSITION_INT alt − relative_alt) \[m\].
    pub home_amsl: Option<f64>,
    /// Battery fraction left (SYS_STATUS).
    pub battery: Option<f64>,
    /// When the current mode's request was last sent.
    pub(super) last_request: Option<f64>,
    /// Armed at the last tick (a disarm in flight is a failsafe).
    pub(super) was_armed: bool,
    /// Reboots seen so far.
    pub(super) reboots: usize,
    /// Whether its link is lost now.
    pub(super) lost: bool,
    /// Whether its hover thrust has seeded the thrust effectiveness.
    pub(super) hover_seeded: bool,
}

impl Vehicle {
    /// Vehicle `sysid`, its session with autopilot `profile` (arming it in the handshake).
    pub fn new(sysid: u8, profile: crate::link::profile::Profile) -> Self {
        Self {
            sysid,
            session: Session::new(profile, sysid, true),
            home_amsl: None,
            battery: None,
            last_request: None,
            was_armed: false,
            reboots: 0,
            lost: false,
            hover_seeded: false,
        }
    }
}
