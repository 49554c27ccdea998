//! The OpenAPI 3.1 document, generated from the handlers' annotations and the types' derives.

use utoipa::OpenApi;
use utoipa::openapi::security::{HttpAuthScheme, HttpBuilder, SecurityScheme};

use super::handlers;

#[derive(OpenApi)]
#[openapi(
    info(
        title = "skyhose",
        description = "Ground control for quadrotors carrying a flexible hose: fleet status, the hose estimate, missions and team commands. Model frame: ENU (x east, y north, z up), metres, seconds."
    ),
    paths(
        handlers::health,
        handlers::status,
        handlers::vehicles,
        handlers::estimate,
        handlers::desired,
        handlers::tracking,
        handlers::config,
        handlers::list_missions,
        handlers::get_mission,
        handlers::validate_mission,
        handlers::create_mission,
        handlers::mission_action,
        handlers::list_rehearsals,
        handlers::get_rehearsal,
        handlers::team_command,
        handlers::replay_info,
        handlers::replay_seek,
        handlers::replay_action,
        super::stream::stream
    ),
    components(schemas(
        super::ApiError,
        handlers::HealthDoc,
        handlers::TakeoffBody,
        crate::mission::Mission,
        crate::mission::Step,
        crate::mission::Formation,
        crate::mission::TrackTrajectory,
        crate::mission::Sine,
        crate::mission::Assessment,
        crate::service::flight::MissionRecord,
        crate::service::flight::MissionState,
        crate::service::flight::Breach,
        crate::service::flight::TeamMode,
        super::replay::ReplayInfo,
        super::replay::Seek,
        super::rehearsals::RehearsalJob,
        super::rehearsals::JobState,
        super::rehearsals::RehearseBody,
    ))
)]
struct Doc;

/// The document, with the bearer scheme commands use.
pub fn document() -> utoipa::openapi::OpenApi {
    let mut doc = Doc::openapi();
    doc.info.version = env!("CARGO_PKG_VERSION").into();
    let components = doc.components.get_or_insert_with(Default::default);
    components
        .add_security_scheme("bearer", SecurityScheme::Http(HttpBuilder::new().scheme(HttpAuthScheme::Bearer).build()));
    doc
}
