//! The hose filter, lent to a job beside the control loop while a long hose's take-off
//! estimate converges. The vehicles hold on their own then and nothing is commanded from the
//! estimate, so it may come an interval late; the dense filter's work per interval (at 100
//! links under 8 vehicles, n_z = 454: 57–120 ms, and up to 290 ms for the first after a
//! reset) no longer runs on the control thread. Meanwhile a stand-in
//! ([`HoseFilter::stand_in`]) answers for the filter as it was lent, and what the filter is
//! given waits to be handed over when it is back. When it comes back depends on the
//! telemetry's instants alone, so a flight in virtual time is the same flight whatever the
//! machine.

#![allow(non_snake_case)]

use nalgebra::Matrix3;

use super::lane_record::LaneRecord;
use crate::estimate::{HoseFilter, Measurement};
use crate::model::Inputs;

/// What the filter is given while it is lent, handed over in order when it is back.
enum Given {
    Measurement(Measurement),
    Commands(f64, Inputs, Vec<Option<Matrix3<f64>>>),
}

/// The filter out on a job: the instant it estimates to, the job, and what it was given
/// since.
struct Lent {
    instant: f64,
    job: std::thread::JoinHandle<(HoseFilter, std::time::Duration)>,
    given: Vec<Given>,
    /// It hands the estimate over to the two-rate filter ([`LendableFilter::hand_over`]).
    handover: bool,
}

/// The hose filter, here or lent to a job beside the loop ([`Self::estimate_behind`]).
pub struct LendableFilter {
    /// The filter, or while it is lent its stand-in.
    filter: HoseFilter,
    lent: Option<Lent>,
    record: LaneRecord,
    /// A hand-over to the two-rate filter (its window) for the next job.
    handover: Option<usize>,
}

impl LendableFilter {
    /// The filter, here.
    pub fn new(filter: HoseFilter) -> Self {
        Self { filter, lent: None, record: LaneRecord::default(), handover: None }
    }

    /// The filter to read: while it is lent, its stand-in (the filter as it was lent).
    pub fn get(&self) -> &HoseFilter {
        &self.filter
    }

    /// The filter itself, waiting for it if it is lent (and handed over here if a hand-over
    /// waits).
    pub fn here(&mut self) -> &mut HoseFilter {
        self.bring_back();
        if let Some(window) = self.handover.take() {
            self.filter.set_lane_window(window);
        }
        &mut self.filter
    }

    /// Hands the estimate over to the two-rate filter of `window` periods a job
    /// ([`HoseFilter::set_lane_window`]) in the next job beside the loop: its first update
    /// is dense and starts the chain (at 100 links under 8 vehicles about 140 ms; on the
    /// control thread, with the wait for the last job, it made a tick of 321 ms, and the
    /// loop-stall failsafe held the team). The job has two intervals to run.
    pub fn hand_over(&mut self, window: usize) {
        self.handover = Some(window);
    }

    /// Whether a hand-over waits or is under way ([`Self::hand_over`]).
    pub fn handing_over(&self) -> bool {
        self.handover.is_some() || self.lent.as_ref().is_some_and(|l| l.handover)
    }

    /// Whether the filter is out on a job.
    pub fn lent(&self) -> bool {
        self.lent.is_some()
    }

    /// The jobs so far: each one's run time and the control thread's wait to take it back.
    pub fn record(&self) -> &LaneRecord {
        &self.record
    }

    /// Starts over with `filter`: a job of the old one's is void (its thread runs out on
    /// its own), and so is what it was given meanwhile.
    pub fn replace(&mut self, filter: HoseFilter) {
        self.lent = None;
        self.handover = None;
        self.filter = filter;
    }

    /// Offers a measurement ([`HoseFilter::push`]; kept for the filter while it is lent).
    pub fn push(&mut self, m: Measurement) {
        match &mut self.lent {
            Some(lent) => lent.given.push(Given::Measurement(m)),
            None => {
                let _ = self.filter.push(m);
            }
        }
    }

