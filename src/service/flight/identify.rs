//! The identification gate before a mission's clock starts (issue 19). With
//! identification on, the first mission flown waits in the air. The doublets are flown with
//! ATTITUDE_QUATERNION and ATTITUDE_TARGET streamed at [`IDENTIFY_RATE`], and each vehicle's
//! attitude loop is fitted. A vehicle outside the [`LoopBounds`] fails the mission with the
//! reason. Otherwise the cascade is redesigned on the identified lags, and the mission's
//! clock starts. Live, the fits and the design run on a thread beside the control loop and
//! are swapped in when done; the ticks meanwhile fly the fixed-lag cascade.

use mavlink::dialects::common::MavMessage;

use super::FlightManager;
use super::missions::MissionState;
use crate::control::margins::ChannelMargin;
use crate::estimate::identify::VehicleFit;
use crate::service::core::Redesign;
use crate::service::identification::{IDENTIFY_RATE, LoopBounds, NORMAL_RATE, stream_rate_commands};

/// Where a design run beside the loop leaves its result (or why it failed).
pub(super) type DesignSlot = std::sync::Arc<std::sync::Mutex<Option<Result<Redesign, String>>>>;

/// The identification's state in the flight manager.
#[derive(Debug, Clone, Default)]
pub(super) struct IdentifyGate {
    /// On, with these bounds (None: the cascade flies its fixed lag).
    pub bounds: Option<LoopBounds>,
    /// The fits adopted (or refused), per vehicle.
    pub fits: Option<Vec<Option<VehicleFit>>>,
    /// The margins of the cascade designed on them: the coarse gain's, the fine gain's.
    pub margins: Option<(Vec<ChannelMargin>, Vec<ChannelMargin>)>,
    /// Fit and design on a thread beside the control loop (`serve`), not in the tick that
    /// ends the doublets (virtual time, where a tick takes no time).
    pub background: bool,
    /// The fit and design running beside the loop: its result, once there.
    pub job: Option<DesignSlot>,
    /// When the fits were adopted and the redesigned cascade installed.
    pub adopted_at: Option<f64>,
}

/// The team holds on the redesigned cascade this long before the mission's clock starts:
/// the last doublet's and the gain change's transients die out first \[s\]. (Without it,
/// PX4 with MC_ROLL_P 3.25 showed its worst ‖x₀ − x₀d‖, 19 mm of 8 seeds, in the first
/// 1.5 s of the mission, against 11 mm after.)
pub const REDESIGN_SETTLE: f64 = 2.0;

impl FlightManager {
    /// With identification on, within `bounds` (see the module `identify`).
    pub fn with_identification(mut self, bounds: LoopBounds) -> Self {
        self.identify.bounds = Some(bounds);
        self
    }

    /// Fits and designs on a thread beside the control loop (a live service: the fits and
    /// Riccati designs take longer than a tick).
    pub fn with_background_design(mut self) -> Self {
        self.identify.background = true;
        self
    }

    /// The identified attitude loops, per vehicle (None before any identification).
    pub fn identified(&self) -> Option<&[Option<VehicleFit>]> {
        self.identify.fits.as_deref()
    }

    /// The margins of the cascade designed on the identified loops (coarse gain, highest
    /// fine gain), once designed.
    pub fn margins(&self) -> Option<&(Vec<ChannelMargin>, Vec<ChannelMargin>)> {
        self.identify.margins.as_ref()
    }

    /// Whether a mission's clock must wait for identification.
    pub(super) fn identification_pending(&self) -> bool {
        self.identify.bounds.is_some() && self.identify.adopted_at.is_none()
    }

