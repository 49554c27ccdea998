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
#[utoipa::path(get, path = "/api/v1/stream", responses((status = 200, description = "text/event-stream: `status` events carrying the status document", content_type = "text/event-stream")))]
pub async fn stream(State(s): State<ApiState>) -> Sse<impl Stream<Item = Result<Event, Infallible>>> {
    let mut interval = tokio::time::interval(Duration::from_secs_f64(1.0 / STREAM_RATE));
    interval.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let rx = s.status;
    let events = futures_util::stream::unfold((interval, rx), |(mut interval, rx)| async move {
        interval.tick().await;
        let text = super::Published::latest(&rx).text();
        let doc = String::from_utf8_lossy(&text).into_owned();
        Some((Ok(Event::default().event("status").data(doc)), (interval, rx)))
    });
    Sse::new(events).keep_alive(KeepAlive::default())
}
