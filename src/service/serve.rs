//! `skyhose serve`, the edge around the [`FlightManager`]: one UDP link per vehicle, the
//! control tick at the configured rate with deadline monitoring, the API's commands in
//! through a bounded channel, the status out through a watch channel, the logs. Every run
//! ends by leaving the vehicles safe (holding on their own, or landing) before the logs
//! close.

use std::time::Duration;

use super::core::{ControlCore, CoreError};
use super::deadline::DeadlineMonitor;
use super::flight::{FlightManager, TeamMode};
use super::journal::{CommandEntry, Entry, EventTracker};
use super::logger::{LogRecord, Logger};
use super::status::{EventStatus, RECENT_EVENTS, Status, TICK_WINDOW, TickLatency};
use crate::config::Scenario;
pub use crate::config::vehicles::VehicleEndpoint;
use crate::link::commands::CommandOutcome;
use crate::link::gcs::GcsLink;
use crate::link::profile::Profile;

/// How long the end of a run waits for the vehicles to acknowledge holding \[s\].
pub const SAFE_STOP: f64 = 1.5;

/// The default control rate \[Hz\].
pub const DEFAULT_RATE: f64 = 100.0;

/// How many API commands may wait for the control task.
pub const COMMAND_CAPACITY: usize = 16;

pub use super::requests::{AnswerReceiver, ApiRequest};

/// Where the vehicles are.
#[derive(Debug, Default)]
pub struct ServeConfig {
    /// Per vehicle (in the scenario's order of quadrotors): where to listen and its sysid.
    pub vehicles: Vec<VehicleEndpoint>,
    /// Stop after this many seconds (none: until shutdown).
    pub duration: Option<f64>,
    /// Control rate \[Hz\] (setpoints sent per second per vehicle).
    pub rate: f64,
    /// The vehicles' autopilot.
    pub profile: Profile,
    /// Vehicle j's autopilot where it differs (a mixed team; vehicles beyond the list:
    /// `profile`).
    pub profiles: Vec<Profile>,
    /// Where to write the structured journal (JSON lines), if anywhere.
    pub journal: Option<std::path::PathBuf>,
    /// Where to write a `.tlog` of all MAVLink traffic, if anywhere.
    pub tlog: Option<std::path::PathBuf>,
    /// Where to publish the status at every tick (the API reads it), if anywhere.
    pub status: Option<std::sync::Arc<tokio::sync::watch::Sender<super::published::Published>>>,
    /// Start idle (vehicles on the ground, or on their own) rather than taking the team on
    /// the LQR at once, holding the scenario's formation.
    pub idle: bool,
    /// An engaged start holds on the vehicles' own hold until the estimate settles
    /// (`[control] settle_first`; [`crate::service::flight::FlightManager::settling_first`]).
    pub settle_first: bool,
    /// Identify each vehicle's attitude loop before the first mission (`[control] identify`).
    pub identify: bool,
    /// The bounds the identified vehicles and their cascade must keep.
    pub identify_bounds: super::identification::LoopBounds,
    /// The safety limits.
    pub limits: crate::safety::Limits,
    /// The API's readers: their limits and counts, reported in the status.
    pub readers: Option<(std::sync::Arc<super::readers::ReadCounters>, super::readers::ReadLimits)>,
    /// Observers' endpoints (`[[forward]]`): each vehicle's traffic forwarded to them.
    pub forward: Vec<crate::link::forward::ForwardSpec>,
    /// The API's commands ([`COMMAND_CAPACITY`]), if any.
    pub commands: Option<tokio::sync::mpsc::Receiver<ApiRequest>>,
    /// MAVLink 2 signing key every link requires (None: unsigned).
    pub signing_key: Option<[u8; 32]>,
    /// Where the log writer runs (None: beside the loop). The service runs the loop on a
    /// thread of its own and its logs, API and emulator on this runtime, so that nothing but
    /// the loop's own work and wake-ups happens on the control thread.
    pub background: Option<tokio::runtime::Handle>,
    /// The control thread's SCHED_FIFO priority with [`serve_on_control_thread`] (0: the
    /// normal scheduler).
    pub realtime_priority: u8,
    /// Told once the controller is designed and the links are bound, just before the loop's
    /// clock starts (an in-process emulated fleet waits for it, so that its clock and the
    /// ground's start together however long the design takes).
    pub ready: Option<tokio::sync::oneshot::Sender<()>>,
    /// A tick's work past this is a loop stall, and holds a team under the service \[s\]
    /// (None: [`crate::service::flight::LOOP_STALL`]).
    pub loop_stall: Option<f64>,
}

