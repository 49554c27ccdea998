//! `skyhose replay LOG`: serves a recorded run's journal to the API (and so the dashboard)
//! as if live: its status snapshots published at their recorded pace (times `--speed`);
//! commands answer 503 (nothing is flown).

use std::io::BufRead;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use skyhose::api::{ApiState, Published};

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

/// The status snapshots of a journal: (recorded time, document). Lines that are not JSON
/// are refused, naming the line.
pub fn snapshots(path: &std::path::Path) -> Result<Vec<(f64, serde_json::Value)>> {
    let file = std::fs::File::open(path).with_context(|| format!("replay {}", path.display()))?;
    let mut out = Vec::new();
    for (k, line) in std::io::BufReader::new(file).lines().enumerate() {
        let line = line.with_context(|| format!("{}: line {}", path.display(), k + 1))?;
        if line.trim().is_empty() {
            continue;
        }
        let mut v: serde_json::Value = serde_json::from_str(&line)
            .with_context(|| format!("{}: line {}: not a journal entry", path.display(), k + 1))?;
        if v["kind"] == "status" {
            let t = v["t"].as_f64().with_context(|| format!("{}: line {}: status without t", path.display(), k + 1))?;
            if let Some(o) = v.as_object_mut() {
                o.remove("kind");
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
        let (tx, rx) = tokio::sync::watch::channel(Published::Replayed(frames[0].1.clone()));
        let (listener, bound) = skyhose::api::bind(args.api).await.with_context(|| format!("--api {}", args.api))?;
        println!("API on http://{bound}/api/v1/status");
        let config = serde_json::json!({"replay": args.log, "speed": args.speed});
        let state = ApiState { status: rx, commands: None, token: Arc::from(""), config: Arc::new(config) };
        let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
        let api = tokio::spawn(skyhose::api::run(listener, state, async {
            let _ = stop_rx.await;
        }));
        let play = async {
            let start = tokio::time::Instant::now();
            let t0 = frames[0].0;
            for (t, doc) in &frames {
                tokio::time::sleep_until(start + Duration::from_secs_f64(((t - t0) / args.speed).max(0.0))).await;
                tx.send_replace(Published::Replayed(doc.clone()));
            }
            println!("replay ended at t = {:.2} s", frames.last().unwrap().0);
            match args.linger {
                Some(s) => tokio::time::sleep(Duration::from_secs_f64(s.max(0.0))).await,
                None => std::future::pending::<()>().await,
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
