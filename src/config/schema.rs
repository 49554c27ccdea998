//! The TOML schema of a scenario file, as written by users. Unknown keys are errors; absent
//! keys take the documented defaults. Validation into model types is in [`super`].
#![allow(non_snake_case)]

use serde::Deserialize;

/// The paper's quadrotor mass m_Q \[kg\].
pub const DEFAULT_QUAD_MASS: f64 = 0.85;
/// The paper's quadrotor inertia diag(J) \[kg m²\].
pub const DEFAULT_QUAD_INERTIA: [f64; 3] = [0.0557, 0.0557, 0.1050];
/// Standard gravity \[m/s²\].
pub const DEFAULT_GRAVITY: f64 = 9.81;
/// Default integration step \[s\] (1 kHz, the plant rate of the emulator as well).
pub const DEFAULT_DT: f64 = 1e-3;
/// Default simulated time \[s\] (the paper's runs).
pub const DEFAULT_DURATION: f64 = 10.0;
/// Default trace decimation: one CSV row every this many steps (100 Hz at the default step).
pub const DEFAULT_SAMPLE_EVERY: usize = 10;
/// The perturb-cable push of the authors' code.
pub const DEFAULT_PERTURB_MAGNITUDE: f64 = 0.5;

/// A whole scenario file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Short name.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// g \[m/s²\], default 9.81.
    #[serde(default = "default_gravity")]
    pub gravity: f64,
    /// The hose.
    pub hose: HoseFile,
    /// The quadrotors.
    #[serde(default)]
    pub quadrotors: Vec<QuadrotorFile>,
    /// How the initial state is made.
    #[serde(default)]
    pub initial: InitialFile,
    /// Run settings.
    #[serde(default)]
    pub sim: SimFile,
    /// Constant open-loop inputs (default: the equilibrium's thrusts, zero moments).
    #[serde(default)]
    pub open_loop: Option<OpenLoopFile>,
    /// The desired flat-output trajectory (default: hold the initial equilibrium, if any).
    #[serde(default)]
    pub trajectory: Option<TrajectoryFile>,
    /// The controller of closed-loop runs.
    #[serde(default)]
    pub control: ControlFile,
    /// Plant mismatch.
    #[serde(default)]
    pub plant: PlantFile,
    /// Simulated telemetry.
    #[serde(default)]
    pub sensors: SensorsFile,
    /// The wind over the simulated plant.
    #[serde(default)]
    pub wind: Option<WindFile>,
}

fn default_gravity() -> f64 {
    DEFAULT_GRAVITY
}

/// `[hose]`: either uniform (`links`, `length`, `mass`) or per element (`lengths`, `masses`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HoseFile {
    /// n, with the uniform form.
    pub links: Option<usize>,
    /// Every link's length \[m\].
    pub length: Option<f64>,
    /// l_1..l_n \[m\].
    pub lengths: Option<Vec<f64>>,
    /// Every point's mass \[kg\] (n + 1 points).
    pub mass: Option<f64>,
    /// m_0..m_n \[kg\].
    pub masses: Option<Vec<f64>>,
    /// Fix x_0 at this point (the tethered variant).
    pub tether: Option<[f64; 3]>,
}

/// Inertia as its diagonal or as a full 3×3 matrix (rows).
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum InertiaFile {
    /// diag(J).
    Diagonal([f64; 3]),
    /// J, row major.
    Full([[f64; 3]; 3]),
}

/// One `[[quadrotors]]` entry.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuadrotorFile {
    /// Attachment point k ∈ {0..n}.
    pub index: usize,
    /// m_Q \[kg\], default 0.85.
    #[serde(default = "default_quad_mass")]
    pub mass: f64,
    /// J \[kg m²\], default diag(0.0557, 0.0557, 0.1050).
    #[serde(default = "default_inertia")]
    pub inertia: InertiaFile,
    /// Formation position \[m\], z up (needed by `initial.kind = "equilibrium"`).
    pub position: Option<[f64; 3]>,
    /// Yaw ψ \[rad\], default 0.
    #[serde(default)]
    pub yaw: f64,
}

fn default_quad_mass() -> f64 {
    DEFAULT_QUAD_MASS
}

