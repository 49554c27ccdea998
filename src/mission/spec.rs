//! A mission as a user writes it (JSON through the API, or TOML): a list of steps. Positions
//! are in the model frame (ENU, z up, metres; the vehicles' local origin), x_0 being the
//! hose's first point.

use serde::{Deserialize, Serialize};

/// A mission: a name and its steps, flown in order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Mission {
    /// A name for people (optional).
    #[serde(default)]
    pub name: Option<String>,
    /// The steps (at most 200: `mission::MAX_STEPS`).
    #[schema(max_items = 200)]
    pub steps: Vec<Step>,
}

/// Where the team is: the scenario's formation shape, placed by its x_0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Formation {
    /// x_0 in the model frame \[m\] (exclusive with `offset`).
    #[serde(default)]
    pub x0: Option<[f64; 3]>,
    /// x_0 relative to where the previous step ends \[m\] (exclusive with `x0`).
    #[serde(default)]
    pub offset: Option<[f64; 3]>,
}

/// One sine term a sin(2π f t + φ).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Sine {
    /// a \[m\].
    pub amplitude: f64,
    /// f \[Hz\].
    pub frequency: f64,
    /// φ \[rad\].
    #[serde(default)]
    pub phase: f64,
}

/// A flat trajectory of x_0 to track, offset so that it starts where the team is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum TrackTrajectory {
    /// The paper's x_0 = [a_x(1 − cos 2πf_1t), a_y sin 2πf_2t, a_z cos 2πf_3t] with
    /// a = (2, 2.5, 1.5) m, f = (1/4, 1/5, 1/7) Hz, amplitudes times `scale`, frequencies
    /// times `speed`.
    Paper {
        /// Amplitude factor (default 1).
        #[serde(default = "one")]
        scale: f64,
        /// Frequency factor (default 1).
        #[serde(default = "one")]
        speed: f64,
    },
    /// A user's x_0: per axis (x, y, z), a sum of sines.
    Sines {
        /// Terms of x, y and z (exactly three lists).
        #[schema(min_items = 3, max_items = 3)]
        axes: [Vec<Sine>; 3],
    },
}

fn one() -> f64 {
    1.0
}

/// One step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Step {
    /// From the ground (hose lying on it) to the formation hanging with the quadrotors at
    /// `height` above the ground: a vertical climb under the vehicles' own position hold
    /// until the hose hangs free, then OFFBOARD and the LQR. Only as the first step.
    Takeoff {
        /// The quadrotors' height above the ground \[m\].
        #[schema(exclusive_minimum = 0.0, maximum = 100.0)]
        height: f64,
    },
    /// Hold a formation (default: where the previous step ends; if given, it must be there).
    Hold {
        /// The formation held.
        #[serde(default)]
        formation: Option<Formation>,
        /// \[s\].
        #[schema(exclusive_minimum = 0.0, maximum = 3600.0)]
        duration: f64,
    },
    /// A flat transition of x_0 to a formation.
    Move {
        /// Where to.
        formation: Formation,
        /// \[s\].
        #[schema(exclusive_minimum = 0.0, maximum = 3600.0)]
        duration: f64,
    },
    /// Track a flat trajectory, offset to the current formation and faded in and out over
    /// `ramp` seconds (default: a quarter of the duration, at most 3 s).
    Track {
        /// What to track.
        trajectory: TrackTrajectory,
        /// \[s\].
        #[schema(exclusive_minimum = 0.0, maximum = 3600.0)]
        duration: f64,
        /// Fade-in and fade-out time \[s\].
        #[serde(default)]
        ramp: Option<f64>,
    },
    /// Land: every vehicle descends on its own (the autopilots' land mode) and disarms; the
    /// hose settles on the ground. Only as the last step.
    Land,
}

impl Step {
    /// The step's kind as written.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Takeoff { .. } => "takeoff",
            Self::Hold { .. } => "hold",
            Self::Move { .. } => "move",
            Self::Track { .. } => "track",
            Self::Land => "land",
        }
    }
}
