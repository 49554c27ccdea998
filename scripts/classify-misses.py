#!/usr/bin/env python3
"""Why was the control thread late? Reads `perf script` text of a kernel trace taken with

    perf record -k CLOCK_MONOTONIC -a -o trace.data -e sched:sched_switch,sched:sched_waking,\
        timer:hrtimer_start,timer:hrtimer_expire_entry,timer:hrtimer_cancel -- sleep 120
    perf script -i trace.data > trace.txt
    scripts/classify-misses.py trace.txt [--comm control] [--threshold-ms 2] [--list]

and, for every time the thread ran more than the threshold after it was due (its wake-up
timer's expiry, or its wake-up, or at once when it was preempted), says why:

- late timer: the timer the thread armed before sleeping fired late (the guest asked to be
  woken at `expires` and its CPU ran the timer only at `now`);
- run queue: the thread was woken but another task held its CPU;
- no events: the thread was woken and its CPU recorded nothing at all until it ran it.

It also lists on-CPU spans longer than a period. With `--serve-log` (the service's log,
`bench load --serve-log`) it sets each miss the service logged, with the service's own
shares (queued, asleep, own work), beside the trace's account of the same span (runnable,
asleep, running), and counts where the causes agree. With `--samples` the trace is instead
`perf record -F 2000 -g -t <control tid>` of the control thread: the samples in each logged
miss are counted (a stalled virtual CPU takes none). Timestamps are CLOCK_MONOTONIC, as are
the hrtimers' `expires`; the log's wall-clock stamps are moved onto it as of now (same boot).
"""

import argparse
import re
import sys
from collections import defaultdict

LINE = re.compile(r"^\s*(?P<comm>.+?)\s+(?P<tid>\d+)\s+\[(?P<cpu>\d+)\]\s+(?P<ts>\d+\.\d+):\s+(?P<event>[\w:]+):\s*(?P<rest>.*)$")
KV = re.compile(r"(\w+)=(\S+)")


def parse(path):
    with open(path, errors="replace") as f:
        for line in f:
            m = LINE.match(line)
            if not m:
                continue
            rest = m["rest"]
            kv = dict(KV.findall(rest))
            yield m["comm"].strip(), int(m["tid"]), int(m["cpu"]), float(m["ts"]), m["event"], kv, rest


