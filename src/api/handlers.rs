//! The handlers: reads from the published status; commands and missions through the
//! control task.

use axum::Json;
use axum::body::Bytes;
use axum::extract::rejection::BytesRejection;
use axum::extract::{Path, State};
use axum::http::HeaderMap;
use serde::Serialize;
use serde_json::Value;

use super::{ApiError, ApiState, COMMAND_TIMEOUT, Published};
use crate::mission::Mission;
use crate::service::flight::{CommandError, TeamCommand};
use crate::service::serve::ApiRequest;
use crate::service::status::{EstimateStatus, Status, TrackingStatus, VehicleStatus};

/// The service is up.
#[derive(Serialize, utoipa::ToSchema)]
pub struct HealthDoc {
    /// Always true.
    pub ok: bool,
    /// The service's version.
    pub version: &'static str,
}

/// A take-off's parameters.
#[derive(serde::Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct TakeoffBody {
    /// The vehicles' height above the ground \[m\].
    pub height: f64,
}

type Answer = Result<Json<Value>, ApiError>;

fn read_only() -> ApiError {
    ApiError::new(503, "unavailable", "read-only: this service replays a log")
}

fn unauthorized(message: &str) -> ApiError {
    ApiError::new(401, "unauthorized", message)
}

fn authorize(headers: &HeaderMap, s: &ApiState) -> Result<(), ApiError> {
    if s.commands.is_none() {
        return Err(read_only());
    }
    if headers.get(axum::http::header::AUTHORIZATION).is_none() {
        return Err(unauthorized("commands need the header Authorization: Bearer <token> (printed at start)"));
    }
    if super::token_matches(headers, None, &s.token) {
        Ok(())
    } else {
        Err(unauthorized("the bearer token is not the service's"))
    }
}

fn body<T: serde::de::DeserializeOwned>(bytes: Result<Bytes, BytesRejection>) -> Result<T, ApiError> {
    let bytes = bytes.map_err(|r| {
        let status = r.status().as_u16();
        let code = if status == 413 { "payload_too_large" } else { "bad_request" };
        ApiError::new(status, code, format!("body: {}", r.body_text()))
    })?;
    serde_json::from_slice(&bytes)
        .map_err(|e| ApiError::new(400, "bad_request", format!("body is not the JSON expected: {e}")))
}

/// The mission in an authorised request's body.
fn authorized_mission(
    headers: &HeaderMap,
    s: &ApiState,
    bytes: Result<Bytes, BytesRejection>,
) -> Result<Mission, ApiError> {
    authorize(headers, s)?;
    body(bytes)
}

fn command_error(e: CommandError) -> ApiError {
    match &e {
        CommandError::Invalid(m) => {
            ApiError { details: serde_json::to_value(m).ok(), ..ApiError::new(422, "mission_invalid", e.to_string()) }
        }
        CommandError::NotFound(_) => ApiError::new(404, "not_found", e.to_string()),
        CommandError::Conflict(_) => ApiError::new(409, "conflict", e.to_string()),
        CommandError::Parameter { .. } => ApiError::new(422, "invalid_parameter", e.to_string()),
    }
}

async fn send(s: &ApiState, command: TeamCommand) -> Answer {
    let Some(tx) = &s.commands else {
        return Err(read_only());
    };
    let (req, answer) = ApiRequest::new(command);
    let planning = req.planning.clone();
    tx.try_send(req)
        .map_err(|_| ApiError::new(503, "unavailable", "the control task is busy or stopping; retry").retry_after(1))?;
    match tokio::time::timeout(std::time::Duration::from_secs_f64(COMMAND_TIMEOUT), answer).await {
        Ok(Ok(Ok(v))) => Ok(Json(v)),
        Ok(Ok(Err(e))) => Err(command_error(e)),
        _ if planning.load(std::sync::atomic::Ordering::Acquire) => Err(ApiError::new(
            503,
            "busy",
            format!("the mission is still being planned after {COMMAND_TIMEOUT} s; retry"),
        )
        .retry_after(1)),
        _ => Err(ApiError::new(503, "unavailable", "no answer from the control task (vehicles not connected yet?)")),
    }
}

fn id_of(raw: &str) -> Result<u32, ApiError> {
    raw.parse()
        .map_err(|_| ApiError::new(400, "bad_request", format!("mission id = {raw:?}: must be a positive integer")))
}

