//! The REST API (axum) under `/api/v1`, an edge over the service: reads come from the
//! status the control task publishes (a watch channel), commands and missions go to the
//! control task through a bounded channel and wait for its answer. Commands and missions
//! need `Authorization: Bearer <token>`; reads are open. Bodies over [`BODY_LIMIT`] get 413;
//! every error is JSON `{code, message}` with a stable code. The OpenAPI document
//! (`/api/v1/openapi.json`) is generated from the handlers and types ([`openapi`]); the live
//! stream is Server-Sent Events at [`STREAM_RATE`] ([`stream`]).

pub mod guard;
mod handlers;
pub mod openapi;
pub mod rehearsals;
pub mod replay;
mod stream;
mod web;

use std::net::SocketAddr;
use std::sync::Arc;

use axum::extract::DefaultBodyLimit;
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use serde::Serialize;
use tokio::sync::{mpsc, watch};

pub use crate::service::published::Published;
pub use stream::STREAM_RATE;

use crate::service::serve::ApiRequest;

/// The largest request body accepted \[bytes\].
pub const BODY_LIMIT: usize = 64 * 1024;

/// How long a command waits for the control task's answer \[s\].
pub const COMMAND_TIMEOUT: f64 = 2.0;

/// An API error: HTTP status, stable code, message.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct ApiError {
    /// HTTP status.
    #[serde(skip)]
    pub status: u16,
    /// Stable machine-readable code (`not_found`, `unauthorized`, `bad_request`,
    /// `payload_too_large`, `mission_invalid`, `conflict`, `invalid_parameter`,
    /// `unavailable`, `busy`: a mission still being planned, retry).
    pub code: &'static str,
    /// What went wrong, for a person.
    pub message: String,
    /// Machine-readable details (an invalid mission: its step, field, value, reason).
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<Object>)]
    pub details: Option<serde_json::Value>,
    /// Seconds after which to retry (sent as the Retry-After header).
    #[serde(skip)]
    pub retry_after: Option<u32>,
}

impl ApiError {
    /// An error of HTTP `status` with `code`.
    pub fn new(status: u16, code: &'static str, message: impl Into<String>) -> Self {
        Self { status, code, message: message.into(), details: None, retry_after: None }
    }

    /// The same error, telling the client to retry after `seconds`.
    pub fn retry_after(self, seconds: u32) -> Self {
        Self { retry_after: Some(seconds), ..self }
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let status = StatusCode::from_u16(self.status).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR);
        let mut response = (status, Json(&self)).into_response();
        if let Some(s) = self.retry_after {
            response.headers_mut().insert(axum::http::header::RETRY_AFTER, s.into());
        }
        response
    }
}

/// What the handlers share.
#[derive(Clone)]
pub struct ApiState {
    /// The status published (by the control task, or a replay).
    pub status: watch::Receiver<Published>,
    /// Where commands go (None: read-only, as in a replay).
    pub commands: Option<mpsc::Sender<ApiRequest>>,
    /// The bearer token commands need.
    pub token: Arc<str>,
    /// The running configuration, as JSON.
    pub config: Arc<serde_json::Value>,
    /// The recording being replayed (`skyhose replay`; None when live).
    pub replay: Option<Arc<replay::Replay>>,
    /// The limits on readers: stream cap, stall, whether reads need the token.
    pub limits: guard::ReadLimits,
    /// What readers did (shared with the status).
    pub readers: Arc<guard::ReadCounters>,
    /// Rehearsals of the live team (None: a replay).
    pub rehearsals: Option<Arc<rehearsals::Rehearsals>>,
}