    /// Records the commands in force from `t` on ([`HoseFilter::set_commands`]; kept for the
    /// filter while it is lent).
    pub fn set_commands(&mut self, t: f64, inputs: &Inputs, attitude: &[Option<Matrix3<f64>>]) {
        match &mut self.lent {
            Some(lent) => lent.given.push(Given::Commands(t, inputs.clone(), attitude.to_vec())),
            None => self.filter.set_commands(t, inputs, attitude),
        }
    }

    /// The thrust residuals the filter has ([`HoseFilter::take_thrust_residuals`]; none
    /// while it is lent: they come with it).
    pub fn take_thrust_residuals(&mut self) -> Vec<(usize, f64)> {
        if self.lent.is_some() { Vec::new() } else { self.filter.take_thrust_residuals() }
    }

    /// Advances the estimate an interval behind ground time `t`, beside the loop, on
    /// telemetry stamped at the instants k·`every` ([`super::core::DENSE_TELEMETRY_INTERVAL`]):
    /// the filter is lent to estimate to the latest instant whose messages are all in (half
    /// an interval after it, later ones being left out), and taken back, waiting for it if
    /// need be, once the next instant's are: a job has an interval to run.
    pub fn estimate_behind(&mut self, t: f64, every: f64) {
        // Strictly after the half interval: a message at its end is still taken.
        let instant = ((t - 0.5 * every) / every - 1e-9).floor() * every;
        if let Some(lent) = &self.lent {
            let intervals = if lent.handover { 2.0 } else { 1.0 };
            if instant <= lent.instant + (intervals - 0.5) * every {
                return;
            }
            let handed_over = lent.handover;
            self.bring_back();
            if handed_over {
                return;
            }
        }
        let window = self.handover.take();
        if window.is_none() && self.filter.waiting_until(instant) == 0 {
            return;
        }
        let stand_in = self.filter.stand_in();
        let mut filter = std::mem::replace(&mut self.filter, stand_in);
        let run = move || {
            let began = std::time::Instant::now();
            if let Some(window) = window {
                filter.set_lane_window(window);
            }
            filter.estimate(instant);
            (filter, began.elapsed())
        };
        match crate::realtime::spawn_beside_loop("dense estimate", run) {
            Ok(job) => self.lent = Some(Lent { instant, job, given: Vec::new(), handover: window.is_some() }),
            // No thread: the stand-in goes on in the filter's place, here.
            Err(e) => {
                tracing::warn!("dense estimate not lent: {e}");
                if let Some(window) = window {
                    self.filter.set_lane_window(window);
                }
                self.filter.estimate(instant);
            }
        }
    }