/// Liveness.
#[utoipa::path(get, path = "/api/v1/health", responses((status = 200, body = HealthDoc)))]
pub async fn health() -> Json<HealthDoc> {
    Json(HealthDoc { ok: true, version: env!("CARGO_PKG_VERSION") })
}

/// One part of the status document, 404 while it is null.
fn part(s: &ApiState, key: &str, missing: &str) -> Answer {
    Published::latest(&s.status).part(key).map(Json).ok_or_else(|| ApiError::new(404, "not_found", missing))
}

/// The whole status: fleet, estimate, team mode, mission, tracking.
#[utoipa::path(get, path = "/api/v1/status", responses((status = 200, body = Status)))]
pub async fn status(State(s): State<ApiState>) -> impl axum::response::IntoResponse {
    ([(axum::http::header::CONTENT_TYPE, "application/json")], Published::latest(&s.status).text())
}

/// Every vehicle's link, mode and estimated pose.
#[utoipa::path(get, path = "/api/v1/vehicles", responses((status = 200, body = Vec<VehicleStatus>)))]
pub async fn vehicles(State(s): State<ApiState>) -> Answer {
    part(&s, "vehicles", "no vehicles")
}

/// The hose-state estimate.
#[utoipa::path(get, path = "/api/v1/estimate", responses((status = 200, body = EstimateStatus), (status = 404, body = ApiError)))]
pub async fn estimate(State(s): State<ApiState>) -> Answer {
    part(&s, "estimate", "no estimate yet: no vehicle connected")
}

/// The desired hose points now.
#[utoipa::path(get, path = "/api/v1/desired", responses((status = 200, body = Vec<[f64; 3]>), (status = 404, body = ApiError)))]
pub async fn desired(State(s): State<ApiState>) -> Answer {
    part(&s, "desired", "no desired state yet")
}

/// Tracking errors ‖x_0 − x_0d‖, Ψ_q, Ψ_R.
#[utoipa::path(get, path = "/api/v1/tracking", responses((status = 200, body = TrackingStatus), (status = 404, body = ApiError)))]
pub async fn tracking(State(s): State<ApiState>) -> Answer {
    part(&s, "tracking", "no tracking errors yet")
}

/// The running configuration.
#[utoipa::path(get, path = "/api/v1/config", responses((status = 200, description = "the service's configuration", body = Object)))]
pub async fn config(State(s): State<ApiState>) -> Json<Value> {
    Json((*s.config).clone())
}

/// Every stored mission.
#[utoipa::path(get, path = "/api/v1/missions", responses((status = 200, body = Vec<crate::service::flight::MissionRecord>)))]
pub async fn list_missions(State(s): State<ApiState>) -> Answer {
    match Published::latest(&s.status).missions() {
        Some(m) => Ok(Json(serde_json::to_value(m).unwrap_or(Value::Null))),
        None => send(&s, TeamCommand::List).await,
    }
}

/// One stored mission.
#[utoipa::path(get, path = "/api/v1/missions/{id}", params(("id" = u32, Path, description = "mission id")), responses((status = 200, body = crate::service::flight::MissionRecord), (status = 400, description = "the id is not a positive integer", body = ApiError), (status = 404, body = ApiError), (status = 503, description = "the control task did not answer, or a replay (read-only)", body = ApiError)))]
pub async fn get_mission(State(s): State<ApiState>, Path(id): Path<String>) -> Answer {
    let id = id_of(&id)?;
    match Published::latest(&s.status).missions() {
        Some(m) => match m.iter().find(|r| r.id == id) {
            Some(r) => Ok(Json(serde_json::to_value(r).unwrap_or(Value::Null))),
            None => Err(command_error(CommandError::NotFound(id))),
        },
        None => send(&s, TeamCommand::Get(id)).await,
    }
}

/// Validates a mission from where the team is, without storing it.
#[utoipa::path(post, path = "/api/v1/missions/validate", request_body = Mission, security(("bearer" = [])), responses((status = 200, description = "{valid: true, assessment}"), (status = 400, body = ApiError), (status = 401, body = ApiError), (status = 413, body = ApiError), (status = 422, description = "invalid: the step, field, value and reason", body = ApiError), (status = 503, description = "the control task did not answer, or a replay (read-only)", body = ApiError)))]
pub async fn validate_mission(
    State(s): State<ApiState>,
    headers: HeaderMap,
    bytes: Result<Bytes, BytesRejection>,
) -> Answer {
    send(&s, TeamCommand::Validate(authorized_mission(&headers, &s, bytes)?)).await
}