fn default_inertia() -> InertiaFile {
    InertiaFile::Diagonal(DEFAULT_QUAD_INERTIA)
}

/// How the initial state is built.
#[derive(Debug, Clone, Copy, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum InitialKind {
    /// The hanging equilibrium with the quadrotors at their `position`s.
    #[default]
    Equilibrium,
    /// The equilibrium of the static flat outputs `x0` and `tensions`.
    FlatStatic,
    /// Every state variable given in `[initial.state]`.
    Explicit,
    /// The flat state of `[trajectory]` at t = 0.
    Trajectory,
}

/// An error added to the initial state.
#[derive(Debug, Clone, Copy, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum PerturbKind {
    /// None.
    #[default]
    None,
    /// The authors' perturb-cable error.
    Cable,
}

/// `[initial]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialFile {
    /// Default "equilibrium".
    #[serde(default)]
    pub kind: InitialKind,
    /// x_0 \[m\] for "flat-static".
    pub x0: Option<[f64; 3]>,
    /// Flat-output tensions \[N\] for "flat-static" (see `Equilibrium::from_flat_outputs`).
    pub tensions: Option<Vec<[f64; 3]>>,
    /// Default "none".
    #[serde(default)]
    pub perturb: PerturbKind,
    /// The perturb-cable push, default 0.5.
    pub perturb_magnitude: Option<f64>,
    /// The state for "explicit".
    pub state: Option<ExplicitStateFile>,
}

/// `[initial.state]`: every variable of the state.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExplicitStateFile {
    /// x_0 \[m\].
    pub x0: [f64; 3],
    /// v_0 \[m/s\], default 0.
    #[serde(default)]
    pub v0: [f64; 3],
    /// q_1..q_n (normalised on load).
    pub q: Vec<[f64; 3]>,
    /// ω_1..ω_n \[rad/s\], default 0 (projected onto the tangent planes on load).
    #[serde(default)]
    pub omega: Vec<[f64; 3]>,
    /// Attitudes as quaternions (w, x, y, z), default level.
    #[serde(default)]
    pub attitude: Vec<[f64; 4]>,
    /// Body rates Ω_j \[rad/s\], default 0.
    #[serde(default)]
    pub body_rates: Vec<[f64; 3]>,
}

/// `[sim]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimFile {
    /// Simulated time \[s\], default 10.
    #[serde(default = "default_duration")]
    pub duration: f64,
    /// Integration step \[s\], default 0.001.
    #[serde(default = "default_dt")]
    pub dt: f64,
    /// Trace decimation, default 10.
    #[serde(default = "default_sample_every")]
    pub sample_every: usize,
}

impl Default for SimFile {
    fn default() -> Self {
        Self { duration: DEFAULT_DURATION, dt: DEFAULT_DT, sample_every: DEFAULT_SAMPLE_EVERY }
    }
}

fn default_duration() -> f64 {
    DEFAULT_DURATION
}
fn default_dt() -> f64 {
    DEFAULT_DT
}
fn default_sample_every() -> usize {
    DEFAULT_SAMPLE_EVERY
}

/// `[open_loop]`: constant inputs per quadrotor, in `[[quadrotors]]` order.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OpenLoopFile {
    /// f_j \[N\].
    pub thrust: Vec<f64>,
    /// M_j \[N m\], default 0.
    #[serde(default)]
    pub moment: Vec<[f64; 3]>,
}

/// The paper's trajectory amplitudes a \[m\].
pub const PAPER_AMPLITUDES: [f64; 3] = [2.0, 2.5, 1.5];
/// The paper's trajectory frequencies f \[Hz\].
pub const PAPER_FREQUENCIES: [f64; 3] = [0.25, 0.2, 1.0 / 7.0];
/// The paper's flat tension T_1 \[N\].
pub const PAPER_TENSION: [f64; 3] = [2.74, 0.0, -3.27];
/// The default transition time \[s\].
pub const DEFAULT_TRANSITION_DURATION: f64 = 8.0;

