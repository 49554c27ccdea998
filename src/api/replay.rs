//! Playback of a recorded run (`skyhose replay`): the journal's status snapshots and a cursor
//! that plays, pauses and seeks (the dashboard's time slider). The cursor reads recorded
//! time off a wall-clock anchor the caller passes in, so it is tested without sleeping.

use std::sync::Mutex;
use std::time::Instant;

use serde::{Deserialize, Serialize};

/// Where a replay is: what `GET /api/v1/replay` answers.
#[derive(Debug, Clone, Serialize, PartialEq, utoipa::ToSchema)]
pub struct ReplayInfo {
    /// Recorded time of the first snapshot \[s\].
    pub start: f64,
    /// Recorded time of the last snapshot \[s\].
    pub end: f64,
    /// Recorded time now \[s\].
    pub t: f64,
    /// Playback speed (1: as recorded).
    pub speed: f64,
    /// Playing (else paused).
    pub playing: bool,
    /// Snapshots recorded.
    pub snapshots: usize,
}

/// A seek request: `POST /api/v1/replay/seek`.
#[derive(Debug, Clone, Deserialize, utoipa::ToSchema)]
pub struct Seek {
    /// Recorded time to go to \[s\] (clamped to the recording).
    pub t: f64,
}

#[derive(Debug, Clone, Copy)]
struct Cursor {
    /// Recorded time at `anchor`.
    at: f64,
    anchor: Instant,
    speed: f64,
    playing: bool,
}

/// A recording and its playback cursor.
pub struct Replay {
    frames: Vec<(f64, serde_json::Value)>,
    cursor: Mutex<Cursor>,
}

impl Replay {
    /// Plays `frames` (recorded time, status document; time-ordered, not empty) from the
    /// first at `speed`, starting at wall time `now`.
    pub fn new(frames: Vec<(f64, serde_json::Value)>, speed: f64, now: Instant) -> Self {
        let at = frames.first().map_or(0.0, |f| f.0);
        Self { frames, cursor: Mutex::new(Cursor { at, anchor: now, speed, playing: true }) }
    }

    fn bounds(&self) -> (f64, f64) {
        (self.frames.first().map_or(0.0, |f| f.0), self.frames.last().map_or(0.0, |f| f.0))
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Cursor> {
        self.cursor.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    fn time(&self, c: &Cursor, now: Instant) -> f64 {
        let (start, end) = self.bounds();
        let played = if c.playing { now.saturating_duration_since(c.anchor).as_secs_f64() * c.speed } else { 0.0 };
        (c.at + played).clamp(start, end)
    }

    /// Recorded time at wall time `now`.
    pub fn position(&self, now: Instant) -> f64 {
        let c = *self.lock();
        self.time(&c, now)
    }

    /// Index of the snapshot shown at recorded time `t` (the last one at or before it).
    pub fn index_at(&self, t: f64) -> usize {
        self.frames.partition_point(|f| f.0 <= t).saturating_sub(1)
    }

    /// The snapshot shown at recorded time `t`.
    pub fn frame(&self, index: usize) -> &serde_json::Value {
        &self.frames[index.min(self.frames.len() - 1)].1
    }

    /// Goes to recorded time `t` (clamped), playing or paused as before. Non-finite `t` is
    /// refused.
    pub fn seek(&self, t: f64, now: Instant) -> Result<(), String> {
        if !t.is_finite() {
            return Err(format!("t = {t}: not a finite time"));
        }
        let (start, end) = self.bounds();
        let mut c = self.lock();
        c.at = t.clamp(start, end);
        c.anchor = now;
        Ok(())
    }

    /// Plays (from the start again if at the end) or pauses.
    pub fn set_playing(&self, playing: bool, now: Instant) {
        let mut c = self.lock();
        let t = self.time(&c, now);
        c.at = if playing && t >= self.bounds().1 { self.bounds().0 } else { t };
        c.anchor = now;
        c.playing = playing;
    }

    /// Where the replay is at wall time `now`.
    pub fn info(&self, now: Instant) -> ReplayInfo {
        let c = *self.lock();
        let (start, end) = self.bounds();
        ReplayInfo {
            start,
            end,
            t: self.time(&c, now),
            speed: c.speed,
            playing: c.playing,
            snapshots: self.frames.len(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    fn replay(now: Instant) -> Replay {
        let frames = (0..=100).map(|k| (10.0 + 0.05 * k as f64, serde_json::json!({ "k": k }))).collect();
        Replay::new(frames, 2.0, now)
    }

    #[test]
    fn plays_at_its_speed_pauses_seeks_and_stops_at_the_end() {
        let t0 = Instant::now();
        let r = replay(t0);
        let s = |secs: f64| t0 + Duration::from_secs_f64(secs);
        assert!((r.position(s(1.0)) - 12.0).abs() < 1e-9, "2× speed");
        assert_eq!(r.frame(r.index_at(r.position(s(1.0))))["k"], 40);
        assert_eq!(r.position(s(100.0)), 15.0, "clamped at the end");
        r.set_playing(false, s(1.0));
        assert!((r.position(s(50.0)) - 12.0).abs() < 1e-9, "paused");
        r.seek(11.0, s(50.0)).unwrap();
        assert_eq!(r.frame(r.index_at(r.position(s(60.0))))["k"], 20);
        assert!(r.seek(f64::NAN, s(60.0)).unwrap_err().contains("NaN"));
        r.seek(-5.0, s(60.0)).unwrap();
        assert_eq!(r.position(s(60.0)), 10.0, "clamped at the start");
        r.set_playing(true, s(60.0));
        assert!((r.position(s(61.0)) - 12.0).abs() < 1e-9);
        // Play at the end starts over.
        r.seek(15.0, s(61.0)).unwrap();
        r.set_playing(false, s(61.0));
        r.set_playing(true, s(61.0));
        assert_eq!(r.position(s(61.0)), 10.0);
        let i = r.info(s(61.0));
        assert_eq!((i.start, i.end, i.snapshots, i.playing), (10.0, 15.0, 101, true));
    }
}