def ns(v):
    return int(v.rstrip(",")) / 1e9


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("trace")
    ap.add_argument("--comm", default="control")
    ap.add_argument("--period-ms", type=float, default=10.0)
    ap.add_argument("--threshold-ms", type=float, default=2.0, help="report runs later than this after due")
    ap.add_argument("--list", action="store_true", help="print every late run")
    ap.add_argument("--samples", action="store_true", help="the trace is of cpu-clock samples of the control thread (perf record -F 2000 -g -t TID): count them in each logged miss (a stalled virtual CPU takes none)")
    ap.add_argument("--serve-log", help="the service's log (bench load --serve-log): each miss it put down to a cause, against the trace's account of the same span")
    a = ap.parse_args()
    period = a.period_ms / 1e3
    if a.samples:
        return samples_in_misses(a.trace, a.serve_log)

    events = list(parse(a.trace))
    if not events:
        sys.exit("no events parsed")
    tids = defaultdict(int)
    for comm, tid, *_ in events:
        if comm == a.comm:
            tids[tid] += 1
    if not tids:
        sys.exit(f"no thread named {a.comm}")
    ctl = max(tids, key=tids.get)

    # Per CPU, the timestamps of all its events (to see whether a CPU ran anything in a span).
    per_cpu = defaultdict(list)
    # The control thread's timeline.
    armed = {}  # hrtimer -> expires, armed by the control thread
    fired = []  # (expires, now, cpu) of the control thread's timers
    on_cpu = []  # (start, end, cpu) spans the thread ran
    runnable_at = None
    running_since = None
    wakes = []  # (ts, waker comm)
    holders = defaultdict(list)  # cpu -> [(ts, next comm)] who got the CPU
    for comm, tid, cpu, ts, ev, kv, rest in events:
        per_cpu[cpu].append(ts)
        if ev == "timer:hrtimer_start" and tid == ctl and kv.get("function") == "hrtimer_wakeup":
            armed[kv.get("hrtimer")] = ns(kv["expires"])
        elif ev == "timer:hrtimer_cancel":
            armed.pop(kv.get("hrtimer"), None)
        elif ev == "timer:hrtimer_expire_entry":
            h = kv.get("hrtimer")
            if h in armed:
                fired.append((armed.pop(h), ns(kv["now"]), cpu))
        elif ev == "sched:sched_waking" and kv.get("pid") == str(ctl):
            wakes.append((ts, comm))
        elif ev == "sched:sched_switch":
            holders[cpu].append((ts, kv.get("next_comm"), kv.get("next_pid")))
            if kv.get("next_pid") == str(ctl):
                running_since = (ts, cpu)
            if kv.get("prev_pid") == str(ctl) and running_since:
                on_cpu.append((running_since[0], ts, running_since[1], kv.get("prev_state")))
                running_since = None
    t0, t1 = events[0][3], events[-1][3]
    print(f"trace {t1 - t0:.1f} s, control thread tid {ctl}, {len(on_cpu)} on-CPU spans, {len(fired)} of its timers fired")
    import bisect

    fired.sort(key=lambda f: f[1])
    fired_at = [n for _, n, _ in fired]
    wake_ts = [w for w, _ in wakes]
    late = [n - e for e, n, _ in fired]
    late.sort()
    if late:
        print(f"its timers' lateness: median {late[len(late) // 2] * 1e3:.3f} ms, worst {late[-1] * 1e3:.1f} ms, over 2 ms: {sum(x > 0.002 for x in late)}")
    long_runs = [(s, e - s) for s, e, *_ in on_cpu if e - s > period]
    print(f"on-CPU spans longer than {a.period_ms:g} ms (own work, or the vCPU stopped while it ran): {len(long_runs)}")
    for s, d in long_runs:
        print(f"  t={s - t0:8.3f} s  ran {d * 1e3:.1f} ms")
    # Each stretch off the CPU: when the thread was due to run (its timer's expiry, or its
    # wake-up), and how long after that it ran.
    stalls = []
    for (s0, e0, c0, state), (s1, e1, c1, _) in zip(on_cpu, on_cpu[1:]):
        k = bisect.bisect_right(fired_at, e0)
        timer = fired[k] if k < len(fired) and fired[k][1] <= s1 else None
        k = bisect.bisect_right(wake_ts, e0)
        woken, waker = wakes[k] if k < len(wakes) and wakes[k][0] <= s1 else (None, None)
        if state.startswith("R"):
            due, woken = e0, e0  # preempted: due at once
        elif timer:
            due = timer[0]
        elif woken is not None:
            due = woken
        else:
            continue
        if s1 - due <= a.threshold_ms / 1e3:
            continue
        parts = {}
        if timer and not state.startswith("R"):
            parts["late timer"] = max(0.0, timer[1] - timer[0])
        ready = woken if woken is not None else s1
        evs = per_cpu[c1]
        silent = bisect.bisect_left(evs, s1) - bisect.bisect_right(evs, ready) == 0
        others = sorted({h[1] for h in holders[c1] if ready < h[0] < s1 and h[2] != str(ctl)})
        parts["no events" if silent else "run queue"] = max(0.0, s1 - ready)
        cause = max(parts, key=parts.get)
        stalls.append((due, s1 - due, state, cause, parts, waker, others[:5]))
    print(f"times the thread ran more than {a.threshold_ms:g} ms after it was due: {len(stalls)}")
    by = defaultdict(list)
    for g in stalls:
        by[g[3]].append(g)
    for cause, gs in sorted(by.items()):
        print(f"  {cause}: {len(gs)}, longest {max(g[1] for g in gs) * 1e3:.1f} ms")
    if a.list:
        for due, d, state, cause, parts, waker, others in stalls:
            p = ", ".join(f"{k} {v * 1e3:.1f}" for k, v in parts.items())
            print(f"  t={due - t0:8.3f} s  ran {d * 1e3:6.1f} ms after due  (slept in state {state})  {cause} ({p} ms)  woken by {waker}  CPU ran {others}")
    if a.serve_log:
        compare(a.serve_log, on_cpu, wakes, t0)


def logged_misses(path):
    """(due, done, late, own work, not scheduled, cause) on CLOCK_MONOTONIC, from the log."""
    import datetime
    import time

    offset = time.clock_gettime(time.CLOCK_REALTIME) - time.clock_gettime(time.CLOCK_MONOTONIC)
    line = re.compile(r"^(\S+Z)\s+INFO control tick missed its deadline .*late_ms=(\S+) previous_ms=(\S+) queued_ms=(\S+) not_scheduled_ms=(\S+) own_work_ms=(\S+) cause=(\w+)")
    for l in open(path, errors="replace"):
        m = line.match(l)
        if m:
            wall = datetime.datetime.strptime(m[1], "%Y-%m-%dT%H:%M:%S.%fZ").replace(tzinfo=datetime.timezone.utc).timestamp()
            late, prev, queued, asleep, own = (float(m[i]) / 1e3 for i in range(2, 7))
            # Logged at the next tick's wake-up, a period or less after the tick ended.
            yield wall - offset, late, own, asleep, m[7]