/// `[trajectory]`: the desired flat outputs over time.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrajectoryFile {
    /// Default "hold".
    #[serde(default)]
    pub kind: TrajectoryKind,
    /// "paper": amplitudes a \[m\], default (2, 2.5, 1.5).
    pub a: Option<[f64; 3]>,
    /// "paper": frequencies f \[Hz\], default (1/4, 1/5, 1/7).
    pub f: Option<[f64; 3]>,
    /// "paper": the constant T_1 \[N\], default (2.74, 0, −3.27).
    pub tension: Option<[f64; 3]>,
    /// "transition": the target formation, one position per quadrotor in file order \[m\].
    pub to: Option<Vec<[f64; 3]>>,
    /// "transition": target yaws \[rad\], default the initial ones.
    pub to_yaw: Option<Vec<f64>>,
    /// "transition": start \[s\], default 0.
    #[serde(default)]
    pub start: f64,
    /// "transition": duration \[s\], default 8.
    pub duration: Option<f64>,
    /// "transition": shape, default "gevrey".
    #[serde(default)]
    pub shape: ShapeKind,
    /// "transition" with shape "polynomial": r, default the hose's required order.
    pub smoothness: Option<usize>,
    /// "custom": x_0 per axis.
    pub x0: Option<[SignalFile; 3]>,
    /// "custom": tension flat outputs, each per axis.
    pub tensions: Option<Vec<[SignalFile; 3]>>,
    /// "custom": yaws, default 0.
    pub yaw: Option<Vec<SignalFile>>,
}

/// Which trajectory.
#[derive(Debug, Clone, Copy, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum TrajectoryKind {
    /// Hold the initial equilibrium.
    #[default]
    Hold,
    /// The paper's flat trajectory.
    Paper,
    /// A flat transition to another formation.
    Transition,
    /// User-defined flat outputs.
    Custom,
}

/// Transition shapes.
#[derive(Debug, Clone, Copy, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum ShapeKind {
    /// Gevrey-class step (C^∞, every derivative zero at both ends).
    #[default]
    Gevrey,
    /// Polynomial smoothstep of smoothness r.
    Polynomial,
}

/// A scalar signal: a number, one term, or a list of terms (summed).
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum SignalFile {
    /// A constant.
    Number(f64),
    /// One term.
    Term(TermFile),
    /// A sum of terms.
    Terms(Vec<TermFile>),
}

/// One term of a signal, tagged by its key.
#[derive(Debug, Clone, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub enum TermFile {
    /// `{ constant = c }`.
    Constant(f64),
    /// `{ sine = { amplitude, frequency, phase } }`: a sin(2π f t + φ).
    Sine(SineFile),
    /// `{ pieces = [{ start, coefficients }, …] }`: piecewise polynomial in local time.
    Pieces(Vec<PieceFile>),
}

/// A sinusoid.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SineFile {
    /// a.
    pub amplitude: f64,
    /// f \[Hz\].
    pub frequency: f64,
    /// φ \[rad\], default 0.
    #[serde(default)]
    pub phase: f64,
}

/// A polynomial piece.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PieceFile {
    /// Start \[s\].
    pub start: f64,
    /// c_0, c_1, … in t − start.
    pub coefficients: Vec<f64>,
}

/// The default control rate \[Hz\]: every plant step at the default 1 ms.
pub const DEFAULT_CONTROL_RATE: f64 = 1000.0;

/// Which controller.
#[derive(Debug, Clone, Copy, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// The paper's LQR on the variation-linearised dynamics.
    #[default]
    Lqr,
    /// The paper's baseline: position control with cable feed-forward.
    Ff,
    /// Flat feed-forward only.
    OpenLoop,
}

/// `[control]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlFile {
    /// Default "lqr".
    #[serde(default)]
    pub controller: ControllerKind,
    /// Control rate \[Hz\], default 1000 (must be an integer divisor of the plant rate).
    pub rate: Option<f64>,
    /// Maximum thrust per quadrotor as a multiple of m_Q g, default 2.5.
    pub thrust_factor: Option<f64>,
    /// Per-axis moment limit \[N m\], default 2.
    pub max_moment: Option<f64>,
    /// LQR settings.
    #[serde(default)]
    pub lqr: LqrFile,
    /// Baseline gains.
    #[serde(default)]
    pub ff: FfFile,
    /// Disturbance estimation and its cancellation (offset-free control), default false.
    pub offset_free: Option<bool>,
}

