//! The control tick's deadline, and why a tick missed it. A tick misses when its setpoints go
//! out more than a period after it was due. Where its lateness went is told from the wall
//! clock at the tick's due time, wake-up and end, and from the kernel's accounting of the
//! control thread (`/proc/thread-self/schedstat`): its time on a CPU (less the time the
//! hypervisor took its virtual CPU away, which this kernel accounts as stolen), and its time
//! runnable but waiting for a CPU. Both are brought up to date whenever the thread is put on
//! a CPU, so read on waking they are exact; the wait is read at the end of a tick too, and
//! the time on a CPU of a tick is taken at the next wake-up, the account waiting one tick.
//! - waiting for a CPU: another task of the machine held it (CPU contention);
//! - not scheduled: asleep past its due time (its wake-up delivered late, its process
//!   stopped), or its virtual CPU stalled under it while it ran, where the hypervisor
//!   reports the stall as stolen time;
//! - its own work: its time on a CPU from waking to the end, an upper bound: it includes any
//!   wake-up for I/O before the next tick, and a stall the hypervisor does not report as
//!   stolen (docs/performance.md shows one, in perf's samples);
//! - the previous tick: a tick that fell due before the previous one ended inherits its cause.
//!
//! The figures are per thread: they hold when the loop has a thread of its own
//! (`serve_on_control_thread`); read from another thread they are left out.

use std::io::Read;

use serde::Serialize;

/// The control thread's scheduler accounting so far \[s\].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SchedTimes {
    /// On a CPU.
    pub on_cpu: f64,
    /// Runnable, waiting for a CPU.
    pub queued: f64,
}

impl SchedTimes {
    /// From the text of `/proc/<pid>/task/<tid>/schedstat`: "on-CPU ns, waiting ns, slices".
    pub fn parse(text: &str) -> Option<Self> {
        let mut f = text.split_ascii_whitespace().map(|s| s.parse::<u64>().ok());
        let (on_cpu, queued) = (f.next()??, f.next()??);
        Some(Self { on_cpu: on_cpu as f64 * 1e-9, queued: queued as f64 * 1e-9 })
    }
}

/// Reads the accounting of the thread that opened it; `None` where there is none (not Linux,
/// no procfs) or when read from another thread.
pub struct ThreadClock {
    file: Option<(std::fs::File, std::thread::ThreadId)>,
    buf: String,
}

impl ThreadClock {
    /// For the calling thread.
    pub fn open() -> Self {
        let file = std::fs::File::open("/proc/thread-self/schedstat").ok();
        Self { file: file.map(|f| (f, std::thread::current().id())), buf: String::with_capacity(64) }
    }

    /// The calling thread's accounting now.
    pub fn read(&mut self) -> Option<SchedTimes> {
        use std::io::Seek;
        let (file, owner) = self.file.as_mut()?;
        if *owner != std::thread::current().id() {
            return None;
        }
        self.buf.clear();
        file.rewind().ok()?;
        file.read_to_string(&mut self.buf).ok()?;
        SchedTimes::parse(&self.buf)
    }
}

/// Why a tick missed its deadline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum MissCause {
    /// Most of the lateness was the tick's own work on a CPU.
    OwnWork,
    /// Most of it the thread was runnable, waiting for a CPU another task held.
    CpuContention,
    /// Most of it the thread was neither running nor waiting for a CPU in the machine's
    /// view: its wake-up delivered late, its process stopped, its virtual CPU stalled.
    NotScheduled,
    /// The accounting could not be read.
    Unknown,
}

/// One tick's timing: ground times \[s\] and the thread's accounting (None without it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickTimes {
    /// When it was due.
    pub due: f64,
    /// When the thread woke for it.
    pub woke: f64,
    /// When its setpoints were sent.
    pub done: f64,
    /// The accounting on waking.
    pub at_wake: Option<SchedTimes>,
    /// The accounting at the end.
    pub at_done: Option<SchedTimes>,
}

