//! A mission to plan, with what planning it needs taken from the team at one instant, so that
//! compiling and validating (which samples the whole flat trajectory: tens of milliseconds
//! for a ten-minute mission) can run away from the control loop and be applied when done.

use nalgebra::Vector3;

use super::{Assessment, Mission, MissionError, Plan, compile, validate};
use crate::flatness::Equilibrium;
use crate::model::SystemParams;
use crate::safety::Limits;

/// Everything [`PlanRequest::plan`] reads.
#[derive(Debug, Clone)]
pub struct PlanRequest {
    /// The system.
    pub p: SystemParams,
    /// The formation flown.
    pub shape: Equilibrium,
    /// Where the plan starts (x_0), or why it cannot (no position heard yet).
    pub start: Result<Vector3<f64>, MissionError>,
    /// The mission.
    pub mission: Mission,
    /// The safety limits.
    pub limits: Limits,
    /// Per vehicle, its thrust ceiling \[N\].
    pub max_thrust: Vec<f64>,
    /// The lowest battery charge reported (fraction), if any.
    pub battery: Option<f64>,
}

/// A planned mission: its plan and its assessment, or the first reason it fails.
pub type Planned = Result<(Plan, Assessment), MissionError>;

impl PlanRequest {
    /// Compiles and validates.
    pub fn plan(&self) -> Planned {
        let start = self.start.clone()?;
        let plan = compile(&self.p, &self.shape, start, &self.mission)?;
        let a = validate(&self.p, &plan, &self.limits, &self.max_thrust, self.battery)?;
        Ok((plan, a))
    }
}
