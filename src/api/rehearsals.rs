//! Rehearsals started over the API (`POST /api/v1/missions/{id}/rehearse`): the live team's
//! configuration flies a stored mission many times in virtual time, on threads of their own
//! at nice 10 (a tenth of a normal thread's share of a busy CPU; the control loop is on
//! SCHED_FIFO above everything), one rehearsal at a time; `GET /api/v1/rehearsals/{id}` follows it. With `[rehearsal] require_go`, a mission
//! starts only when its latest rehearsal is a go.

use std::sync::{Arc, Mutex};

use serde::{Deserialize, Serialize};

use super::ApiError;
use crate::config::Scenario;
use crate::config::service::{MAX_API_SEEDS, ServiceConfig};
use crate::mission::Mission;
use crate::rehearsal::{Conditions, FlightRecord, Rehearsal, Report};

/// Finished rehearsals kept (the oldest are dropped).
pub const KEPT: usize = 16;

/// A rehearsal's state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum JobState {
    /// Flights still to fly.
    Running,
    /// Every flight flown: the report is in.
    Done,
}

/// One rehearsal.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct RehearsalJob {
    /// Its id.
    pub id: u32,
    /// The mission rehearsed.
    pub mission: u32,
    /// Flights in it.
    pub seeds: u64,
    /// Flights flown so far.
    pub flown: u64,
    /// Running or done.
    pub state: JobState,
    /// The report, once done (see docs/rehearsal.md).
    #[schema(value_type = Option<Object>)]
    pub report: Option<Report>,
}

/// `POST /api/v1/missions/{id}/rehearse`'s body (optional).
#[derive(Debug, Default, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RehearseBody {
    /// Flights (1..=1024; default: `[rehearsal] seeds`).
    pub seeds: Option<u64>,
}

/// What a rehearsal needs of the live service.
#[derive(Debug, Clone)]
pub struct RehearsalSetup {
    /// The service's configuration.
    pub config: ServiceConfig,
    /// Its scenario.
    pub scenario: Scenario,
    /// The conditions flights draw from (`[rehearsal] conditions`).
    pub conditions: Conditions,
}

/// The rehearsals of a live service.
#[derive(Debug)]
pub struct Rehearsals {
    setup: RehearsalSetup,
    jobs: Mutex<Vec<RehearsalJob>>,
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl Rehearsals {
    /// Rehearsals of `setup`'s team.
    pub fn new(setup: RehearsalSetup) -> Arc<Self> {
        Arc::new(Self { setup, jobs: Mutex::new(Vec::new()) })
    }

    /// Starts rehearsing `mission` (stored as `mission_id`) over `seeds` flights (None: the
    /// configured number); refused while another runs.
    pub fn start(
        self: &Arc<Self>,
        mission_id: u32,
        mission: Mission,
        seeds: Option<u64>,
    ) -> Result<RehearsalJob, ApiError> {
        let seeds = seeds.unwrap_or(self.setup.config.rehearsal.seeds);
        if !(1..=MAX_API_SEEDS).contains(&seeds) {
            return Err(ApiError::new(
                400,
                "invalid_parameter",
                format!("seeds = {seeds}: must be within 1..={MAX_API_SEEDS}"),
            ));
        }
        let s = &self.setup;
        let rehearsal = Rehearsal::new(&s.config, s.scenario.clone(), mission, s.conditions.clone())
            .map_err(|e| ApiError::new(422, "mission_invalid", e.to_string()))?;
        let job = {
            let mut jobs = lock(&self.jobs);
            if let Some(r) = jobs.iter().find(|j| j.state == JobState::Running) {
                return Err(ApiError::new(409, "conflict", format!("rehearsal {} is running; one at a time", r.id)));
            }
            let id = jobs.last().map_or(1, |j| j.id + 1);
            let job = RehearsalJob { id, mission: mission_id, seeds, flown: 0, state: JobState::Running, report: None };
            jobs.push(job.clone());
            let excess = jobs.len().saturating_sub(KEPT);
            jobs.drain(..excess);
            job
        };
        let me = Arc::clone(self);
        let id = job.id;
        let thresholds = rehearsal.conditions().thresholds;
        std::thread::Builder::new()
            .name("rehearsal".into())
            .spawn(move || {
                let workers = std::thread::available_parallelism().map_or(1, |n| n.get());
                let next = std::sync::atomic::AtomicU64::new(1);
                let records: Mutex<Vec<FlightRecord>> = Mutex::new(Vec::new());
                std::thread::scope(|scope| {
                    for _ in 0..workers.min(seeds as usize) {
                        scope.spawn(|| {
                            crate::realtime::set_background("rehearsal");
                            loop {
                                let seed = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                                if seed > seeds {
                                    break;
                                }
                                let t = std::time::Instant::now();
                                let mut r = rehearsal.fly(seed);
                                r.wall_seconds = t.elapsed().as_secs_f64();
                                lock(&records).push(r);
                                me.update(id, |j| j.flown += 1);
                            }
                        });
                    }
                });
                let records = records.into_inner().unwrap_or_else(|e| e.into_inner());
                let report = Report::of(&records, thresholds);
                me.update(id, |j| {
                    j.report = Some(report);
                    j.state = JobState::Done;
                });
            })
            .map_err(|e| ApiError::new(503, "unavailable", format!("cannot start the rehearsal's thread: {e}")))?;
        Ok(job)
    }

    fn update(&self, id: u32, f: impl FnOnce(&mut RehearsalJob)) {
        if let Some(j) = lock(&self.jobs).iter_mut().find(|j| j.id == id) {
            f(j);
        }
    }

    /// Rehearsal `id`.
    pub fn get(&self, id: u32) -> Option<RehearsalJob> {
        lock(&self.jobs).iter().find(|j| j.id == id).cloned()
    }

    /// Every rehearsal kept, with its report once done.
    pub fn list(&self) -> Vec<RehearsalJob> {
        lock(&self.jobs).clone()
    }

    /// With `[rehearsal] require_go`: why mission `id` may not start (no finished
    /// rehearsal, or the latest a no-go); None when it may.
    pub fn refusal(&self, mission: u32) -> Option<ApiError> {
        if !self.setup.config.rehearsal.require_go {
            return None;
        }
        let jobs = lock(&self.jobs);
        let latest = jobs.iter().rev().find(|j| j.mission == mission && j.state == JobState::Done);
        let why = match latest.and_then(|j| j.report.as_ref().map(|r| (j.id, r))) {
            None => format!(
                "mission {mission} has no finished rehearsal, and [rehearsal] require_go is set: POST /api/v1/missions/{mission}/rehearse first"
            ),
            Some((_, r)) if r.verdict.go => return None,
            Some((id, r)) => {
                format!("mission {mission}'s latest rehearsal ({id}) is a no-go: {}", r.verdict.missed.join("; "))
            }
        };
        Some(ApiError::new(409, "conflict", why))
    }
}
