//! A progress bar that appears only for work that takes longer than a second, and only on a
//! terminal.

use std::io::IsTerminal;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};

/// Work shows a bar once it has taken this long.
const PROGRESS_AFTER: Duration = Duration::from_secs(1);
/// Resolution of the bar.
const TICKS: u64 = 1000;

/// A lazily shown progress bar over a fraction 0..1.
pub struct LazyProgress {
    started: Instant,
    label: &'static str,
    bar: Option<ProgressBar>,
}

impl LazyProgress {
    /// Starts the clock.
    pub fn new(label: &'static str) -> Self {
        Self { started: Instant::now(), label, bar: None }
    }

    /// Reports the fraction done.
    pub fn set(&mut self, fraction: f64) {
        if self.bar.is_none() && self.started.elapsed() > PROGRESS_AFTER && std::io::stderr().is_terminal() {
            let b = ProgressBar::new(TICKS);
            let style = ProgressStyle::with_template("{msg} {bar:40} {percent}% eta {eta}").expect("static template");
            b.set_style(style);
            b.set_message(self.label);
            self.bar = Some(b);
        }
        if let Some(b) = &self.bar {
            b.set_position((fraction.clamp(0.0, 1.0) * TICKS as f64) as u64);
        }
    }

    /// Seconds since the start.
    pub fn elapsed(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }
}

impl Drop for LazyProgress {
    fn drop(&mut self) {
        if let Some(b) = self.bar.take() {
            b.finish_and_clear();
        }
    }
}