    /// Runs the gate at `t` for the mission waiting to start (a refusal fails it); true
    /// once its clock may start (identification adopted, or off).
    pub(super) fn identification_gate(&mut self, t: f64, out: &mut Vec<(usize, MavMessage)>) -> bool {
        let Some(bounds) = self.identify.bounds else { return true };
        if let Some(at) = self.identify.adopted_at {
            return t - at >= REDESIGN_SETTLE;
        }
        if let Some(slot) = &self.identify.job {
            let Some(r) = slot.lock().ok().and_then(|mut d| d.take()) else { return false };
            self.identify.job = None;
            match r {
                Ok(r) => self.adopt(t, r, bounds),
                Err(why) => self.finish_mission(t, MissionState::Failed, &why),
            }
            return false;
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
        let job = self.core.redesign_job();
        if !self.identify.background {
            self.adopt(t, job(), bounds);
            return false;
        }
        // Beside the control loop: the ticks go on flying the fixed-lag cascade meanwhile.
        let slot = std::sync::Arc::new(std::sync::Mutex::new(None));
        let done = slot.clone();
        let spawned = crate::realtime::spawn_beside_loop("identification", move || {
            let began = std::time::Instant::now();
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(job))
                .map(|mut r| {
                    r.took = Some(began.elapsed().as_secs_f64());
                    r
                })
                .map_err(|_| "identification: the fit and redesign failed (panicked)".to_string());
            if let Ok(mut d) = done.lock() {
                *d = Some(r);
            }
        });
        if let Err(e) = spawned
            && let Ok(mut d) = slot.lock()
        {
            *d = Some(Err(format!("identification: the fit and redesign could not start ({e})")));
        }
        self.identify.job = Some(slot);
        false
    }

    /// Checks the fits, the design and its margins against `bounds`, and flies the cascade
    /// from the next tick (the mission's clock then waits [`REDESIGN_SETTLE`]); a refusal
    /// fails the mission waiting to start.
    fn adopt(&mut self, t: f64, redesign: Redesign, bounds: LoopBounds) {
        let Redesign { fits, cascade, margins, took } = redesign;
        if let Some(took) = took {
            self.event(
                t,
                None,
                "identify",
                format!("fits and design took {:.0} ms beside the control loop", took * 1e3),
            );
        }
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
        let shown: Vec<String> = fits.iter().map(|f| format!("{:.0} ms", f.map_or(0.0, |f| f.lag()) * 1e3)).collect();
        self.identify.fits = Some(fits);
        if let Some(why) = refusal {
            self.event(t, None, "identify", format!("refused: {why}"));
            self.finish_mission(t, MissionState::Failed, &format!("identification refused {why}"));
            return;
        }
        let (ctrl, fine) = match cascade {
            Ok(c) => c,
            Err(e) => {
                let why = format!("cascade redesign on the identified lags failed: {e}");
                self.finish_mission(t, MissionState::Failed, &why);
                return;
            }
        };
        let worst = margins.as_ref().and_then(|(c, f)| bounds.refuse_margins(&[c.as_slice(), f].concat()));
        if let Some((c, f)) = &margins {
            let dm = c.iter().chain(f).map(|m| m.delay_margin).fold(f64::INFINITY, f64::min);
            let gm = c.iter().chain(f).map(|m| m.gain_margin).fold(f64::INFINITY, f64::min);
            self.event(t, None, "identify", format!("margins: delay {:.0} ms, gain {gm:.2} (worst channel)", dm * 1e3));
        }
        self.identify.margins = margins;
        if let Some(why) = worst {
            self.event(t, None, "identify", format!("refused: {why}"));
            self.finish_mission(t, MissionState::Failed, &format!("margins below the floor: {why}"));
            return;
        }
        self.core.install_cascade(ctrl, fine);
        self.event(t, None, "identify", format!("cascade redesigned on lags {}", shown.join(", ")));
        self.identify.adopted_at = Some(t);
    }

    fn rates(&self, rate: f64, out: &mut Vec<(usize, MavMessage)>) {
        for (j, v) in self.vehicles.iter().enumerate() {
            out.extend(stream_rate_commands(v.sysid, rate).into_iter().map(|m| (j, m)));
        }
    }
}
