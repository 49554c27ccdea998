//! The control tick's deadline, and why a tick missed it. A tick misses when its setpoints go
//! out more than a period after it was due. Where its lateness went is told from the wall
//! clock at the tick's due time, wake-up and end, and from the kernel's count of the time the
//! control thread spent runnable but waiting for a CPU (`/proc/thread-self/schedstat`, whose
//! wait figure is brought up to date each time the thread is put on a CPU, so that read on
//! waking and at the end of a tick it is exact):
//! - waiting for a CPU: another task of the machine held it (CPU contention);
//! - asleep past the due time: the rest of the wake-up's lateness, the thread neither running
//!   nor queued: its timer delivered late, its process stopped, or its virtual CPU not run by
//!   the hypervisor (not scheduled);
//! - its own work: from its wake-up to its end, less any wait for a CPU in between (a virtual
//!   CPU stalled while the thread runs counts here too, so that this figure is an upper bound);
//! - the previous tick: a tick that fell due before the previous one ended inherits its cause.
//!
//! The figures are per thread: they hold when the loop has a thread of its own
//! (`serve_on_control_thread`); read from another thread they are left out.

use std::io::Read;

use serde::Serialize;

/// From the text of `/proc/<pid>/task/<tid>/schedstat` ("on-CPU ns, waiting ns, slices"):
/// the time runnable and waiting for a CPU so far \[s\].
pub fn parse_queued(text: &str) -> Option<f64> {
    let mut f = text.split_ascii_whitespace().map(|s| s.parse::<u64>().ok());
    let (_on_cpu, queued) = (f.next()??, f.next()??);
    Some(queued as f64 * 1e-9)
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

    /// The calling thread's time spent waiting for a CPU so far \[s\].
    pub fn queued(&mut self) -> Option<f64> {
        use std::io::Seek;
        let (file, owner) = self.file.as_mut()?;
        if *owner != std::thread::current().id() {
            return None;
        }
        self.buf.clear();
        file.rewind().ok()?;
        file.read_to_string(&mut self.buf).ok()?;
        parse_queued(&self.buf)
    }
}

/// Why a tick missed its deadline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum MissCause {
    /// Most of the lateness was the tick's own run (its work, or its CPU stalled under it).
    OwnWork,
    /// Most of it the thread was runnable, waiting for a CPU another task held.
    CpuContention,
    /// Most of it the thread was asleep past its due time: its wake-up not delivered on time
    /// (a virtual machine's stalled CPU, a stopped process).
    NotScheduled,
    /// The accounting could not be read.
    Unknown,
}

/// One tick's timing: ground times \[s\] and the thread's wait for a CPU so far \[s\] (None
/// without accounting).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickTimes {
    /// When it was due.
    pub due: f64,
    /// When the thread woke for it.
    pub woke: f64,
    /// When its setpoints were sent.
    pub done: f64,
    /// Waited for a CPU so far, on waking.
    pub queued_at_wake: Option<f64>,
    /// Waited for a CPU so far, at the end.
    pub queued_at_done: Option<f64>,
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
    /// Asleep past the due time.
    pub not_scheduled_ms: f64,
    /// Its own run, from waking to the end, less its waits for a CPU.
    pub own_work_ms: f64,
    /// The largest share; the previous tick's cause where that is the largest.
    pub cause: MissCause,
}

