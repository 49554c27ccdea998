//! Threads of their own at real-time priority (an edge: it asks the kernel): the control
//! loop, and the emulated fleet standing in for vehicles that would fly on hardware of
//! their own. Each gets a single-threaded tokio runtime (its own timer and socket driver),
//! so that nothing else the process runs delays its wake-ups.

use std::future::Future;

/// The calling thread's SCHED_FIFO (or SCHED_RR) priority, as the kernel has it; 0 on the
/// normal scheduler.
pub fn priority_now() -> u8 {
    use thread_priority::{ThreadSchedulePolicy, thread_native_id, thread_schedule_policy_param};
    match thread_schedule_policy_param(thread_native_id()) {
        Ok((ThreadSchedulePolicy::Realtime(_), p)) => p.sched_priority.clamp(0, 99) as u8,
        _ => 0,
    }
}

/// Sets the calling thread's policy and cross-platform priority `value` (0..=99).
fn set_own(value: u8, policy: thread_priority::ThreadSchedulePolicy) -> Result<(), String> {
    let v = thread_priority::ThreadPriorityValue::try_from(value).map_err(|e| e.to_string())?;
    let id = thread_priority::thread_native_id();
    thread_priority::set_thread_priority_and_policy(id, thread_priority::ThreadPriority::Crossplatform(v), policy)
        .map_err(|e| format!("{e:?}"))
}

/// SCHED_FIFO, for [`set_own`].
const FIFO: thread_priority::ThreadSchedulePolicy =
    thread_priority::ThreadSchedulePolicy::Realtime(thread_priority::RealtimeThreadSchedulePolicy::Fifo);

/// Puts the calling thread (`what`, for the log) on SCHED_FIFO at `priority` (1..=99), or
/// says why it could not and leaves it on the normal scheduler.
pub fn set_fifo(priority: u8, what: &str) {
    let set = set_own(priority, FIFO);
    match set {
        Ok(()) => tracing::info!(priority, "{what} thread on SCHED_FIFO"),
        Err(e) => {
            tracing::warn!(priority, "{what}: SCHED_FIFO refused ({e}; needs CAP_SYS_NICE or root): normal priority")
        }
    }
}

/// How far below the control loop's SCHED_FIFO priority its jobs run.
pub const BESIDE_LOOP: u8 = 2;

/// Puts the calling thread [`BESIDE_LOOP`] below the SCHED_FIFO priority it inherited
/// (`what`, for the log; nothing on the normal scheduler). On Linux a thread starts with its
/// creator's policy and priority (PTHREAD_INHERIT_SCHED), so work the control thread starts
/// beside its loop (covariance jobs, planning, identification) ran at the loop's own
/// priority: an equal that the loop cannot preempt. Below it (and below the emulated fleet,
/// one below the loop), the loop and the vehicles' stand-in come first, while the jobs still
/// come before every normal process. On the normal scheduler instead, a mission's planning
/// waited behind the browsers of tests/dashboard.rs, and its test timed out in 2 of 3 runs.
pub fn set_beside_loop(what: &str) {
    let inherited = priority_now();
    if inherited == 0 {
        return;
    }
    let set = set_own(inherited.saturating_sub(BESIDE_LOOP).max(1), FIFO);
    if let Err(e) = set {
        tracing::warn!("{what}: could not go below the control loop's SCHED_FIFO ({e}): it competes with the loop");
    }
}

/// Runs `f` on a thread of its own named `name`, beside the control loop: below its
/// priority ([`set_beside_loop`]).
pub fn spawn_beside_loop<T: Send + 'static>(
    name: &str,
    f: impl FnOnce() -> T + Send + 'static,
) -> std::io::Result<std::thread::JoinHandle<T>> {
    let what = name.to_string();
    std::thread::Builder::new().name(what.clone()).spawn(move || {
        set_beside_loop(&what);
        f()
    })
}

/// The niceness of background work beside the control loop (rehearsals): a tenth of a
/// normal thread's share of a contended CPU, so that it still makes progress on a loaded
/// machine (SCHED_IDLE would starve it outright) while the API, the logs and everything at
/// normal priority come first. The control loop and the emulated fleet are on SCHED_FIFO,
/// above all of them.
pub const BACKGROUND_NICE: i32 = 10;