def samples_in_misses(trace, log):
    """Per logged miss: the control thread's cpu-clock samples from its due time to the log
    line, against the service's own-work figure."""
    import bisect

    head = re.compile(r"^\s*\S.*?\s+\d+\s+(?:\[\d+\]\s+)?(\d+\.\d+):\s+(\d+)\s+cpu-clock")
    ts, period, frames, cur = [], None, [], None
    for l in open(trace, errors="replace"):
        m = head.match(l)
        if m:
            ts.append(float(m[1]))
            period = int(m[2]) / 1e9
            cur = []
            frames.append(cur)
        elif cur is not None and l.strip() and len(cur) < 12:
            cur.append(l.split()[1] if len(l.split()) > 1 else "?")
    if not ts:
        sys.exit("no cpu-clock samples parsed")
    print(f"{len(ts)} samples, one per {period * 1e3:.2f} ms on a CPU")
    print("  logged at [s]   late  own work  not sched. | samples in [due, logged]: count (ms on a CPU)  top frames")
    for logged, late, own, asleep, cause in logged_misses(log):
        due = logged - late - 0.012  # the tick ended up to a period before the log line
        i, j = bisect.bisect_left(ts, due), bisect.bisect_right(ts, logged)
        if i == 0 or j >= len(ts):
            continue
        tops = defaultdict(int)
        for f in frames[i:j]:
            tops[next((x for x in f if "skyhose" in x or "nalgebra" in x or "::" in x), f[0] if f else "?")] += 1
        top = ", ".join(f"{k.split('+')[0][-60:]} ×{v}" for k, v in sorted(tops.items(), key=lambda kv: -kv[1])[:3])
        print(f"  {logged - ts[0]:10.3f} {late * 1e3:6.1f} {own * 1e3:9.1f} {asleep * 1e3:11.1f} | {j - i:4d} ({(j - i) * period * 1e3:5.1f} ms)  {cause}  {top}")


def overlap(a0, a1, spans):
    return sum(max(0.0, min(a1, s1) - max(a0, s0)) for s0, s1 in spans)


def compare(path, on_cpu, wakes, t0):
    """Each miss the service logged: its own account (queued, asleep, own work) against the
    trace's (runnable, asleep, running) over the same span, from its due time to its end."""
    import bisect
    import datetime
    import time

    # The log's wall-clock stamps onto CLOCK_MONOTONIC (the trace's clock), as of now.
    offset = time.clock_gettime(time.CLOCK_REALTIME) - time.clock_gettime(time.CLOCK_MONOTONIC)
    running = [(s, e) for s, e, *_ in on_cpu]
    wake_ts = [w for w, _ in wakes]
    runnable = []
    for (s0, e0, c0, state), (s1, *_r) in zip(on_cpu, on_cpu[1:]):
        if state.startswith("R"):
            runnable.append((e0, s1))
        else:
            k = bisect.bisect_right(wake_ts, e0)
            if k < len(wake_ts) and wake_ts[k] <= s1:
                runnable.append((wake_ts[k], s1))
    line = re.compile(r"^(\S+Z)\s+INFO control tick missed its deadline .*late_ms=(\S+) previous_ms=(\S+) queued_ms=(\S+) not_scheduled_ms=(\S+) own_work_ms=(\S+) cause=(\w+)")
    trace_cause = {"CpuContention": "runnable", "NotScheduled": "asleep", "OwnWork": "running"}
    agree, rows, worst, last_cause = 0, [], 0.0, None
    for l in open(path, errors="replace"):
        m = line.match(l)
        if not m:
            continue
        wall = datetime.datetime.strptime(m[1], "%Y-%m-%dT%H:%M:%S.%fZ").replace(tzinfo=datetime.timezone.utc).timestamp()
        done = wall - offset
        late, prev, queued, asleep, own = (float(m[i]) / 1e3 for i in range(2, 7))
        due = done - late
        if due < running[0][0] or done > running[-1][1]:
            continue
        start = due + prev  # the service's account covers the lateness after the previous tick
        r = overlap(start, done, running)
        q = overlap(start, done, runnable)
        z = max(0.0, done - start - r - q)
        theirs = max({"running": r, "runnable": q, "asleep": z}.items(), key=lambda kv: kv[1])[0]
        if prev >= max(queued, asleep, own):
            # Due while the previous tick ran: the previous tick's cause, as the service says.
            theirs, ok = "previous tick", m[7] == last_cause
        else:
            ok = m[7] not in trace_cause or trace_cause[m[7]] == theirs
        agree += ok
        worst = max(worst, abs(queued - q), abs(asleep - z), abs(own - r))
        last_cause = m[7]
        rows.append((due - t0, late, (queued, asleep, own), (q, z, r), m[7], theirs, ok))
    print(f"service misses in the trace: {len(rows)}; the service's cause and the trace's largest share (or the previous tick's) agree for {agree}")
    print(f"largest difference between the service's and the trace's shares: {worst * 1e3:.2f} ms")
    print("  t [s]    late | service: queued / asleep / own work | trace: runnable / asleep / running [ms]")
    for t, late, svc, tr, cause, theirs, ok in rows:
        f = lambda v: " / ".join(f"{x * 1e3:5.1f}" for x in v)
        print(f"  {t:7.3f} {late * 1e3:6.1f} | {f(svc)} {cause:13s} | {f(tr)} {theirs}{'' if ok else '  DISAGREE'}")


if __name__ == "__main__":
    main()