/// One tick that missed, and where its lateness went \[ms\].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, utoipa::ToSchema)]
pub struct DeadlineMiss {
    /// Ground time the tick was due \[s\].
    pub t: f64,
    /// From its due time to its setpoints sent.
    pub late_ms: f64,
    /// Still running the previous tick.
    pub previous_ms: f64,
    /// Runnable, waiting for a CPU.
    pub queued_ms: f64,
    /// Neither running nor waiting: asleep past the due time, or stalled while running.
    pub not_scheduled_ms: f64,
    /// Its own work on a CPU.
    pub own_work_ms: f64,
    /// The largest share; the previous tick's cause where that is the largest.
    pub cause: MissCause,
}

impl DeadlineMiss {
    /// The tick `now`, the one before it `last` (its cause `last_cause`), and the accounting
    /// at the next wake-up (`next_wake`, which has the tick's time on a CPU).
    pub fn of(last: &TickTimes, last_cause: MissCause, now: &TickTimes, next_wake: Option<SchedTimes>) -> Self {
        let start = now.due.max(last.done);
        let previous = (last.done.min(now.done) - now.due).max(0.0);
        let wake_late = (now.woke - start).max(0.0);
        let run = (now.done - now.woke.max(start)).max(0.0);
        let ms = |s: f64| s * 1e3;
        let (Some(before), Some(at_wake), Some(at_done)) = (last.at_done, now.at_wake, now.at_done) else {
            let cause = if previous > wake_late + run { last_cause } else { MissCause::Unknown };
            let late_ms = ms(now.done - now.due);
            return Self {
                t: now.due,
                late_ms,
                previous_ms: ms(previous),
                queued_ms: 0.0,
                not_scheduled_ms: 0.0,
                own_work_ms: 0.0,
                cause,
            };
        };
        // A wait on waking may have begun before the due time (a wake-up for I/O just before
        // it): only its part in the lateness counts.
        let queued_waking = (at_wake.queued - before.queued).clamp(0.0, wake_late);
        let queued_running = (at_done.queued - at_wake.queued).clamp(0.0, run);
        let on_cpu = next_wake.map_or(f64::INFINITY, |n| (n.on_cpu - at_wake.on_cpu).max(0.0));
        let own = (run - queued_running).min(on_cpu);
        let not_scheduled = (wake_late - queued_waking) + (run - queued_running - own);
        let queued = queued_waking + queued_running;
        let cause = if previous >= queued && previous >= not_scheduled && previous >= own {
            last_cause
        } else if own >= queued && own >= not_scheduled {
            MissCause::OwnWork
        } else if queued >= not_scheduled {
            MissCause::CpuContention
        } else {
            MissCause::NotScheduled
        };
        Self {
            t: now.due,
            late_ms: ms(now.done - now.due),
            previous_ms: ms(previous),
            queued_ms: ms(queued),
            not_scheduled_ms: ms(not_scheduled),
            own_work_ms: ms(own),
            cause,
        }
    }
}

/// The control loop's deadline bookkeeping: told when each tick woke and ended (ground
/// times), it accounts each tick at the next wake-up and keeps the misses.
pub struct DeadlineMonitor {
    clock: ThreadClock,
    period: f64,
    last: TickTimes,
    last_cause: MissCause,
    running: Option<(f64, f64, Option<SchedTimes>)>,
    ended: Option<TickTimes>,
    /// The second being logged, misses told in it, and misses not told since the last told.
    told: (f64, usize, usize),
    /// The misses so far.
    pub misses: DeadlineMisses,
}

/// Misses told one by one (logged) per second at most; the rest are counted, and their
/// number told with the next one told, so that a storm of misses does not become a storm of
/// writes from the control thread.
pub const TOLD_PER_SECOND: usize = 5;

impl DeadlineMonitor {
    /// For the calling thread, ticking every `period` seconds.
    pub fn new(period: f64) -> Self {
        let mut clock = ThreadClock::open();
        let now = clock.read();
        let last = TickTimes { due: 0.0, woke: 0.0, done: 0.0, at_wake: now, at_done: now };
        Self {
            clock,
            period,
            last,
            last_cause: MissCause::Unknown,
            running: None,
            ended: None,
            told: (f64::NEG_INFINITY, 0, 0),
            misses: DeadlineMisses::default(),
        }
    }