impl DeadlineMiss {
    /// The tick `now`, the previous one `last` (its cause `last_cause`).
    pub fn of(last: &TickTimes, last_cause: MissCause, now: &TickTimes) -> Self {
        let start = now.due.max(last.done);
        let previous = (last.done.min(now.done) - now.due).max(0.0);
        let waited = |a: Option<f64>, b: Option<f64>| Some((b? - a?).max(0.0));
        let parts = waited(last.queued_at_done, now.queued_at_wake).zip(waited(now.queued_at_wake, now.queued_at_done));
        let wake_late = (now.woke - start).max(0.0);
        let run = (now.done - now.woke.max(start)).max(0.0);
        let ms = |s: f64| s * 1e3;
        let Some((queued_waking, queued_running)) = parts else {
            let cause = if previous > wake_late + run { last_cause } else { MissCause::Unknown };
            return Self {
                t: now.due,
                late_ms: ms(now.done - now.due),
                previous_ms: ms(previous),
                queued_ms: 0.0,
                not_scheduled_ms: 0.0,
                own_work_ms: 0.0,
                cause,
            };
        };
        // The wait on waking may have begun before the due time (a wake-up for I/O just
        // before it): only its part in the lateness counts.
        let queued_waking = queued_waking.min(wake_late);
        let queued_running = queued_running.min(run);
        let asleep = wake_late - queued_waking;
        let own = run - queued_running;
        let queued = queued_waking + queued_running;
        let cause = if previous >= queued && previous >= asleep && previous >= own {
            last_cause
        } else if own >= queued && own >= asleep {
            MissCause::OwnWork
        } else if queued >= asleep {
            MissCause::CpuContention
        } else {
            MissCause::NotScheduled
        };
        Self {
            t: now.due,
            late_ms: ms(now.done - now.due),
            previous_ms: ms(previous),
            queued_ms: ms(queued),
            not_scheduled_ms: ms(asleep),
            own_work_ms: ms(own),
            cause,
        }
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

    fn tick(due: f64, woke: f64, done: f64, q_wake: f64, q_done: f64) -> TickTimes {
        TickTimes { due, woke, done, queued_at_wake: Some(q_wake), queued_at_done: Some(q_done) }
    }

    #[test]
    fn schedstat_text_is_read_in_seconds_and_bad_text_is_none() {
        let q = parse_queued("2500000000 1000 7\n").expect("parsed");
        assert!((q - 1e-6).abs() < 1e-15, "{q}");
        assert_eq!(parse_queued("12 x 3"), None);
        assert_eq!(parse_queued(""), None);
    }

    #[test]
    fn the_calling_thread_reads_its_own_wait_and_no_other_thread_does() {
        let mut clock = ThreadClock::open();
        let Some(a) = clock.queued() else { return }; // no procfs: nothing to check
        let b = clock.queued().expect("read again");
        assert!(b >= a && a >= 0.0, "{a} → {b}");
        let other = std::thread::scope(|s| s.spawn(|| clock.queued()).join().unwrap());
        assert_eq!(other, None);
    }

    #[test]
    fn a_miss_is_put_down_to_the_largest_share_of_its_lateness() {
        // The last tick ended at 1.000 (5.0 s waited so far); this one was due at 1.010.
        let last = tick(0.990, 0.9905, 1.000, 5.0, 5.0);
        // Woke on time, ran 16 ms: its own work.
        let m = DeadlineMiss::of(&last, MissCause::Unknown, &tick(1.010, 1.0101, 1.026, 5.0, 5.0));
        assert_eq!(m.cause, MissCause::OwnWork);
        assert!((m.late_ms - 16.0).abs() < 1e-9 && (m.own_work_ms - 15.9).abs() < 1e-9, "{m:?}");
        // Woke 14 ms late, all of it queued behind others, then ran 1 ms.
        let m = DeadlineMiss::of(&last, MissCause::Unknown, &tick(1.010, 1.024, 1.025, 5.014, 5.014));
        assert_eq!(m.cause, MissCause::CpuContention);
        assert!((m.queued_ms - 14.0).abs() < 1e-9, "{m:?}");
        // Preempted for 12 ms while it ran.
        let m = DeadlineMiss::of(&last, MissCause::Unknown, &tick(1.010, 1.010, 1.025, 5.0, 5.012));
        assert_eq!(m.cause, MissCause::CpuContention);
        // Woke 15 ms late without waiting for a CPU: asleep.
        let m = DeadlineMiss::of(&last, MissCause::Unknown, &tick(1.010, 1.025, 1.026, 5.0, 5.0));
        assert_eq!(m.cause, MissCause::NotScheduled);
        assert!((m.not_scheduled_ms - 15.0).abs() < 1e-9 && m.late_ms > 10.0, "{m:?}");
        // No accounting: unknown, and the lateness still told.
        let none = TickTimes { queued_at_wake: None, queued_at_done: None, ..tick(1.010, 1.025, 1.026, 0.0, 0.0) };
        let m = DeadlineMiss::of(&last, MissCause::Unknown, &none);
        assert_eq!((m.cause, m.queued_ms), (MissCause::Unknown, 0.0));
        assert!((m.late_ms - 16.0).abs() < 1e-9);
    }

    #[test]
    fn a_tick_due_while_the_last_ran_inherits_its_cause() {
        // The last tick ran to 1.031 (due at 1.000: queued); this one, due at 1.010, ran at once.
        let last = tick(1.000, 1.029, 1.031, 5.000, 5.029);
        let m = DeadlineMiss::of(&last, MissCause::CpuContention, &tick(1.010, 1.0311, 1.032, 5.029, 5.029));
        assert_eq!(m.cause, MissCause::CpuContention, "{m:?}");
        assert!((m.previous_ms - 21.0).abs() < 1e-9, "{m:?}");
    }

    #[test]
    fn misses_are_counted_by_cause_and_the_latest_kept() {
        let mut d = DeadlineMisses::default();
        let last = tick(0.990, 0.9905, 1.000, 0.0, 0.0);
        for i in 0..RECENT_MISSES + 3 {
            let now =
                if i % 2 == 0 { tick(1.010, 1.010, 1.030, 0.0, 0.0) } else { tick(1.010, 1.029, 1.030, 0.019, 0.019) };
            d.record(DeadlineMiss { t: i as f64, ..DeadlineMiss::of(&last, MissCause::Unknown, &now) });
            if i % 2 == 1 {
                d.record_skipped(); // put down to the same cause
            }
        }
        assert_eq!((d.own_work, d.cpu_contention, d.total()), (10, 18, 28));
        assert_eq!(d.recent.len(), RECENT_MISSES);
        assert_eq!(d.recent.last().unwrap().t, (RECENT_MISSES + 2) as f64);
    }
}
