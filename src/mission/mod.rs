//! Missions (pure): what a user writes ([`spec`]), compiled to one flat trajectory in mission
//! time ([`plan`]), checked against the safety limits before it starts ([`validate`]).

pub mod plan;
pub mod request;
pub mod spec;
pub mod validate;

pub use plan::{MAX_STEPS, MissionError, Plan, Segment, compile};
pub use request::{PlanRequest, Planned};
pub use spec::{Formation, Mission, Sine, Step, TrackTrajectory};
pub use validate::{Assessment, MAX_SAMPLES, formation_x0, sample_times, validate};
