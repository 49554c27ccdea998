//! The status document the API serves, shared between the control task that publishes it
//! (at its rate, 100 Hz by default) and every reader (requests, live streams).
//!
//! A reader holds the watch channel's lock only to copy a pointer ([`Published::latest`]);
//! the document is turned into JSON text once per published version, by its first reader,
//! and that text is shared by every other reader of the same version. So the control task
//! never waits on readers, and a thousand requests a second cost the serialisations of at
//! most the hundred versions published in that second.

use std::sync::{Arc, OnceLock};

use axum::body::Bytes;
use serde_json::Value;
use tokio::sync::watch;

use super::flight::MissionRecord;
use super::status::Status;

/// One published version of the status: the control task's, live, or a recorded one replayed.
#[derive(Debug, Clone)]
pub struct Published(Arc<Document>);

#[derive(Debug)]
struct Document {
    source: Source,
    text: OnceLock<Bytes>,
    /// The mission store as of this version (live only; shared between versions until it
    /// changes).
    missions: Option<Arc<Vec<MissionRecord>>>,
}

#[derive(Debug)]
enum Source {
    Live(Box<Status>),
    Replayed(Value),
}

impl Default for Published {
    fn default() -> Self {
        Self::live(Status::default())
    }
}

impl Published {
    fn of(source: Source, missions: Option<Arc<Vec<MissionRecord>>>) -> Self {
        Self(Arc::new(Document { source, text: OnceLock::new(), missions }))
    }

    /// From the running service.
    pub fn live(status: Status) -> Self {
        Self::of(Source::Live(Box::new(status)), None)
    }

    /// From the running service, with its mission store: `GET /missions` and
    /// `/missions/{id}` are then read here, not asked of the control task.
    pub fn live_with(status: Status, missions: Arc<Vec<MissionRecord>>) -> Self {
        Self::of(Source::Live(Box::new(status)), Some(missions))
    }

    /// From a journal (`skyhose replay`), as recorded.
    pub fn replayed(doc: Value) -> Self {
        Self::of(Source::Replayed(doc), None)
    }

    /// The mission store published with this version (None: ask the control task).
    pub fn missions(&self) -> Option<&[MissionRecord]> {
        self.0.missions.as_deref().map(Vec::as_slice)
    }

    /// The version now in `rx`, the channel's lock held only for a pointer copy.
    pub fn latest(rx: &watch::Receiver<Published>) -> Self {
        rx.borrow().clone()
    }

    /// The document as JSON text, made once per version.
    pub fn text(&self) -> Bytes {
        self.0
            .text
            .get_or_init(|| {
                let text = match &self.0.source {
                    Source::Live(s) => serde_json::to_vec(s.as_ref()).unwrap_or_else(|_| b"null".to_vec()),
                    Source::Replayed(v) => serde_json::to_vec(v).unwrap_or_else(|_| b"null".to_vec()),
                };
                Bytes::from(text)
            })
            .clone()
    }

    /// One top-level member of the document (`vehicles`, `estimate`, `desired`,
    /// `tracking`), serialised on its own; None when absent or null.
    pub fn part(&self, key: &str) -> Option<Value> {
        let v = match &self.0.source {
            Source::Live(s) => match key {
                "vehicles" => serde_json::to_value(&s.vehicles).ok(),
                "estimate" => serde_json::to_value(&s.estimate).ok(),
                "desired" => serde_json::to_value(&s.desired).ok(),
                "tracking" => serde_json::to_value(&s.tracking).ok(),
                _ => serde_json::to_value(s.as_ref()).ok().and_then(|mut d| d.get_mut(key).map(Value::take)),
            },
            Source::Replayed(d) => d.get(key).cloned(),
        };
        v.filter(|v| !v.is_null())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_text_the_parts_and_the_value_agree() {
        let st = Status { t: 1.25, desired: Some(vec![[1.0, 2.0, 3.0]]), ..Default::default() };
        let value = serde_json::to_value(&st).unwrap();
        let p = Published::live(st);
        let whole: Value = serde_json::from_slice(&p.text()).unwrap();
        assert_eq!(whole, value);
        assert_eq!(p.part("desired"), Some(whole["desired"].clone()));
        assert_eq!(p.part("vehicles"), Some(whole["vehicles"].clone()));
        assert_eq!(p.part("tracking"), None, "null is absent");
        assert_eq!(p.part("t"), Some(whole["t"].clone()));
        // The text is made once: a second reader gets the same buffer.
        assert_eq!(p.text().as_ptr(), p.clone().text().as_ptr());
        let r = Published::replayed(whole.clone());
        assert_eq!(r.part("desired"), p.part("desired"));
        assert_eq!(serde_json::from_slice::<Value>(&r.text()).unwrap(), whole);
    }
}
