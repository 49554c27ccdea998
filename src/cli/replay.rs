//! `skyhose replay LOG`: serves a recorded run's journal to the API (and so the dashboard)
//! as if live: its status snapshots published at their recorded pace (times `--speed`);
//! commands answer 503 (nothing is flown).

use std::io::BufRead;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use skyhose::api::replay::Replay;
use skyhose::api::{ApiState, Published};

/// How often the replay looks at its cursor (the dashboard streams at 25 Hz).
const PUBLISH_PERIOD: Duration = Duration::from_millis(10);

/// `skyhose replay` arguments.
#[derive(clap::Args, Debug)]
pub struct ReplayArgs {
    /// The journal (JSON lines) a `serve --journal` run wrote.
    log: PathBuf,
    /// Serve the API here.
    #[arg(long, default_value = "127.0.0.1:8080")]
    api: SocketAddr,
    /// Playback speed (2: twice as fast).
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// Keep serving the last snapshot this long after the end \[s\] (default: until Ctrl-C).
    #[arg(long)]
    linger: Option<f64>,
}

/// The status snapshots of a journal: (recorded time, document), each carrying the journal's
/// latest events up to it (as a live status does). Lines that are not JSON are refused,
/// naming the line.
pub fn snapshots(path: &std::path::Path) -> Result<Vec<(f64, serde_json::Value)>> {
    use skyhose::service::status::RECENT_EVENTS;
    let file = std::fs::File::open(path).with_context(|| format!("replay {}", path.display()))?;
    let mut out = Vec::new();
    let mut recent = std::collections::VecDeque::with_capacity(RECENT_EVENTS);
    for (k, line) in std::io::BufReader::new(file).lines().enumerate() {
        let line = line.with_context(|| format!("{}: line {}", path.display(), k + 1))?;
        if line.trim().is_empty() {
            continue;
        }
        let mut v: serde_json::Value = serde_json::from_str(&line)
            .with_context(|| format!("{}: line {}: not a journal entry", path.display(), k + 1))?;
        let kind = v["kind"].as_str().unwrap_or("").to_string();
        let Some(o) = v.as_object_mut() else { continue };
        o.remove("kind");
        if kind == "event" {
            if recent.len() == RECENT_EVENTS {
                recent.pop_front();
            }
            recent.push_back(v);
        } else if kind == "status" {
            let t = v["t"].as_f64().with_context(|| format!("{}: line {}: status without t", path.display(), k + 1))?;
            if !recent.is_empty() {
                v["events"] = serde_json::Value::Array(recent.iter().cloned().collect());
            }
            out.push((t, v));
        }
    }
    Ok(out)
}

/// Runs the replay.
pub fn run(args: ReplayArgs) -> Result<()> {
    if !(args.speed.is_finite() && args.speed > 0.0) {
        bail!("--speed {}: must be finite and > 0", args.speed);
    }
    let frames = snapshots(&args.log)?;
    if frames.is_empty() {
        bail!("{}: no status snapshots (journals from serve with an API or --journal carry them)", args.log.display());
    }
    println!(
        "replaying {} status snapshots ({:.1} s) from {}",
        frames.len(),
        frames.last().unwrap().0 - frames[0].0,
        args.log.display()
    );
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
    rt.block_on(async move {
        let end = frames.last().unwrap().0;
        let first = frames[0].1.clone();
        let replay = Arc::new(Replay::new(frames, args.speed, Instant::now()));
        let (tx, rx) = tokio::sync::watch::channel(Published::replayed(first));
        let (listener, bound) = skyhose::api::bind(args.api).await.with_context(|| format!("--api {}", args.api))?;
        println!("API on http://{bound}/api/v1/status");
        println!("dashboard on http://{bound}/");
        let config = serde_json::json!({"replay": args.log, "speed": args.speed});
        let state = ApiState {
            status: rx,
            commands: None,
            token: Arc::from(""),
            config: Arc::new(config),
            replay: Some(replay.clone()),
            // A replay has no token: its reads are open (bind it to loopback).
            limits: Default::default(),
            readers: Default::default(),
            rehearsals: None,
        };
        let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
        let api = tokio::spawn(skyhose::api::run(listener, state, async {
            let _ = stop_rx.await;
        }));
        // Publishes the snapshot under the cursor (the slider may move it any time); after
        // the end has been reached, lingers as asked.
        let play = async {
            let mut shown = usize::MAX;
            let mut ended: Option<Instant> = None;
            let mut tick = tokio::time::interval(PUBLISH_PERIOD);
            loop {
                tick.tick().await;
                let now = Instant::now();
                let t = replay.position(now);
                let k = replay.index_at(t);
                if k != shown {
                    shown = k;
                    tx.send_replace(Published::replayed(replay.frame(k).clone()));
                }
                if t >= end && ended.is_none() {
                    println!("replay ended at t = {end:.2} s");
                    ended = Some(now);
                }
                if let (Some(at), Some(s)) = (ended, args.linger) {
                    if now.duration_since(at).as_secs_f64() >= s.max(0.0) {
                        break;
                    }
                }
            }
        };
        tokio::select! {
            _ = play => {}
            _ = tokio::signal::ctrl_c() => {}
        }
        let _ = stop_tx.send(());
        let _ = api.await;
        anyhow::Ok(())
    })
}