    /// The thread woke for the tick due at `due`; the tick before it is accounted. If it
    /// missed and is to be told (at most [`TOLD_PER_SECOND`]), it is returned with the number
    /// of misses not told since the last one told.
    pub fn woke(&mut self, due: f64, woke: f64) -> Option<(DeadlineMiss, usize)> {
        let at_wake = self.clock.read();
        self.running = Some((due, woke, at_wake));
        let tick = self.ended.take()?;
        let m = DeadlineMiss::of(&self.last, self.last_cause, &tick, at_wake);
        (self.last, self.last_cause) = (tick, m.cause);
        if tick.done - tick.due <= self.period {
            return None;
        }
        self.misses.record(m);
        let (second, told, untold) = &mut self.told;
        if m.t - *second >= 1.0 {
            (*second, *told) = (m.t, 0);
        }
        if *told == TOLD_PER_SECOND {
            *untold += 1;
            return None;
        }
        *told += 1;
        Some((m, std::mem::take(untold)))
    }

    /// The tick woken for last ended at `done`.
    pub fn done(&mut self, done: f64) {
        if let Some((due, woke, at_wake)) = self.running.take() {
            self.ended = Some(TickTimes { due, woke, done, at_wake, at_done: self.clock.read() });
        }
    }

    /// A tick was skipped (the one after a tick late by more than a period).
    pub fn skipped(&mut self) {
        self.misses.record_skipped();
    }
}

/// The misses so far, by cause, and the latest ones.
#[derive(Debug, Clone, Default, PartialEq, Serialize, utoipa::ToSchema)]
pub struct DeadlineMisses {
    /// Misses whose time was mostly the tick's own work.
    pub own_work: usize,
    /// Mostly waiting for a CPU.
    pub cpu_contention: usize,
    /// Mostly asleep past the due time.
    pub not_scheduled: usize,
    /// Not known (no accounting).
    pub unknown: usize,
    /// The latest, oldest first (at most [`RECENT_MISSES`]).
    pub recent: Vec<DeadlineMiss>,
}

/// How many misses the status lists.
pub const RECENT_MISSES: usize = 16;

impl DeadlineMisses {
    /// Counts `miss`.
    pub fn record(&mut self, miss: DeadlineMiss) {
        *self.count(miss.cause) += 1;
        if self.recent.len() == RECENT_MISSES {
            self.recent.remove(0);
        }
        self.recent.push(miss);
    }

    /// Counts a tick skipped: the one after a tick that missed by more than a period, put
    /// down to that tick's cause.
    pub fn record_skipped(&mut self) {
        let cause = self.recent.last().map_or(MissCause::Unknown, |m| m.cause);
        *self.count(cause) += 1;
    }

    fn count(&mut self, cause: MissCause) -> &mut usize {
        match cause {
            MissCause::OwnWork => &mut self.own_work,
            MissCause::CpuContention => &mut self.cpu_contention,
            MissCause::NotScheduled => &mut self.not_scheduled,
            MissCause::Unknown => &mut self.unknown,
        }
    }