/// Validates and stores a mission.
#[utoipa::path(post, path = "/api/v1/missions", request_body = Mission, security(("bearer" = [])), responses((status = 200, body = crate::service::flight::MissionRecord), (status = 400, body = ApiError), (status = 401, body = ApiError), (status = 413, body = ApiError), (status = 422, body = ApiError), (status = 503, description = "the control task did not answer, or a replay (read-only)", body = ApiError)))]
pub async fn create_mission(
    State(s): State<ApiState>,
    headers: HeaderMap,
    bytes: Result<Bytes, BytesRejection>,
) -> Answer {
    send(&s, TeamCommand::Create(authorized_mission(&headers, &s, bytes)?)).await
}

/// Starts, pauses, resumes or aborts a mission, or rehearses it (`rehearse`: body
/// `{"seeds": N}`, optional; answers the rehearsal started, see `GET /api/v1/rehearsals/{id}`).
#[utoipa::path(post, path = "/api/v1/missions/{id}/{action}", params(("id" = u32, Path, description = "mission id"), ("action" = String, Path, description = "start, pause, resume, abort or rehearse")), request_body(content = Option<super::rehearsals::RehearseBody>, description = "rehearse only"), security(("bearer" = [])), responses((status = 200, description = "start, pause, resume, abort: the mission's record (a MissionRecord); rehearse: the rehearsal started (a RehearsalJob)"), (status = 400, description = "the id is not a positive integer, or a bad body", body = ApiError), (status = 401, body = ApiError), (status = 404, description = "no such mission or action", body = ApiError), (status = 409, description = "not possible now (a start refused for want of a go rehearsal, a rehearsal already running)", body = ApiError), (status = 413, body = ApiError), (status = 422, body = ApiError), (status = 503, description = "the control task did not answer, or a replay (read-only)", body = ApiError)))]
pub async fn mission_action(
    State(s): State<ApiState>,
    headers: HeaderMap,
    Path((id, action)): Path<(String, String)>,
    bytes: Result<Bytes, BytesRejection>,
) -> Answer {
    authorize(&headers, &s)?;
    let id = id_of(&id)?;
    let c = match action.as_str() {
        "start" => {
            if let Some(refused) = s.rehearsals.as_ref().and_then(|r| r.refusal(id)) {
                return Err(refused);
            }
            TeamCommand::Start(id)
        }
        "pause" => TeamCommand::Pause(id),
        "resume" => TeamCommand::Resume(id),
        "abort" => TeamCommand::Abort(id),
        "rehearse" => return rehearse(&s, id, bytes).await,
        other => {
            return Err(ApiError::new(
                404,
                "not_found",
                format!("mission action = {other:?}: one of start, pause, resume, abort, rehearse"),
            ));
        }
    };
    send(&s, c).await
}

async fn rehearse(s: &ApiState, id: u32, bytes: Result<Bytes, BytesRejection>) -> Answer {
    let r = s.rehearsals.as_ref().ok_or_else(no_rehearsals)?;
    let seeds = match &bytes {
        Ok(b) if b.iter().all(u8::is_ascii_whitespace) => None,
        _ => body::<super::rehearsals::RehearseBody>(bytes)?.seeds,
    };
    let Json(record) = send(s, TeamCommand::Get(id)).await?;
    let mission: Mission = serde_json::from_value(record["mission"].clone())
        .map_err(|e| ApiError::new(500, "internal", format!("mission {id}'s stored mission did not read back: {e}")))?;
    let job = r.start(id, mission, seeds)?;
    Ok(Json(serde_json::to_value(job).unwrap_or_default()))
}

fn no_rehearsals() -> ApiError {
    ApiError::new(404, "not_found", "rehearsals are not available here (a replay, or no team configuration)")
}

/// Every rehearsal kept (the latest 16), with their reports.
#[utoipa::path(get, path = "/api/v1/rehearsals", responses((status = 200, body = [super::rehearsals::RehearsalJob]), (status = 404, body = ApiError)))]
pub async fn list_rehearsals(State(s): State<ApiState>) -> Answer {
    let r = s.rehearsals.as_ref().ok_or_else(no_rehearsals)?;
    Ok(Json(serde_json::to_value(r.list()).unwrap_or_default()))
}