    /// Takes the filter back (waiting for its job) and hands it what it was given meanwhile.
    /// A job that panicked leaves the stand-in in its place.
    fn bring_back(&mut self) {
        let Some(lent) = self.lent.take() else { return };
        let began = std::time::Instant::now();
        let took = match lent.job.join() {
            Ok((filter, took)) => {
                self.filter = filter;
                took
            }
            Err(_) => {
                tracing::warn!("dense estimate job failed: its stand-in goes on");
                std::time::Duration::ZERO
            }
        };
        self.record.push(took, began.elapsed());
        for given in lent.given {
            match given {
                Given::Measurement(m) => {
                    let _ = self.filter.push(m);
                }
                Given::Commands(t, inputs, attitude) => self.filter.set_commands(t, &inputs, &attitude),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Scenario;
    use crate::estimate::Observation;
    use crate::model::{ChainDynamics, Solve};
    use crate::sim::Rkmk4;

    /// Lent at every instant and taken back an interval on, the filter ends where the same
    /// filter estimating each instant on the control thread ends: the same belief to the
    /// bit, the same measurements waiting. Meanwhile its stand-in answers for it as lent,
    /// and the jobs come back at instants the telemetry alone decides.
    #[test]
    fn a_lent_filter_ends_where_the_filter_estimating_here_ends() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let sc = Scenario::load(&root.join("configs/scenarios/setpoint-2quad.toml")).unwrap();
        let p = &sc.system;
        let formation = sc.trajectory.as_ref().unwrap().sample(p, 0.0).unwrap();
        let cfg = super::super::core::service_filter(p, &formation);
        let (mut here, every) = (HoseFilter::new(p, cfg.clone(), 0.0, formation.state()), 0.1);
        let mut lendable = LendableFilter::new(HoseFilter::new(p, cfg, 0.0, formation.state()));
        let (mut truth, mut u) = (sc.initial.clone(), formation.inputs());
        let mut integrator = Rkmk4::new(p, ChainDynamics::new());
        let mut rng = crate::math::rng::Rng::new(7);
        let mut messages: Vec<(f64, Measurement)> = Vec::new();
        let instant_before = |t: f64| ((t - 0.5 * every) / every - 1e-9).floor() * every;
        let mut lent_at: Vec<(f64, f64)> = Vec::new();
        for k in 0..=100 {
            let t = k as f64 * 0.02;
            if k % 5 == 0 {
                // Each vehicle's position and attitude at the instant, arriving 4 ms and
                // 14 ms after it.
                let points = truth.positions(p);
                for (j, q) in p.quads().iter().enumerate() {
                    let noise = nalgebra::Vector3::from_fn(|_, _| 0.02 * rng.normal());
                    let arrival = t + 0.004 + 0.01 * j as f64;
                    for observation in
                        [Observation::Position(points[q.index] + noise), Observation::Attitude(truth.R[j])]
                    {
                        messages.push((arrival, Measurement { t, quad: j, observation }));
                    }
                }
            }
            if k == 60 {
                // New commands, handed over to the lent filter when it is back.
                u.f.iter_mut().for_each(|f| *f *= 1.02);
                here.set_commands(t, &u, &[None, None]);
                lendable.set_commands(t, &u, &[None, None]);
            }
            let (due, later): (Vec<_>, Vec<_>) = messages.drain(..).partition(|(arrival, _)| *arrival <= t);
            messages = later;
            for (_, m) in due {
                let _ = here.push(m.clone());
                lendable.push(m);
            }
            let instant = instant_before(t);
            here.estimate(instant.max(0.0));
            lendable.estimate_behind(t, every);
            if lendable.lent() && lent_at.last().is_none_or(|(_, i)| instant > *i + 1e-9) {
                // The stand-in answers as the filter was lent: at the instant before, while
                // the filter here has this one.
                let as_lent = lendable.get().belief().t;
                assert!(lent_at.is_empty() || (as_lent - (instant - every)).abs() < 1e-9, "{as_lent} at {t}");
                lent_at.push((t, instant));
            }
            for _ in 0..20 {
                assert_eq!(integrator.step(p, &mut truth, &u, &[], 1e-3), Solve::Solved);
            }
        }
        // Lent first at 0.06 s (instant 0 complete), then every interval on.
        assert_eq!(lent_at.first().map(|l| l.0), Some(0.06), "{lent_at:?}");
        for w in lent_at.windows(2) {
            assert!((w[1].0 - w[0].0 - every).abs() < 1e-9, "{lent_at:?}");
        }
        let lends = lent_at.len();
        assert_eq!(lendable.record().jobs.len(), lends - 1, "all but the last taken back");
        let back = lendable.here();
        assert!(here.belief().t > 1.8, "{}", here.belief().t);
        assert_eq!(back.belief().t, here.belief().t);
        assert_eq!(back.belief().x, here.belief().x);
        assert_eq!(back.belief().P, here.belief().P);
        assert_eq!(back.waiting(), here.waiting());
        assert_eq!(back.health(2.0), here.health(2.0));
        assert!(!lendable.lent());
        assert_eq!(lendable.record().jobs.len(), lends);
    }
}
