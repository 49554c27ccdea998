//! The live stream: `GET /api/v1/stream`, Server-Sent Events, one `status` event (the
//! status document) every 1/[`STREAM_RATE`] s.

use std::convert::Infallible;
use std::time::Duration;

use axum::extract::State;
use axum::response::sse::{Event, KeepAlive, Sse};
use futures_util::stream::Stream;

use super::ApiState;

/// Status events per second.
pub const STREAM_RATE: f64 = 25.0;

/// The stream of status documents.
///
/// At most `[api] max_streams` clients at once: beyond, 503 with Retry-After. A client that
/// stops reading is closed after `[api] stall_seconds` (its place is then free again).
#[utoipa::path(get, path = "/api/v1/stream", responses((status = 200, description = "text/event-stream: `status` events carrying the status document", content_type = "text/event-stream"), (status = 401, description = "reads need the token here", body = super::ApiError), (status = 503, description = "the stream-client cap is reached; retry after Retry-After", body = super::ApiError)))]
pub async fn stream(
    State(s): State<ApiState>,
) -> Result<Sse<impl Stream<Item = Result<Event, Infallible>>>, super::ApiError> {
    let Some(slot) = super::guard::StreamSlot::take(&s.readers, s.limits.max_streams) else {
        let why = format!("{} live-stream clients already (the cap); retry", s.limits.max_streams);
        return Err(super::ApiError::new(503, "unavailable", why).retry_after(super::guard::STREAM_RETRY_AFTER));
    };
    let mut interval = tokio::time::interval(Duration::from_secs_f64(1.0 / STREAM_RATE));
    interval.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let rx = s.status;
    // The slot lives as long as the stream: dropped with it when the client goes.
    let events = futures_util::stream::unfold((interval, rx, slot), |(mut interval, rx, slot)| async move {
        interval.tick().await;
        let text = super::Published::latest(&rx).text();
        let doc = String::from_utf8_lossy(&text).into_owned();
        Some((Ok(Event::default().event("status").data(doc)), (interval, rx, slot)))
    });
    Ok(Sse::new(events).keep_alive(KeepAlive::default()))
}