/// What a serve run did.
#[derive(Debug, Clone, Default)]
pub struct ServeReport {
    /// Control ticks run.
    pub ticks: usize,
    /// Telemetry messages fed to the estimator.
    pub telemetry: usize,
    /// Setpoints sent.
    pub setpoints: usize,
    /// Ticks whose commands were not finite and so were not sent.
    pub withheld: usize,
    /// Per vehicle: the ground time at which its heartbeat first reported OFFBOARD.
    pub offboard_at: Vec<Option<f64>>,
    /// Per vehicle: the ground time at which its link was first found silent (nothing heard
    /// for [`crate::link::health::SILENT_AFTER`]) after it had been heard.
    pub link_lost: Vec<Option<f64>>,
    /// When ground time 0 was.
    pub started: Option<std::time::Instant>,
    /// Per vehicle: every tracked command that ended (time, command, outcome).
    pub commands: Vec<Vec<(f64, mavlink::dialects::common::MavCmd, CommandOutcome)>>,
    /// Per vehicle at the end: mode name and armed state, per its heartbeats.
    pub modes: Vec<(Option<String>, Option<bool>)>,
    /// Frames written to the tlog.
    pub tlog_records: u64,
    /// Lines written to the journal.
    pub journal_lines: u64,
    /// Log records dropped because the logging task fell behind.
    pub log_dropped: u64,
    /// The write error that stopped the logging, if one did (the flight went on).
    pub log_error: Option<String>,
    /// Per vehicle: whether it acknowledged the hold it was asked for at the end.
    pub held: Vec<bool>,
    /// Ticks that finished after their period, or were skipped, by cause (own work, CPU
    /// contention, not scheduled; `total()` all of them), and the latest.
    pub miss_causes: super::deadline::DeadlineMisses,
    /// The longest tick, from its scheduled start to its end.
    pub longest_tick: Duration,
    /// Ticks whose work (wake-up to end) was a loop stall: (ground time, work \[s\]), the
    /// first [`MAX_STALLS_REPORTED`].
    pub stalls: Vec<(f64, f64)>,
    /// The two-rate filter's covariance jobs and the control thread's joins of them (empty
    /// on the dense filter).
    pub lane: super::core::LaneRecord,
    /// A long hose's take-off: the dense estimate's jobs beside the loop and the control
    /// thread's waits to take the filter back (empty for shorter hoses).
    pub behind: super::core::LaneRecord,
}

/// The most loop stalls a [`ServeReport`] lists.
pub const MAX_STALLS_REPORTED: usize = 1024;

/// Frames wait this long before the tlog, so that a datagram stamped on arrival but polled a
/// tick later still lands in time order \[µs\].
pub const TLOG_REORDER: u64 = 200_000;

/// Hands the tapped frames older than [`TLOG_REORDER`] (all, when `all`) to the logger for
/// the tlog, in time order; the younger ones wait in `pending`.
fn log_tapped(logger: &mut Logger, links: &mut [GcsLink], pending: &mut Vec<(u64, Vec<u8>)>, all: bool) {
    if !logger.tlog {
        return;
    }
    pending.extend(links.iter_mut().flat_map(GcsLink::take_tapped));
    pending.sort_by_key(|(t, _)| *t);
    let cut = if all { u64::MAX } else { crate::link::tlog::unix_us().saturating_sub(TLOG_REORDER) };
    let ready = pending.partition_point(|(t, _)| *t < cut);
    if ready > 0 {
        let rest = pending.split_off(ready);
        logger.send(LogRecord::Frames(std::mem::replace(pending, rest)));
    }
}

