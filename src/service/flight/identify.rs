//! The identification gate before a mission's clock starts (issue 19). With
//! identification on, the first mission flown waits in the air. The doublets are flown with
//! ATTITUDE_QUATERNION and ATTITUDE_TARGET streamed at [`IDENTIFY_RATE`], and each vehicle's
//! attitude loop is fitted. A vehicle outside the [`LoopBounds`] fails the mission with the
//! reason. Otherwise the cascade is redesigned on the identified lags, and the mission's
//! clock starts.

use mavlink::dialects::common::MavMessage;

use super::FlightManager;
use super::missions::MissionState;
use crate::estimate::identify::VehicleFit;
use crate::service::identification::{IDENTIFY_RATE, LoopBounds, NORMAL_RATE, stream_rate_commands};

/// The identification's state in the flight manager.
#[derive(Debug, Clone, Default)]
pub(super) struct IdentifyGate {
    /// On, with these bounds (None: the cascade flies its fixed lag).
    pub bounds: Option<LoopBounds>,
    /// The fits adopted (or refused), per vehicle.
    pub fits: Option<Vec<Option<VehicleFit>>>,
    /// Whether the fits were adopted.
    pub adopted: bool,
}

impl FlightManager {
    /// With identification on, within `bounds` (see the module `identify`).
    pub fn with_identification(mut self, bounds: LoopBounds) -> Self {
        self.identify.bounds = Some(bounds);
        self
    }

    /// The identified attitude loops, per vehicle (None before any identification).
    pub fn identified(&self) -> Option<&[Option<VehicleFit>]> {
        self.identify.fits.as_deref()
    }

    /// Whether a mission's clock must wait for identification.
    pub(super) fn identification_pending(&self) -> bool {
        self.identify.bounds.is_some() && !self.identify.adopted
    }

    /// Runs the gate at `t` for the mission `id` waiting to start; true once its clock may
    /// start (identification adopted, or off).
    pub(super) fn identification_gate(&mut self, t: f64, id: u32, out: &mut Vec<(usize, MavMessage)>) -> bool {
        let Some(bounds) = self.identify.bounds else { return true };
        if self.identify.adopted {
            return true;
        }
        if !self.core.identifying() {
            self.core.begin_identification(t);
            self.rates(IDENTIFY_RATE, out);
            self.event(t, None, "identify", "doublets begin: attitude loops identified before the mission".into());
            return false;
        }
        if !self.core.identification_complete(t) {
            return false;
        }
        self.rates(NORMAL_RATE, out);
        let fits = self.core.finish_identification();
        let mut refusal = None;
        for (j, fit) in fits.iter().enumerate() {
            let sysid = self.vehicles[j].sysid;
            let why = match fit {
                None => Some("attitude response not identified (too little telemetry during the doublets)".into()),
                Some(f) => bounds.refuse(f),
            };
            match (why, fit) {
                (Some(why), _) => {
                    refusal.get_or_insert(format!("vehicle {j} (sysid {sysid}): {why}"));
                }
                (None, Some(f)) => self.event(
                    t,
                    Some(j),
                    "identify",
                    format!(
                        "attitude loop: x τ {:.0} ms d {:.0} ms g {:.2}; y τ {:.0} ms d {:.0} ms g {:.2}",
                        f.x.tau * 1e3,
                        f.x.delay * 1e3,
                        f.x.gain,
                        f.y.tau * 1e3,
                        f.y.delay * 1e3,
                        f.y.gain
                    ),
                ),
                (None, None) => {}
            }
        }
        self.identify.fits = Some(fits.clone());
        if let Some(why) = refusal {
            self.event(t, None, "identify", format!("refused: {why}"));
            self.set_mission_failed(t, id, &format!("identification refused {why}"));
            return false;
        }
        let lags: Vec<f64> = fits.iter().map(|f| f.map_or(0.0, |f| f.lag())).collect();
        match self.core.adopt_lags(&lags) {
            Ok(()) => {
                self.identify.adopted = true;
                let shown: Vec<String> = lags.iter().map(|l| format!("{:.0} ms", l * 1e3)).collect();
                self.event(t, None, "identify", format!("cascade redesigned on lags {}", shown.join(", ")));
                true
            }
            Err(e) => {
                self.set_mission_failed(t, id, &format!("cascade redesign on the identified lags failed: {e}"));
                false
            }
        }
    }

    fn rates(&self, rate: f64, out: &mut Vec<(usize, MavMessage)>) {
        for (j, v) in self.vehicles.iter().enumerate() {
            out.extend(stream_rate_commands(v.sysid, rate).into_iter().map(|m| (j, m)));
        }
    }

    fn set_mission_failed(&mut self, t: f64, id: u32, why: &str) {
        let _ = id;
        self.finish_mission(t, MissionState::Failed, why);
    }
}