    /// All misses counted.
    pub fn total(&self) -> usize {
        self.own_work + self.cpu_contention + self.not_scheduled + self.unknown
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(on_cpu: f64, queued: f64) -> Option<SchedTimes> {
        Some(SchedTimes { on_cpu, queued })
    }

    /// Due, woke, done; (on CPU, queued) at waking and at the end.
    fn tick(due: f64, woke: f64, done: f64, wake: (f64, f64), end: (f64, f64)) -> TickTimes {
        TickTimes { due, woke, done, at_wake: at(wake.0, wake.1), at_done: at(end.0, end.1) }
    }

    #[test]
    fn schedstat_text_is_read_in_seconds_and_bad_text_is_none() {
        let t = SchedTimes::parse("2500000000 1000 7\n").expect("parsed");
        assert!((t.on_cpu - 2.5).abs() < 1e-12 && (t.queued - 1e-6).abs() < 1e-15, "{t:?}");
        assert_eq!(SchedTimes::parse("12 x 3"), None);
        assert_eq!(SchedTimes::parse(""), None);
    }

    #[test]
    fn the_calling_thread_reads_its_own_time_on_a_cpu_and_no_other_thread_does() {
        let mut clock = ThreadClock::open();
        let Some(a) = clock.read() else { return }; // no procfs: nothing to check
        let t = std::time::Instant::now();
        while t.elapsed().as_secs_f64() < 0.03 {
            std::hint::black_box(t.elapsed());
        }
        std::thread::sleep(std::time::Duration::from_millis(1)); // off the CPU: brought up to date
        let b = clock.read().expect("read again");
        // 30 ms of spinning: on a CPU or waiting for one for most of it, unless the
        // hypervisor took the CPU away.
        assert!(b.on_cpu - a.on_cpu + b.queued - a.queued > 0.010, "{a:?} → {b:?}");
        let other = std::thread::scope(|s| s.spawn(|| clock.read()).join().unwrap());
        assert_eq!(other, None);
    }

    #[test]
    fn a_miss_is_put_down_to_the_largest_share_of_its_lateness() {
        // The last tick ended at 1.000 (5.0 s on a CPU, 1.0 s waited so far); this one was
        // due at 1.010. The next wake-up's reading gives the tick's time on a CPU.
        let last = tick(0.990, 0.9905, 1.000, (4.999, 1.0), (5.0, 1.0));
        let of = |now: &TickTimes, next_cpu: f64| DeadlineMiss::of(&last, MissCause::Unknown, now, at(next_cpu, 0.0));
        // Woke on time, ran 16 ms on a CPU: its own work.
        let m = of(&tick(1.010, 1.0101, 1.026, (5.0, 1.0), (5.0, 1.0)), 5.0159);
        assert_eq!(m.cause, MissCause::OwnWork);
        assert!((m.late_ms - 16.0).abs() < 1e-9 && (m.own_work_ms - 15.9).abs() < 1e-9, "{m:?}");
        // The same 16 ms with 1 ms on a CPU: stalled while it ran.
        let m = of(&tick(1.010, 1.0101, 1.026, (5.0, 1.0), (5.0, 1.0)), 5.001);
        assert_eq!(m.cause, MissCause::NotScheduled);
        assert!((m.own_work_ms - 1.0).abs() < 1e-9 && (m.not_scheduled_ms - 15.0).abs() < 1e-9, "{m:?}");
        // Woke 14 ms late, all of it queued behind others, then ran 1 ms.
        let m = of(&tick(1.010, 1.024, 1.025, (5.0, 1.014), (5.0, 1.014)), 5.001);
        assert_eq!(m.cause, MissCause::CpuContention);
        assert!((m.queued_ms - 14.0).abs() < 1e-9, "{m:?}");
        // Preempted for 12 ms while it ran.
        let m = of(&tick(1.010, 1.010, 1.025, (5.0, 1.0), (5.0, 1.012)), 5.003);
        assert_eq!(m.cause, MissCause::CpuContention);
        // Woke 15 ms late without waiting for a CPU: asleep.
        let m = of(&tick(1.010, 1.025, 1.026, (5.0, 1.0), (5.0, 1.0)), 5.001);
        assert_eq!(m.cause, MissCause::NotScheduled);
        assert!((m.not_scheduled_ms - 15.0).abs() < 1e-9 && m.late_ms > 10.0, "{m:?}");
        // No accounting: unknown, and the lateness still told.
        let none = TickTimes { at_wake: None, at_done: None, ..tick(1.010, 1.025, 1.026, (0.0, 0.0), (0.0, 0.0)) };
        let m = DeadlineMiss::of(&last, MissCause::Unknown, &none, None);
        assert_eq!((m.cause, m.queued_ms), (MissCause::Unknown, 0.0));
        assert!((m.late_ms - 16.0).abs() < 1e-9);
    }

    #[test]
    fn a_tick_due_while_the_last_ran_inherits_its_cause() {
        // The last tick ran to 1.031 (due at 1.000: queued); this one, due at 1.010, ran at once.
        let last = tick(1.000, 1.029, 1.031, (5.0, 5.029), (5.0, 5.029));
        let now = tick(1.010, 1.0311, 1.032, (5.002, 5.029), (5.002, 5.029));
        let m = DeadlineMiss::of(&last, MissCause::CpuContention, &now, at(5.0029, 5.029));
        assert_eq!(m.cause, MissCause::CpuContention, "{m:?}");
        assert!((m.previous_ms - 21.0).abs() < 1e-9, "{m:?}");
    }

    #[test]
    fn the_monitor_accounts_a_tick_at_the_next_wake_up_and_counts_misses_by_cause() {
        let mut d = DeadlineMonitor::new(0.010);
        // Three ticks, the second 25 ms late (the thread's own readings, whatever they are:
        // the cause depends on this machine, the count does not).
        assert_eq!(d.woke(0.010, 0.0101), None);
        d.done(0.011);
        assert_eq!(d.woke(0.020, 0.045), None, "the first tick was on time");
        d.done(0.046);
        let (m, untold) = d.woke(0.050, 0.0501).expect("the second tick missed");
        assert_eq!(untold, 0);
        d.skipped(); // the tick due at 0.030 was skipped: put down to the same cause
        assert!((m.late_ms - 26.0).abs() < 1e-9 && (m.t - 0.020).abs() < 1e-12, "{m:?}");
        assert_eq!(d.misses.total(), 2, "the skipped tick and the late one");
        assert_eq!(d.misses.recent.len(), 1);
    }

    #[test]
    fn a_storm_of_misses_is_told_five_a_second_and_the_rest_counted() {
        let mut d = DeadlineMonitor::new(0.010);
        let mut told = Vec::new();
        // Every tick 15 ms late, for 2.5 s: 250 ticks, the last accounted at no next wake-up.
        for k in 0..250 {
            let due = 0.010 * k as f64;
            if let Some((m, untold)) = d.woke(due, due + 0.015) {
                told.push((m.t, untold));
            }
            d.done(due + 0.016);
        }
        assert_eq!(d.misses.total(), 249);
        // Five told in each of the three seconds begun.
        assert_eq!(told.len(), 3 * TOLD_PER_SECOND, "{told:?}");
        // The first told in a second says how many went untold in the one before.
        assert_eq!(told[TOLD_PER_SECOND].1, 100 - TOLD_PER_SECOND, "{told:?}");
        assert_eq!(told[2 * TOLD_PER_SECOND].1, 100 - TOLD_PER_SECOND, "{told:?}");
    }

    #[test]
    fn misses_are_counted_by_cause_and_the_latest_kept() {
        let mut d = DeadlineMisses::default();
        let last = tick(0.990, 0.9905, 1.000, (0.0, 0.0), (0.0, 0.0));
        for i in 0..RECENT_MISSES + 3 {
            let now = if i % 2 == 0 {
                tick(1.010, 1.010, 1.030, (0.0, 0.0), (0.0, 0.0))
            } else {
                tick(1.010, 1.029, 1.030, (0.0, 0.019), (0.0, 0.019))
            };
            d.record(DeadlineMiss { t: i as f64, ..DeadlineMiss::of(&last, MissCause::Unknown, &now, at(0.020, 0.0)) });
            if i % 2 == 1 {
                d.record_skipped(); // put down to the same cause
            }
        }
        assert_eq!((d.own_work, d.cpu_contention, d.total()), (10, 18, 28));
        assert_eq!(d.recent.len(), RECENT_MISSES);
        assert_eq!(d.recent.last().unwrap().t, (RECENT_MISSES + 2) as f64);
    }
}