/// Puts the calling thread (`what`, for the log) at [`BACKGROUND_NICE`], or says why not.
pub fn set_background(what: &str) {
    use thread_priority::{NormalThreadSchedulePolicy, ThreadSchedulePolicy};
    // thread_priority maps its cross-platform 0..=99 onto niceness 19..=-20: 22 is nice 10.
    let set = set_own(22, ThreadSchedulePolicy::Normal(NormalThreadSchedulePolicy::Other));
    if let Err(e) = set {
        tracing::warn!("{what}: nice {BACKGROUND_NICE} refused ({e}): normal priority");
    }
}

/// The calling thread's niceness, from /proc/thread-self/stat (None where it cannot be read).
pub fn nice_now() -> Option<i32> {
    let stat = std::fs::read_to_string("/proc/thread-self/stat").ok()?;
    // After the command's closing parenthesis: state is field 3, nice field 19.
    let rest = &stat[stat.rfind(')')? + 2..];
    rest.split_whitespace().nth(19 - 3)?.parse().ok()
}

/// Runs the future `make` builds to its end on a thread of its own named `name`, with a
/// single-threaded runtime, on SCHED_FIFO at `priority` (0: the normal scheduler); resolves
/// to its output.
pub async fn on_own_thread<F, T>(
    name: &str,
    priority: u8,
    make: impl FnOnce() -> F + Send + 'static,
) -> std::io::Result<T>
where
    F: Future<Output = T>,
    T: Send + 'static,
{
    let (tx, rx) = tokio::sync::oneshot::channel();
    let what = name.to_string();
    std::thread::Builder::new().name(what.clone()).spawn(move || {
        if priority > 0 {
            set_fifo(priority, &what);
        }
        // The runtime's blocking threads (planning, files) run below the loop.
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .on_thread_start(|| set_beside_loop("blocking task"))
            .build();
        let _ = tx.send(rt.map(|rt| rt.block_on(make())));
    })?;
    rx.await.unwrap_or_else(|_| Err(std::io::Error::other(format!("the {name} thread ended without a result"))))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_future_runs_to_its_end_on_its_own_named_thread_at_normal_priority() {
        let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
        let (name, priority) = rt
            .block_on(on_own_thread("worker", 0, || async {
                tokio::time::sleep(std::time::Duration::from_millis(5)).await;
                (std::thread::current().name().map(str::to_string), priority_now())
            }))
            .unwrap();
        assert_eq!(name.as_deref(), Some("worker"));
        assert_eq!(priority, 0, "0 leaves it on the normal scheduler");
        assert_ne!(std::thread::current().name(), Some("worker"));
    }

    /// A thread started by one on SCHED_FIFO inherits it (where the kernel grants SCHED_FIFO
    /// here); the control thread's jobs and blocking tasks run below it.
    #[test]
    fn work_beside_a_realtime_loop_runs_below_its_priority() {
        let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
        let (looping, inherited, job, blocking) = rt
            .block_on(on_own_thread("rt-loop", 10, || async {
                let inherited = std::thread::spawn(priority_now).join().unwrap();
                let job = spawn_beside_loop("job", priority_now).unwrap().join().unwrap();
                let blocking = tokio::task::spawn_blocking(priority_now).await.unwrap();
                (priority_now(), inherited, job, blocking)
            }))
            .unwrap();
        if looping == 0 {
            eprintln!("SCHED_FIFO refused here: only the normal scheduler's case is checked");
            assert_eq!((inherited, job, blocking), (0, 0, 0));
        } else {
            assert_eq!((looping, inherited), (10, 10), "a plain thread inherits the loop's SCHED_FIFO");
            let below = 10 - BESIDE_LOOP;
            assert_eq!((job, blocking), (below, below), "a job and a blocking task run below the loop");
        }
    }

    #[test]
    fn background_work_runs_at_nice_10() {
        let nice = std::thread::spawn(|| {
            let before = nice_now();
            set_background("test");
            (before, nice_now())
        });
        let (before, after) = nice.join().unwrap();
        assert_eq!(before, Some(0), "threads start at the process's niceness");
        assert_eq!(after, Some(BACKGROUND_NICE), "lowering one's own priority needs no privilege");
        assert_eq!(nice_now(), Some(0), "only the calling thread changed");
    }
}
