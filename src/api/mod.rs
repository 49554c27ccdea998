//! The REST API (axum) under `/api/v1`: an edge over the service's published status. So far
//! read-only: `GET /api/v1/health`, `GET /api/v1/status`; errors are JSON with a stable
//! `code` and a human `message`. Missions, commands, the OpenAPI document and the live
//! stream come with the rest of the service issue.

use std::net::SocketAddr;

use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::{Json, Router};
use serde::Serialize;
use tokio::sync::watch;

use crate::service::status::Status;

/// An API error: HTTP status, stable code, message.
#[derive(Debug, Clone, Serialize)]
pub struct ApiError {
    /// HTTP status.
    #[serde(skip)]
    pub status: u16,
    /// Stable machine-readable code.
    pub code: &'static str,
    /// What went wrong, for a person.
    pub message: String,
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let status = StatusCode::from_u16(self.status).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR);
        (status, Json(self)).into_response()
    }
}

#[derive(Serialize)]
struct HealthDoc {
    ok: bool,
    version: &'static str,
}

/// The API's router over the status channel.
pub fn router(status: watch::Receiver<Status>) -> Router {
    Router::new()
        .route("/api/v1/health", get(|| async { Json(HealthDoc { ok: true, version: env!("CARGO_PKG_VERSION") }) }))
        .route(
            "/api/v1/status",
            get(move || {
                let status = status.clone();
                async move { Json(status.borrow().clone()) }
            }),
        )
        .fallback(|uri: axum::http::Uri| async move {
            ApiError { status: 404, code: "not_found", message: format!("no such endpoint: {uri}") }
        })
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
    status: watch::Receiver<Status>,
    shutdown: impl std::future::Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    axum::serve(listener, router(status)).with_graceful_shutdown(shutdown).await
}