/// One rehearsal: its progress, and its report once done.
#[utoipa::path(get, path = "/api/v1/rehearsals/{id}", params(("id" = u32, Path, description = "rehearsal id")), responses((status = 200, body = super::rehearsals::RehearsalJob), (status = 400, body = ApiError), (status = 404, body = ApiError)))]
pub async fn get_rehearsal(State(s): State<ApiState>, Path(id): Path<String>) -> Answer {
    let r = s.rehearsals.as_ref().ok_or_else(no_rehearsals)?;
    let id: u32 = id
        .parse()
        .map_err(|_| ApiError::new(400, "bad_request", format!("rehearsal id = {id:?}: must be a positive integer")))?;
    r.get(id)
        .map(|j| Json(serde_json::to_value(j).unwrap_or_default()))
        .ok_or_else(|| ApiError::new(404, "not_found", format!("no rehearsal {id}")))
}

/// A team command: arm, takeoff (body {"height": m}), land, hold, estop.
#[utoipa::path(post, path = "/api/v1/commands/{command}", params(("command" = String, Path, description = "arm, takeoff, land, hold or estop")), request_body(content = Option<TakeoffBody>, description = "takeoff only"), security(("bearer" = [])), responses((status = 200, description = "{accepted: true}"), (status = 400, body = ApiError), (status = 401, body = ApiError), (status = 404, description = "no such command", body = ApiError), (status = 409, body = ApiError), (status = 413, body = ApiError), (status = 422, description = "a take-off that cannot be flown from here", body = ApiError), (status = 503, description = "the control task did not answer, or a replay (read-only)", body = ApiError)))]
pub async fn team_command(
    State(s): State<ApiState>,
    headers: HeaderMap,
    Path(command): Path<String>,
    bytes: Result<Bytes, BytesRejection>,
) -> Answer {
    authorize(&headers, &s)?;
    let c = match command.as_str() {
        "arm" => TeamCommand::Arm,
        "takeoff" => TeamCommand::Takeoff { height: body::<TakeoffBody>(bytes)?.height },
        "land" => TeamCommand::Land,
        "hold" => TeamCommand::Hold,
        "estop" => TeamCommand::Estop,
        other => {
            return Err(ApiError::new(
                404,
                "not_found",
                format!("command = {other:?}: one of arm, takeoff, land, hold, estop"),
            ));
        }
    };
    send(&s, c).await
}

fn not_a_replay() -> ApiError {
    ApiError::new(404, "not_found", "not a replay: this service is live (replay endpoints serve `skyhose replay`)")
}

/// Where a replay is (404 on a live service).
#[utoipa::path(get, path = "/api/v1/replay", responses((status = 200, body = super::replay::ReplayInfo), (status = 404, body = ApiError)))]
pub async fn replay_info(State(s): State<ApiState>) -> Result<Json<super::replay::ReplayInfo>, ApiError> {
    let r = s.replay.as_ref().ok_or_else(not_a_replay)?;
    Ok(Json(r.info(std::time::Instant::now())))
}

/// Moves a replay to a recorded time (the dashboard's time slider).
#[utoipa::path(post, path = "/api/v1/replay/seek", request_body = super::replay::Seek, responses((status = 200, body = super::replay::ReplayInfo), (status = 400, body = ApiError), (status = 404, body = ApiError)))]
pub async fn replay_seek(
    State(s): State<ApiState>,
    bytes: Result<Bytes, BytesRejection>,
) -> Result<Json<super::replay::ReplayInfo>, ApiError> {
    let r = s.replay.as_ref().ok_or_else(not_a_replay)?;
    let seek: super::replay::Seek = body(bytes)?;
    let now = std::time::Instant::now();
    r.seek(seek.t, now).map_err(|e| ApiError::new(400, "invalid_parameter", format!("seek: {e}")))?;
    Ok(Json(r.info(now)))
}

/// Plays (`play`) or pauses (`pause`) a replay.
#[utoipa::path(post, path = "/api/v1/replay/{action}", params(("action" = String, Path, description = "play or pause")), responses((status = 200, body = super::replay::ReplayInfo), (status = 404, body = ApiError)))]
pub async fn replay_action(
    State(s): State<ApiState>,
    Path(action): Path<String>,
) -> Result<Json<super::replay::ReplayInfo>, ApiError> {
    let r = s.replay.as_ref().ok_or_else(not_a_replay)?;
    let playing = match action.as_str() {
        "play" => true,
        "pause" => false,
        other => return Err(ApiError::new(404, "not_found", format!("no replay action {other:?} (play, pause)"))),
    };
    let now = std::time::Instant::now();
    r.set_playing(playing, now);
    Ok(Json(r.info(now)))
}