/// Why serve stopped early.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// A socket failed.
    #[error("udp: {0}")]
    Io(#[from] std::io::Error),
    /// The control core failed.
    #[error(transparent)]
    Core(#[from] CoreError),
    /// The control rate is not usable.
    #[error("rate = {0}: must be finite, within 1..=1000 Hz")]
    Rate(f64),
    /// The scenario has no formation.
    #[error("scenario {0:?} has no formation (equilibrium) to fly")]
    NoFormation(String),
    /// Configuration does not match the scenario.
    #[error("vehicles: {got} listed for the scenario's {want} quadrotors")]
    Vehicles {
        /// Addresses given.
        got: usize,
        /// Vehicles in the scenario.
        want: usize,
    },
}

/// [`serve`] on a thread of its own ("control", with a single-threaded runtime of its own:
/// its own timer and socket driver), the log writer on the caller's runtime. The API, the
/// emulator and the log writer then never delay a tick's wake-up or lengthen its work by
/// sharing the loop's runtime (`skyhose bench load` measures the difference).
pub async fn serve_on_control_thread(
    sc: &Scenario,
    mut cfg: ServeConfig,
    shutdown: impl std::future::Future<Output = ()> + Send + 'static,
) -> Result<ServeReport, ServeError> {
    cfg.background.get_or_insert_with(tokio::runtime::Handle::current);
    let sc = sc.clone();
    let priority = cfg.realtime_priority;
    crate::realtime::on_own_thread("control", priority, move || async move { serve(&sc, cfg, shutdown).await }).await?
}

/// Runs the loop until `duration` or `shutdown`.
pub async fn serve(
    sc: &Scenario,
    mut cfg: ServeConfig,
    shutdown: impl std::future::Future<Output = ()>,
) -> Result<ServeReport, ServeError> {
    let n_q = sc.system.n_q();
    if cfg.vehicles.len() != n_q {
        return Err(ServeError::Vehicles { got: cfg.vehicles.len(), want: n_q });
    }
    let sysids: Vec<u8> = cfg.vehicles.iter().map(|v| v.sysid).collect();
    if !(cfg.rate.is_finite() && (1.0..=1000.0).contains(&cfg.rate)) {
        return Err(ServeError::Rate(cfg.rate));
    }
    let shape = sc.equilibrium.clone().ok_or_else(|| ServeError::NoFormation(sc.name.clone()))?;
    let core = ControlCore::new(sc)?;
    let mut fm = FlightManager::new(core, sysids.clone(), cfg.profile, shape, cfg.limits.clone(), !cfg.idle)
        .with_profiles(&cfg.profiles);
    if cfg.settle_first {
        fm = fm.settling_first();
    }
    if cfg.identify {
        fm = fm.with_identification(cfg.identify_bounds).with_background_design();
    }
    if let Some(bound) = cfg.loop_stall {
        fm = fm.with_loop_stall(bound);
    }
    let mut links = Vec::with_capacity(n_q);
    for v in &cfg.vehicles {
        let mut link = GcsLink::bind(v.listen, v.sysid).await?;
        if let Some(key) = cfg.signing_key {
            link.require_signing(key, links.len() as u8);
        }
        links.push(link);
    }
    let mut forwarder = match (&cfg.forward[..], &cfg.background) {
        ([], _) => None,
        (specs, Some(rt)) => Some(crate::link::forward::Forwarder::start(specs, rt).await?),
        (specs, None) => Some(crate::link::forward::Forwarder::start(specs, &tokio::runtime::Handle::current()).await?),
    };
    if let Some(f) = &forwarder {
        for l in &links {
            l.forward_to(f.frames.clone());
        }
        for spec in &cfg.forward {
            tracing::info!(endpoint = %spec.endpoint, allow_commands = spec.allow_commands, "forwarding every vehicle's traffic to observers");
        }
    }
    let mut report = ServeReport { offboard_at: vec![None; n_q], link_lost: vec![None; n_q], ..Default::default() };
    // Logging runs in its own task; the files are created (or refused) here, before flying.
    let mut logger = Logger::spawn(cfg.tlog.as_deref(), cfg.journal.as_deref(), cfg.background.as_ref())?;
    if logger.tlog {
        for l in &mut links {
            l.tap();
        }
    }
    let mut tapped: Vec<(u64, Vec<u8>)> = Vec::new();
    let mut events = EventTracker::default();
    let mut recent: std::collections::VecDeque<EventStatus> = std::collections::VecDeque::with_capacity(RECENT_EVENTS);
    let mut profiles: Vec<Profile> = Vec::new();
    for j in 0..n_q {
        let p = cfg.profiles.get(j).copied().unwrap_or(cfg.profile);
        if !profiles.contains(&p) {
            profiles.push(p);
        }
    }
    for p in profiles {
        tracing::info!("{}", p.requirement());
    }
    if let Some(ready) = cfg.ready.take() {
        let _ = ready.send(());
    }
    let start = tokio::time::Instant::now();
    report.started = Some(start.into_std());
    let mut interval = tokio::time::interval(Duration::from_secs_f64(1.0 / cfg.rate));
    interval.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    tokio::pin!(shutdown);
    let period = Duration::from_secs_f64(1.0 / cfg.rate);
    let mut last_deadline: Option<tokio::time::Instant> = None;
    let mut commands = cfg.commands.take();
    let mut requests = super::requests::Requests::default();
    let status_every = ((cfg.rate / super::journal::STATUS_RATE).round() as usize).max(1);
    // Per recent tick: (work from waking to setpoints sent, lateness of the wake-up) [s].
    let mut latency: std::collections::VecDeque<(f64, f64)> = std::collections::VecDeque::with_capacity(TICK_WINDOW);
    let mut latency_figures = TickLatency::default();
    // Each tick's timing and the thread's accounting, to say where a missed deadline's
    // time went.
    let mut deadline = DeadlineMonitor::new(period.as_secs_f64());
    let realtime_priority = crate::realtime::priority_now();
    let ground = |i: tokio::time::Instant| i.saturating_duration_since(start).as_secs_f64();
    loop {
        let scheduled = tokio::select! {
            _ = &mut shutdown => break,
            at = interval.tick() => at,
        };
        let woke = tokio::time::Instant::now();
        if let Some((m, untold)) = deadline.woke(ground(scheduled), ground(woke)) {
            tracing::info!(
                t = m.t,
                untold_before = untold,
                late_ms = m.late_ms,
                previous_ms = m.previous_ms,
                queued_ms = m.queued_ms,
                not_scheduled_ms = m.not_scheduled_ms,
                own_work_ms = m.own_work_ms,
                cause = ?m.cause,
                "control tick missed its deadline"
            );
        }
        // The previous tick's work must have ended before this one was due.
        if last_deadline.take().is_some_and(|d| scheduled > d + period / 2) {
            deadline.skipped(); // a whole tick was skipped
        }
        let t = start.elapsed().as_secs_f64();
        if cfg.duration.is_some_and(|d| t >= d) {
            break;
        }
        for (j, link) in links.iter_mut().enumerate() {
            for (arrival, msg, tel) in link.poll(t) {
                fm.heard(j, arrival, &msg, &tel);
                report.offboard_at[j] = report.offboard_at[j].or(fm.vehicles()[j].session.offboard_at());
                report.telemetry += 1;
            }
        }
        for (j, link) in links.iter().enumerate() {
            if link.connected() && report.link_lost[j].is_none() && link.health.report(t).silent {
                report.link_lost[j] = Some(t);
                tracing::warn!(vehicle = j, t, "link lost: nothing heard for {} s", crate::link::health::SILENT_AFTER);
            }
        }
        if let Some(rx) = &mut commands {
            requests.take(rx, &fm, t);
        }
        // What observers may pass on (parameter reads; commands where allowed), by our links.
        if let Some(f) = &mut forwarder {
            while let Ok((target, msg)) = f.passed.try_recv() {
                for (link, &sysid) in links.iter_mut().zip(&sysids) {
                    if target == 0 || target == sysid {
                        link.send(&msg).await?;
                    }
                }
            }
        }
        requests.apply(&mut fm, t).await;
        if !links.iter().all(GcsLink::connected) {
            requests.reply();
            deadline.done(ground(tokio::time::Instant::now()));
            continue;
        }
        report.ticks += 1;
        let health: Vec<_> = links.iter().map(|l| l.health.report(t)).collect();
        let out = fm.tick(t, &health);
        let mut sent_commands = Vec::new();
        for (j, msg) in &out {
            if let Some(c) = CommandEntry::of(msg) {
                sent_commands.push(c);
                report.setpoints += 1;
            }
            links[*j].send(msg).await?;
        }
        log_tapped(&mut logger, &mut links, &mut tapped, false);
        // The desired state now, sampled once for the journal and the status.
        let desired = if logger.journal || cfg.status.is_some() { fm.core().desired(t) } else { None };
        let resets = fm.core().filter().health(t).resets;
        for e in
            events.events(t, fm.sessions(), resets).into_iter().chain(fm.take_events().into_iter().map(Entry::from))
        {
            if let Entry::Event { t, vehicle, event, detail } = &e {
                if recent.len() == RECENT_EVENTS {
                    recent.pop_front();
                }
                recent.push_back(EventStatus {
                    t: *t,
                    vehicle: *vehicle,
                    event: event.to_string(),
                    detail: detail.clone(),
                });
            }
            if logger.journal {
                logger.entry(e);
            }
        }
        if logger.journal {
            let x0 = fm.core().filter().belief().x.x0;
            let x0_desired = desired.as_ref().map(|d| [d.x[0].x, d.x[0].y, d.x[0].z]);
            logger.entry(Entry::Tick { t, x0: [x0.x, x0.y, x0.z], x0_desired, commands: sent_commands });
        }
        // The status: published every tick, journaled at STATUS_RATE (what a replay serves).
        let journal_status = logger.journal && report.ticks % status_every == 0;
        if cfg.status.is_some() || journal_status {
            let health: Vec<_> = links.iter().zip(&sysids).map(|(l, &s)| (s, l.health.report(t))).collect();
            let mut st = Status::of(t, report.ticks, &fm, &health, desired.as_ref());
            st.deadline_misses = deadline.misses.total();
            st.deadline_miss_causes = deadline.misses.clone();
            st.realtime_priority = realtime_priority;
            st.forwarding = forwarder.as_ref().map(|f| f.status()).unwrap_or_default();
            st.readers = cfg.readers.as_ref().map(|(c, l)| c.status(l));
            if report.ticks % 10 == 0 || latency_figures.ticks == 0 {
                latency_figures = TickLatency::of(latency.make_contiguous());
            }
            st.tick_latency = latency_figures;
            if journal_status {
                logger.entry(Entry::Status(Box::new(st.clone())));
            }
            if let Some(tx) = &cfg.status {
                st.events = recent.iter().cloned().collect();
                let missions = requests.missions(&fm, report.ticks % status_every == 0);
                tx.send_replace(super::published::Published::live_with(st, missions));
            }
        }
        requests.reply();
        let done = tokio::time::Instant::now();
        deadline.done(ground(done));
        let work = done.saturating_duration_since(scheduled);
        if latency.len() == TICK_WINDOW {
            latency.pop_front();
        }
        let own = done.saturating_duration_since(woke).as_secs_f64();
        latency.push_back((own, woke.saturating_duration_since(scheduled).as_secs_f64()));
        report.longest_tick = report.longest_tick.max(work);
        last_deadline = Some(scheduled + period);
        if fm.watch_loop(ground(done), own) && report.stalls.len() < MAX_STALLS_REPORTED {
            report.stalls.push((ground(done), own));
        }
    }
    report.miss_causes = deadline.misses;
    report.withheld = fm.withheld();
    // Leave every vehicle safe before going: a flying team is asked to hold on its own (PX4
    // AUTO.LOITER), the request retried until acknowledged or SAFE_STOP has passed; a
    // landing team goes on landing by itself; a team on the ground stays there.
    let stop_at = start.elapsed().as_secs_f64();
    let (mode, _, _) = fm.mode();
    let must_hold = matches!(mode, TeamMode::Flying | TeamMode::TakingOff | TeamMode::Holding);
    let vehicles = fm.vehicles_mut();
    if must_hold {
        for (j, link) in links.iter_mut().enumerate() {
            let hold = vehicles[j].session.request_hold(stop_at);
            link.send(&hold).await?;
        }
    }
    while must_hold
        && start.elapsed().as_secs_f64() - stop_at < SAFE_STOP
        && !vehicles.iter().all(|v| v.session.hold_accepted())
    {
        tokio::time::sleep(Duration::from_millis(10)).await;
        let t = start.elapsed().as_secs_f64();
        for (j, link) in links.iter_mut().enumerate() {
            for (arrival, msg, tel) in link.poll(t) {
                vehicles[j].session.heard(arrival, &msg, &tel);
            }
            for msg in vehicles[j].session.outgoing(t) {
                link.send(&msg).await?;
            }
        }
    }
    report.held = vehicles.iter().map(|v| !must_hold || v.session.hold_accepted()).collect();
    for (j, held) in report.held.iter().enumerate() {
        if !held {
            tracing::warn!(vehicle = j, "did not acknowledge the hold request: its own failsafe takes over");
        }
    }
    if logger.journal {
        let t = start.elapsed().as_secs_f64();
        let resets = fm.core().filter().health(t).resets;
        for e in
            events.events(t, fm.sessions(), resets).into_iter().chain(fm.take_events().into_iter().map(Entry::from))
        {
            logger.entry(e);
        }
        let detail = format!("team {mode:?}; hold requested: {must_hold}");
        logger.entry(Entry::Event { t, vehicle: None, event: "stopped", detail });
    }
    log_tapped(&mut logger, &mut links, &mut tapped, true);
    let logged = logger.finish().await;
    if let Some(e) = &logged.error {
        tracing::error!("logging stopped: {e}");
    }
    if logged.dropped > 0 {
        tracing::warn!(dropped = logged.dropped, "log records dropped: the logging task fell behind");
    }
    report.tlog_records = logged.tlog_records;
    report.journal_lines = logged.journal_lines;
    report.log_dropped = logged.dropped;
    report.log_error = logged.error;
    report.commands = fm.sessions().map(|s| s.outcomes().to_vec()).collect();
    report.modes = fm.sessions().map(|s| (s.mode_name(), s.armed())).collect();
    report.lane = fm.core().lane_record().clone();
    report.behind = fm.core().behind_record().clone();
    Ok(report)
}
