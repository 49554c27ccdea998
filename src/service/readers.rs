//! The limits on the API's readers and what they did, shared by the API (which enforces
//! them: `api::guard`) and the status (which reports them).

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

/// Seconds a refused stream client is told to wait.
pub const STREAM_RETRY_AFTER: u32 = 5;

pub use crate::config::service::{DEFAULT_MAX_STREAMS, DEFAULT_STALL, ReadLimits};

/// What readers did, for the status.
#[derive(Debug, Default)]
pub struct ReadCounters {
    /// Live streams open now.
    pub streams: AtomicU64,
    /// Streams refused (the cap was reached).
    pub streams_refused: AtomicU64,
    /// Connections closed because their peer stopped reading.
    pub stalled: AtomicU64,
    /// Reads refused for want of the token.
    pub unauthorized_reads: AtomicU64,
}

/// The readers' figures in the status document.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, utoipa::ToSchema)]
pub struct ReadersStatus {
    /// Live streams open now.
    pub streams: u64,
    /// The cap on them.
    pub max_streams: u64,
    /// Streams refused at the cap.
    pub streams_refused: u64,
    /// Connections closed because their peer stopped reading.
    pub stalled: u64,
    /// Reads refused for want of the token.
    pub unauthorized_reads: u64,
    /// Whether reads need the token.
    pub reads_need_token: bool,
}

impl ReadCounters {
    /// The figures now, under `limits`.
    pub fn status(&self, limits: &ReadLimits) -> ReadersStatus {
        ReadersStatus {
            streams: self.streams.load(Ordering::Relaxed),
            max_streams: limits.max_streams as u64,
            streams_refused: self.streams_refused.load(Ordering::Relaxed),
            stalled: self.stalled.load(Ordering::Relaxed),
            unauthorized_reads: self.unauthorized_reads.load(Ordering::Relaxed),
            reads_need_token: limits.reads_need_token,
        }
    }
}

/// One live stream's place under the cap; given back when dropped (the stream ended or
/// its connection closed).
pub struct StreamSlot(Arc<ReadCounters>);

impl StreamSlot {
    /// A place, if fewer than `max` streams are open.
    pub fn take(counters: &Arc<ReadCounters>, max: usize) -> Option<Self> {
        let taken = counters
            .streams
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |n| (n < max as u64).then_some(n + 1))
            .is_ok();
        if !taken {
            counters.streams_refused.fetch_add(1, Ordering::Relaxed);
        }
        taken.then(|| Self(counters.clone()))
    }
}

impl Drop for StreamSlot {
    fn drop(&mut self) {
        self.0.streams.fetch_sub(1, Ordering::AcqRel);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stream_cap_gives_places_back() {
        let c = Arc::new(ReadCounters::default());
        let a = StreamSlot::take(&c, 2).unwrap();
        let _b = StreamSlot::take(&c, 2).unwrap();
        assert!(StreamSlot::take(&c, 2).is_none());
        drop(a);
        assert!(StreamSlot::take(&c, 2).is_some());
        let s = c.status(&ReadLimits { max_streams: 2, ..Default::default() });
        assert_eq!((s.streams, s.streams_refused), (1, 1));
    }
}