/// The token in `Authorization: Bearer` or (for EventSource, which sends no headers) the
/// `token` query parameter, compared in full whatever the first difference.
pub(crate) fn token_matches(headers: &axum::http::HeaderMap, query: Option<&str>, token: &str) -> bool {
    let from_header = headers
        .get(axum::http::header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "))
        .map(str::trim);
    let from_query = query.and_then(|q| q.split('&').find_map(|kv| kv.strip_prefix("token=")));
    let same =
        |g: &str| g.len() == token.len() && g.bytes().zip(token.bytes()).fold(0u8, |acc, (a, b)| acc | (a ^ b)) == 0;
    from_header.is_some_and(same) || from_query.is_some_and(same)
}

/// Reads need the token when so configured (the API listening beyond loopback); the
/// liveness check, the OpenAPI document and the dashboard's files do not.
async fn read_gate(
    axum::extract::State(s): axum::extract::State<ApiState>,
    req: axum::extract::Request,
    next: axum::middleware::Next,
) -> Response {
    let path = req.uri().path();
    let open = !path.starts_with("/api/v1/") || path == "/api/v1/health" || path == "/api/v1/openapi.json";
    let gated = s.limits.reads_need_token && req.method() == axum::http::Method::GET && !open;
    if gated && !token_matches(req.headers(), req.uri().query(), &s.token) {
        {
            s.readers.unauthorized_reads.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            return ApiError::new(
                401,
                "unauthorized",
                "reads need the token here (the API listens beyond loopback): Authorization: Bearer <token>, or ?token= for the stream",
            )
            .into_response();
        }
    }
    next.run(req).await
}

/// The API's router.
pub fn router(state: ApiState) -> Router {
    use handlers::*;
    Router::new()
        .route("/api/v1/health", get(health))
        .route("/api/v1/status", get(status))
        .route("/api/v1/vehicles", get(vehicles))
        .route("/api/v1/estimate", get(estimate))
        .route("/api/v1/desired", get(desired))
        .route("/api/v1/tracking", get(tracking))
        .route("/api/v1/config", get(config))
        .route("/api/v1/stream", get(stream::stream))
        .route("/api/v1/openapi.json", get(|| async { Json(openapi::document()) }))
        .route("/api/v1/missions", get(list_missions).post(create_mission))
        .route("/api/v1/missions/validate", post(validate_mission))
        .route("/api/v1/missions/{id}", get(get_mission))
        .route("/api/v1/missions/{id}/{action}", post(mission_action))
        .route("/api/v1/rehearsals", get(list_rehearsals))
        .route("/api/v1/rehearsals/{id}", get(get_rehearsal))
        .route("/api/v1/commands/{command}", post(team_command))
        .route("/api/v1/replay", get(replay_info))
        .route("/api/v1/replay/seek", post(replay_seek))
        .route("/api/v1/replay/{action}", post(replay_action))
        .fallback(web::asset)
        .layer(DefaultBodyLimit::max(BODY_LIMIT))
        .layer(axum::middleware::from_fn_with_state(state.clone(), read_gate))
        .with_state(state)
}

/// Binds `listen` (say 127.0.0.1:8080; port 0 picks one) and returns the listener and the
/// address it got.
pub async fn bind(listen: SocketAddr) -> std::io::Result<(tokio::net::TcpListener, SocketAddr)> {
    let l = tokio::net::TcpListener::bind(listen).await?;
    let a = l.local_addr()?;
    Ok((l, a))
}

/// Serves the API on `listener` until `shutdown`.
pub async fn run(
    listener: tokio::net::TcpListener,
    state: ApiState,
    shutdown: impl std::future::Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    let guarded =
        guard::GuardedListener { inner: listener, stall: state.limits.stall, counters: state.readers.clone() };
    axum::serve(guarded, router(state)).with_graceful_shutdown(shutdown).await
}

/// A fresh random token (128 bits from the process's hash keys and the clock).
pub fn generate_token() -> String {
    use std::hash::{BuildHasher, Hasher};
    let mut words = [0u64; 2];
    for (k, w) in words.iter_mut().enumerate() {
        let mut h = std::collections::hash_map::RandomState::new().build_hasher();
        h.write_u128(std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos()));
        h.write_usize(k);
        *w = h.finish();
    }
    format!("{:016x}{:016x}", words[0], words[1])
}