/// `[control.lqr]`: defaults are the paper's.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LqrFile {
    /// diag(Q), n_x entries (default: the paper's block weights).
    pub q: Option<Vec<f64>>,
    /// R = r I, default 0.2.
    pub r: Option<f64>,
    /// P_T = p_terminal I, default 0.01.
    pub p_terminal: Option<f64>,
    /// Horizon \[s\], default 25.
    pub horizon: Option<f64>,
    /// Gain grid \[s\], default 0.01.
    pub grid: Option<f64>,
    /// Choose the δx_0 weight against the estimate's noise (the closed-loop floor), default
    /// false: the paper's (or `q`'s).
    pub noise_aware: Option<bool>,
}

/// `[control.ff]`: defaults are the authors' code's.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FfFile {
    /// k_x, default 2.
    pub k_x: Option<f64>,
    /// k_v, default 1.6.
    pub k_v: Option<f64>,
    /// k_R, default 400.
    pub k_R: Option<f64>,
    /// k_Ω, default 80.
    pub k_Omega: Option<f64>,
}

/// `[plant]`: the simulated hose differs from the controller's model.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantFile {
    /// Every hose point mass × this, default 1.
    pub hose_mass_scale: Option<f64>,
    /// Every link length × this, default 1.
    pub link_length_scale: Option<f64>,
    /// Hose diameter for its cross-flow drag \[m\], default 0 (no drag).
    pub hose_diameter: Option<f64>,
    /// The hose's cross-flow drag coefficient, default 1.2.
    pub hose_cd: Option<f64>,
    /// Rotor drag per vehicle, in the rotor plane \[N s/m\], default 0.
    pub rotor_drag: Option<f64>,
    /// Body drag area C_d A per vehicle \[m²\], default 0.
    pub body_drag_area: Option<f64>,
    /// Air density \[kg/m³\], default 1.225.
    pub air_density: Option<f64>,
    /// Bending stiffness per joint \[N m\], default 0.
    pub bending_stiffness: Option<f64>,
    /// Bending damping per joint \[N m s\], default 0.
    pub bending_damping: Option<f64>,
    /// Water filling the hose in flight.
    pub filling: Option<FillingFile>,
}

/// `[wind]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WindFile {
    /// Steady wind \[m/s\].
    pub steady: Option<[f64; 3]>,
    /// Dryden σ_u \[m/s\].
    pub turbulence: Option<f64>,
    /// Altitude for the length scales \[m\].
    pub altitude: Option<f64>,
    /// Turbulence seed.
    pub seed: Option<u64>,
    /// Discrete gusts.
    #[serde(default)]
    pub gusts: Vec<WindGustFile>,
}

/// `[[wind.gusts]]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WindGustFile {
    /// \[s\].
    pub start: f64,
    /// \[s\].
    pub duration: f64,
    /// \[m/s\].
    pub peak: [f64; 3],
}

/// `[plant].filling`: water filling the hose.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FillingFile {
    /// \[s\].
    pub start: f64,
    /// \[s\].
    pub duration: f64,
    /// Full mass over dry mass.
    pub wet_scale: f64,
}

/// `[sensors]`: simulated telemetry (defaults of the estimation issue).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorsFile {
    /// Samples per second per vehicle, default 50.
    pub rate: Option<f64>,
    /// Delivery delay \[s\], default 0.02.
    pub latency: Option<f64>,
    /// Probability a message is lost, default 0.
    pub loss: Option<f64>,
    /// Position σ \[m\], default 0.01.
    pub position_sigma: Option<f64>,
    /// Velocity σ \[m/s\], default 0.02.
    pub velocity_sigma: Option<f64>,
    /// Attitude σ \[deg\], default 0.5.
    pub attitude_sigma_deg: Option<f64>,
    /// Body-rate σ \[deg/s\], default 1.
    pub body_rate_sigma_deg: Option<f64>,
    /// Accelerometer σ \[m/s²\], default 0.1.
    pub specific_force_sigma: Option<f64>,
    /// Whether the accelerometer is used, default true.
    pub accelerometer: Option<bool>,
    /// Noise seed, default 1.
    pub seed: Option<u64>,
}
