//! A PX4-like autopilot for one emulated quadrotor: arming, modes, the offboard handshake
//! and its loss failsafe, command acknowledgements, and the onboard loops (attitude tracking
//! of SET_ATTITUDE_TARGET, a position hold of its own). Pure: time is an argument, messages
//! in and out are values; the UDP endpoint around it only moves bytes.
#![allow(non_snake_case)]

use mavlink::dialects::common::{
    COMMAND_ACK_DATA, COMMAND_LONG_DATA, MavCmd, MavMessage, MavResult, SET_ATTITUDE_TARGET_DATA, TIMESYNC_DATA,
};
use nalgebra::{Matrix3, Vector3};

use super::onboard::{Goal, Loops, NativeLoops, RotorSpec};
use super::params::ParamTable;
pub use super::params::{DEFAULT_TAKEOFF_HEIGHT, LAND_SPEED, TAKEOFF_SPEED};
use crate::estimate::AttitudeServo;
use crate::flatness::attitude_from_thrust;
use crate::link::codec::{PX4_MAIN_MODE_OFFBOARD, px4_heartbeat};
use crate::link::frames::attitude_from_mavlink;
use crate::link::profile::Profile;

/// Without setpoints for this long PX4 leaves OFFBOARD (COM_OF_LOSS_T's default) \[s\]. The
/// same freshness makes OFFBOARD available (PX4's offboard check): one setpoint younger than
/// this is enough, as MAVSDK's examples expect (set one setpoint, start at once).
pub const OFFBOARD_LOSS: f64 = 1.0;
/// After an offboard loss the vehicle holds for this long, then lands \[s\].
pub const HOLD_BEFORE_LAND: f64 = 5.0;
/// PX4 main mode POSCTL.
pub const MAIN_MODE_POSCTL: u8 = 3;
/// PX4 main mode AUTO (sub mode LAND when landing).
pub const MAIN_MODE_AUTO: u8 = 4;
/// PX4 AUTO sub mode LOITER (held like POSCTL here).
pub const SUB_MODE_AUTO_LOITER: u8 = 3;
/// PX4 AUTO sub mode LAND.
pub const SUB_MODE_AUTO_LAND: u8 = 6;

/// Flight modes of the emulated autopilot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mode {
    /// Position hold at `hold` (PX4 POSCTL without sticks).
    Hold,
    /// Tracking the ground station's attitude + thrust setpoints.
    Offboard,
    /// Descending at a fixed rate to the ground (holding its horizontal position), then
    /// disarming once it stops descending (PX4's land detector).
    Land,
    /// Climbing vertically at [`TAKEOFF_SPEED`] to the altitude `z` (model frame), then
    /// holding there.
    Takeoff {
        /// Target height \[m\].
        z: f64,
    },
}

/// Landed once not descending for this long while landing \[s\].
pub const LANDED_AFTER: f64 = 1.0;
/// PX4 AUTO sub mode TAKEOFF.
pub const SUB_MODE_AUTO_TAKEOFF: u8 = 2;
/// ARM_DISARM param2 that disarms in flight (an emergency stop).
pub const FORCE_DISARM: u16 = 21196;

/// The vehicle's physical parameters the onboard loops need.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Airframe {
    /// Mass \[kg\].
    pub mass: f64,
    /// Inertia \[kg m²\].
    pub J: Matrix3<f64>,
    /// Thrust at a normalised thrust of 1 \[N\].
    pub max_thrust: f64,
    /// The attitude loop (Lee's geometric controller at this bandwidth).
    pub attitude: AttitudeServo,
    /// First-order time constant of the motors (thrust and moments follow the loops'
    /// demand with it) \[s\]; 0: instantaneous.
    pub motor_tau: f64,
    /// Centre to rotor \[m\] (the native loops' torque authority).
    pub arm_length: f64,
    /// Rotor reaction moment per unit thrust \[m\].
    pub yaw_coefficient: f64,
    /// The motors' thrust curve: fraction (1 − a) c + a c² of command c (PX4's THR_MDL_FAC
    /// form); 0 is linear.
    pub thrust_curve: f64,
}

/// Default arm length \[m\] (a 450 mm frame).
pub const DEFAULT_ARM_LENGTH: f64 = 0.225;
/// Default rotor reaction moment per thrust \[m\] (10-inch propellers, about 0.016).
pub const DEFAULT_YAW_COEFFICIENT: f64 = 0.016;

impl Airframe {
    /// The paper's vehicle of `mass` and inertia `J` with `max_thrust`, the default loop,
    /// motors, frame and a linear thrust curve.
    pub fn new(mass: f64, J: Matrix3<f64>, max_thrust: f64) -> Self {
        Self {
            mass,
            J,
            max_thrust,
            attitude: AttitudeServo::default(),
            motor_tau: DEFAULT_MOTOR_TAU,
            arm_length: DEFAULT_ARM_LENGTH,
            yaw_coefficient: DEFAULT_YAW_COEFFICIENT,
            thrust_curve: 0.0,
        }
    }

    /// Its rotors.
    pub fn rotors(&self) -> RotorSpec {
        RotorSpec {
            arm_length: self.arm_length,
            yaw_coefficient: self.yaw_coefficient,
            max_thrust: self.max_thrust,
            curve: self.thrust_curve,
            tau: self.motor_tau,
        }
    }
}

/// The emulated motors' time constant \[s\] (multicopter motors and ESCs: 10–30 ms). The
/// service's loop over MAVLink is sensitive to it (virtual time, setpoint-2quad and
/// setpoint-3quad, 4 seeds each, worst ‖x₀ − x₀d‖ over 10–12 s): 0–15 ms all hold within
/// 1.7 cm; 20 ms, one of 8 runs ends 12 cm off; 30 ms, half fail. docs/performance.md.
pub const DEFAULT_MOTOR_TAU: f64 = 0.015;

/// A PX4-like autopilot, or one speaking ArduPilot Copter's protocol (its modes, its
/// parameters, its thrust semantics and failsafes) over the same onboard loops.
#[derive(Debug, Clone)]
pub struct Autopilot {
    sysid: u8,
    profile: Profile,
    params: ParamTable,
    /// The mode shown while holding: ArduPilot's custom mode (STABILIZE, ALT_HOLD, GUIDED,
    /// LOITER, BRAKE, RTL, or GUIDED_NOGPS after its attitude timeout); PX4's main mode in
    /// the low byte and sub mode in the next (POSCTL, or AUTO.LOITER when asked or after a
    /// take-off).
    hold_mode: u32,
    /// When the ground station's HEARTBEAT was last heard (ArduPilot's GCS failsafe).
    last_gcs_heartbeat: Option<f64>,
    /// ArduPilot: the mode taking attitude targets (GUIDED_NOGPS, or GUIDED).
    offboard_mode: u32,
    airframe: Airframe,
    /// Its own attitude and rate loops, when it flies them (None: the geometric loop).
    native: Option<NativeLoops>,
    armed: bool,
    /// Height at which it was armed (its ground; −∞ when it started armed in the air).
    armed_z: f64,
    mode: Mode,
    hold: Vector3<f64>,
    setpoint: Option<Setpoint>,
    last_setpoint: Option<f64>,
    failsafe_since: Option<f64>,
    /// The attitude and normalised thrust the loops applied last (reported as ATTITUDE_TARGET).
    applied: Option<(Matrix3<f64>, f64)>,
    /// What the motors produce now: thrust \[N\] and moment \[N m\] (lagging the demand);
    /// None until the first step of a vehicle that starts in the air (already spun up).
    motors: Option<(f64, Vector3<f64>)>,
    /// Since when a landing vehicle has not been descending.
    still_since: Option<f64>,
    /// A vertical ramp of the hold target: (start time, start height, rate \[m/s\]); the
    /// position hold's integral then carries the load (the hose) along the way.
    ramp: Option<(f64, f64, f64)>,
    /// Integral of the position-hold error (carries unknown loads such as the hose) \[m s\].
    integral: Vector3<f64>,
    /// Whether the geometric loop's moment hit its limit at the last step.
    moment_limited: bool,
    /// Plant time spent with the moments saturated \[s\].
    saturated_time: f64,
    /// The pack.
    pub battery: super::battery::Battery,
}

/// Position-hold gains per kilogram: proportional \[1/s²\], derivative \[1/s\], integral
/// \[1/s³\] (a PID that settles in a few seconds and carries a constant unknown load).
const HOLD_GAINS: (f64, f64, f64) = (4.0, 3.0, 2.0);
/// Anti-windup bound on the integral force per kilogram \[m/s²\].
const HOLD_INTEGRAL_LIMIT: f64 = 10.0;

/// What the ground station last asked for in OFFBOARD.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Setpoint {
    /// Attitude (R_ENU←FLU) and normalised thrust (type mask 7, or 0 with rate feed-forward).
    Attitude(Matrix3<f64>, f64),
    /// Body rates (FLU) and normalised thrust, attitude ignored (type mask 128).
    Rates(Vector3<f64>, f64),
    /// ArduPilot without GUID_OPTIONS bit 3: attitude, and a climb rate \[m/s\] (up) made of
    /// the thrust field (0.5 holds the height).
    Climb(Matrix3<f64>, f64),
}

/// ArduPilot Copter's custom modes the emulator knows.
pub mod ardupilot_mode {
    /// STABILIZE.
    pub const STABILIZE: u32 = 0;
    /// ALT_HOLD.
    pub const ALT_HOLD: u32 = 2;
    /// GUIDED.
    pub const GUIDED: u32 = 4;
    /// LOITER.
    pub const LOITER: u32 = 5;
    /// RTL.
    pub const RTL: u32 = 6;
    /// LAND.
    pub const LAND: u32 = 9;
    /// BRAKE (MAVSDK's hold on ArduPilot).
    pub const BRAKE: u32 = 17;
    /// GUIDED_NOGPS.
    pub const GUIDED_NOGPS: u32 = 20;
}
use ardupilot_mode as ap;

/// Per-axis moment limit as a multiple of the mean principal inertia \[1/s²\].
const MOMENT_LIMIT_PER_INERTIA: f64 = 40.0;

/// The vehicle state the onboard loops see (model frames).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleState {
    /// Position \[m\].
    pub x: Vector3<f64>,
    /// Velocity \[m/s\].
    pub v: Vector3<f64>,
    /// Attitude.
    pub R: Matrix3<f64>,
    /// Body rates \[rad/s\].
    pub Omega: Vector3<f64>,
}

/// A COMMAND_ACK of `command` with `result`, addressed to `to`.
pub(crate) fn ack(command: MavCmd, result: MavResult, to: (u8, u8)) -> MavMessage {
    MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
        command,
        result,
        target_system: to.0,
        target_component: to.1,
        ..Default::default()
    })
}

impl Autopilot {
    /// A disarmed vehicle with system id `sysid`, holding where it stands.
    pub fn new(sysid: u8, airframe: Airframe, position: Vector3<f64>) -> Self {
        let battery = super::battery::Battery::for_airframe(airframe.mass);
        Self {
            sysid,
            profile: Profile::Px4,
            params: ParamTable::defaults(Profile::Px4, sysid),
            hold_mode: u32::from(MAIN_MODE_POSCTL),
            last_gcs_heartbeat: None,
            offboard_mode: ap::GUIDED_NOGPS,
            airframe,
            native: None,
            armed: false,
            armed_z: f64::NEG_INFINITY,
            mode: Mode::Hold,
            hold: position,
            setpoint: None,
            last_setpoint: None,
            failsafe_since: None,
            integral: Vector3::zeros(),
            moment_limited: false,
            saturated_time: 0.0,
            still_since: None,
            ramp: None,
            applied: None,
            motors: Some((0.0, Vector3::zeros())),
            battery,
        }
    }

    /// Its motors' first-order time constant \[s\] (0: instantaneous).
    pub fn set_motor_tau(&mut self, tau: f64) {
        self.airframe.motor_tau = tau.max(0.0);
        if let Some(n) = &mut self.native {
            n.set_motor_tau(tau);
        }
    }

    /// Flies `loops`: the geometric loop, or its autopilot's own (rebuilt from the present
    /// parameters and airframe).
    pub fn set_loops(&mut self, loops: Loops) {
        self.native = match loops {
            Loops::Geometric => None,
            Loops::Native => Some(NativeLoops::new(self.profile, &self.params, self.airframe.rotors())),
        };
    }

    /// Which loops it flies.
    pub fn loops(&self) -> Loops {
        if self.native.is_some() { Loops::Native } else { Loops::Geometric }
    }

    /// Its native loops, if it flies them.
    pub fn native(&self) -> Option<&NativeLoops> {
        self.native.as_ref()
    }

    /// Its airframe.
    pub fn airframe(&self) -> &Airframe {
        &self.airframe
    }

    /// Replaces its airframe (the loops rebuilt on it).
    pub fn set_airframe(&mut self, airframe: Airframe) {
        self.airframe = airframe;
        let loops = self.loops();
        self.set_loops(loops);
    }

    /// Whether the mixer gave up roll, pitch or the collective at the last step (native
    /// loops), or a moment hit its limit (geometric).
    pub fn moment_saturated(&self) -> bool {
        match &self.native {
            Some(n) => n.saturated(),
            None => self.moment_limited,
        }
    }

    /// An armed vehicle already flying in position hold at `position` (the emulator's start
    /// when the fleet begins in the air).
    pub fn flying(sysid: u8, airframe: Airframe, position: Vector3<f64>) -> Self {
        let mut a = Self::new(sysid, airframe, position);
        a.armed = true;
        a.motors = None;
        a
    }

    /// The same vehicle after a reboot: its airframe and battery, everything else fresh
    /// (disarmed, motors stopped, holding where it is).
    pub fn rebooted(&self, position: Vector3<f64>) -> Self {
        let mut a = Self::new(self.sysid, self.airframe, position);
        a.battery = self.battery;
        a.profile = self.profile;
        a.params = self.params.clone();
        a.set_loops(self.loops());
        a.native.iter_mut().for_each(NativeLoops::stop);
        a
    }

    /// Speaks `profile`'s protocol, with its default parameters.
    pub fn set_profile(&mut self, profile: Profile) {
        self.profile = profile;
        self.params = ParamTable::defaults(profile, self.sysid);
        self.hold_mode = match profile {
            Profile::Px4 => u32::from(MAIN_MODE_POSCTL),
            Profile::ArduPilot => ap::STABILIZE,
        };
        let loops = self.loops();
        self.set_loops(loops);
    }

    /// The normalised thrust that holds it alone in the air under gravity `g`: through its
    /// thrust model onto the motors' true curve with its native loops, linear with the
    /// geometric one.
    pub fn hover_thrust(&self, g: f64) -> f64 {
        let a = &self.airframe;
        let share = (a.mass * g / a.max_thrust).clamp(0.0, 1.0);
        match &self.native {
            None => share,
            Some(n) => {
                let c = super::onboard::rotors::command_for(a.thrust_curve, share);
                super::onboard::rotors::thrust_fraction(n.thrust_model(&self.params), c)
            }
        }
    }

    /// Sets its hover-thrust parameter to [`Self::hover_thrust`], as its hover-thrust estimate
    /// (PX4's estimator, ArduPilot's MOT_HOVER_LEARN) has it after earlier flights.
    pub fn learn_hover(&mut self, g: f64) {
        let u = self.hover_thrust(g);
        self.params.set(self.profile.hover_thrust_param(), u);
    }

    /// Its autopilot family.
    pub fn profile(&self) -> Profile {
        self.profile
    }

    /// Its parameters.
    pub fn params(&self) -> &ParamTable {
        &self.params
    }

    /// Its parameters, to change (as a PARAM_SET would).
    pub fn params_mut(&mut self) -> &mut ParamTable {
        &mut self.params
    }

    /// How long the setpoint stream may pause before the vehicle stops following it
    /// (PX4 COM_OF_LOSS_T; ArduPilot GUID_TIMEOUT) \[s\].
    fn loss_timeout(&self) -> f64 {
        let name = match self.profile {
            Profile::Px4 => "COM_OF_LOSS_T",
            Profile::ArduPilot => "GUID_TIMEOUT",
        };
        self.params.get(name).unwrap_or(OFFBOARD_LOSS)
    }

    /// Replaces the attitude loop's tuning (a vehicle tuned otherwise than the ground assumes).
    pub fn set_attitude_servo(&mut self, servo: AttitudeServo) {
        self.airframe.attitude = servo;
    }

    /// Disarmed, motors stopped (a vehicle standing on the ground).
    pub fn disarm(&mut self) {
        self.armed = false;
        self.mode = Mode::Hold;
        self.motors = Some((0.0, Vector3::zeros()));
        self.native.iter_mut().for_each(NativeLoops::stop);
    }

    /// Its system id.
    pub fn sysid(&self) -> u8 {
        self.sysid
    }
    /// The attitude setpoint and normalised thrust the onboard loops are applying (the
    /// ground station's in OFFBOARD, the position hold's own otherwise), while armed: what
    /// PX4 reports in ATTITUDE_TARGET.
    pub fn attitude_setpoint(&self) -> Option<(Matrix3<f64>, f64)> {
        if self.armed { self.applied } else { None }
    }

    /// Whether armed.
    pub fn armed(&self) -> bool {
        self.armed
    }
    /// The current mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The HEARTBEAT it sends.
    pub fn heartbeat(&self) -> MavMessage {
        if self.profile == Profile::ArduPilot {
            let custom = match self.mode {
                Mode::Hold => self.hold_mode,
                Mode::Offboard => self.offboard_mode,
                Mode::Land => ap::LAND,
                Mode::Takeoff { .. } => ap::GUIDED,
            };
            return crate::link::vehicle_messages::ardupilot_heartbeat(custom, self.armed);
        }
        let (main, sub) = match self.mode {
            Mode::Hold => ((self.hold_mode & 0xff) as u8, (self.hold_mode >> 8) as u8),
            Mode::Offboard => (PX4_MAIN_MODE_OFFBOARD, 0),
            Mode::Land => (MAIN_MODE_AUTO, SUB_MODE_AUTO_LAND),
            Mode::Takeoff { .. } => (MAIN_MODE_AUTO, SUB_MODE_AUTO_TAKEOFF),
        };
        px4_heartbeat(main, sub, self.armed)
    }

    fn stream_alive(&self, t: f64) -> bool {
        self.last_setpoint.is_some_and(|s| t - s <= self.loss_timeout())
    }

    /// Handles one message from `from` = (sysid, compid) at time `t`; returns the replies.
    pub fn handle(&mut self, t: f64, from: (u8, u8), msg: &MavMessage, state: &VehicleState) -> Vec<MavMessage> {
        if let Some(replies) = self.params.handle(self.sysid, msg) {
            return replies;
        }
        match msg {
            MavMessage::HEARTBEAT(h) if h.mavtype == mavlink::dialects::common::MavType::MAV_TYPE_GCS => {
                self.last_gcs_heartbeat = Some(t);
                vec![]
            }
            MavMessage::SET_ATTITUDE_TARGET(sp) if sp.target_system == self.sysid => {
                self.take_setpoint(t, sp);
                vec![]
            }
            // TIMESYNC request (tc1 = 0): answer with our clock [ns], mirroring ts1.
            MavMessage::TIMESYNC(ts) if ts.tc1 == 0 && (ts.target_system == 0 || ts.target_system == self.sysid) => {
                vec![MavMessage::TIMESYNC(TIMESYNC_DATA {
                    tc1: (t * 1e9) as i64,
                    ts1: ts.ts1,
                    target_system: from.0,
                    target_component: from.1,
                })]
            }
            MavMessage::COMMAND_LONG(c) if c.target_system == self.sysid || c.target_system == 0 => {
                vec![ack(c.command, self.command(t, c, state), from)]
            }
            // COMMAND_INT: the same commands, x and y as integers (param5, param6), z as param7.
            MavMessage::COMMAND_INT(c) if c.target_system == self.sysid || c.target_system == 0 => {
                let long = COMMAND_LONG_DATA {
                    command: c.command,
                    param1: c.param1,
                    param2: c.param2,
                    param3: c.param3,
                    param4: c.param4,
                    param5: c.x as f32,
                    param6: c.y as f32,
                    param7: c.z,
                    target_system: c.target_system,
                    target_component: c.target_component,
                    confirmation: 0,
                };
                vec![ack(c.command, self.command(t, &long, state), from)]
            }
            _ => vec![],
        }
    }

    fn take_setpoint(&mut self, t: f64, sp: &SET_ATTITUDE_TARGET_DATA) {
        use mavlink::dialects::common::AttitudeTargetTypemask as Mask;
        // PX4: thrust_body (mask bit 32) replaces the scalar thrust: collective = −z.
        let thrust = if sp.type_mask.contains(Mask::ATTITUDE_TARGET_TYPEMASK_THRUST_BODY_SET) {
            -sp.thrust_body[2]
        } else {
            sp.thrust
        };
        if !thrust.is_finite() {
            return;
        }
        let thrust = f64::from(thrust).clamp(0.0, 1.0);
        let setpoint = if sp.type_mask.contains(Mask::ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE) {
            let w = crate::link::frames::frd_to_flu(&Vector3::new(
                sp.body_roll_rate.into(),
                sp.body_pitch_rate.into(),
                sp.body_yaw_rate.into(),
            ));
            if !w.iter().all(|c| c.is_finite()) {
                return;
            }
            Setpoint::Rates(w, thrust)
        } else {
            let Some(R) = attitude_from_mavlink(sp.q) else { return };
            let thrust_is_thrust = self.params.get("GUID_OPTIONS").is_none_or(|o| (o as i64) & 8 != 0);
            if thrust_is_thrust {
                Setpoint::Attitude(R, thrust)
            } else {
                // ArduPilot: 0.5 holds the height, 1 climbs at PILOT_SPEED_UP, 0 descends as fast.
                let speed = self.params.get("PILOT_SPEED_UP").unwrap_or(250.0) / 100.0;
                Setpoint::Climb(R, (thrust - 0.5) * 2.0 * speed)
            }
        };
        self.last_setpoint = Some(t);
        self.setpoint = Some(setpoint);
        // ArduPilot takes attitude targets in GUIDED as in GUIDED_NOGPS.
        if self.profile == Profile::ArduPilot && self.mode == Mode::Hold && self.hold_mode == ap::GUIDED && self.armed {
            self.mode = Mode::Offboard;
            self.offboard_mode = ap::GUIDED;
        }
    }

    fn command(&mut self, t: f64, c: &COMMAND_LONG_DATA, state: &VehicleState) -> MavResult {
        match c.command {
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => {
                let arm = c.param1 >= 0.5;
                // PX4 refuses to disarm in flight unless forced (the kill: param2 = 21196).
                let forced = c.param2.round() as i64 == i64::from(FORCE_DISARM);
                let landed = state.v.norm() < 0.1 && state.x.z <= self.armed_z + 0.3;
                if self.armed && !arm && !forced && !landed {
                    return MavResult::MAV_RESULT_DENIED;
                }
                if arm && !self.armed {
                    self.armed_z = state.x.z;
                }
                self.armed = arm;
                if !self.armed {
                    self.mode = Mode::Hold;
                }
                self.hold = state.x;
                MavResult::MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_DO_SET_MODE if self.profile == Profile::ArduPilot => {
                let mode = c.param2.round() as i64 as u32;
                match mode {
                    ap::GUIDED_NOGPS => {
                        self.mode = Mode::Offboard;
                        self.offboard_mode = ap::GUIDED_NOGPS;
                        self.failsafe_since = None;
                    }
                    ap::STABILIZE | ap::ALT_HOLD | ap::GUIDED | ap::LOITER | ap::BRAKE => {
                        self.mode = Mode::Hold;
                        self.hold_mode = mode;
                        self.hold = state.x;
                    }
                    ap::LAND => self.land(t, state),
                    _ => return MavResult::MAV_RESULT_UNSUPPORTED,
                }
                MavResult::MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_DO_SET_MODE => {
                let main = c.param2.round() as i64;
                if main == i64::from(PX4_MAIN_MODE_OFFBOARD) {
                    if !self.stream_alive(t) {
                        return MavResult::MAV_RESULT_TEMPORARILY_REJECTED;
                    }
                    self.mode = Mode::Offboard;
                    self.failsafe_since = None;
                } else if main == i64::from(MAIN_MODE_POSCTL)
                    || (main == i64::from(MAIN_MODE_AUTO) && c.param3.round() as i64 == i64::from(SUB_MODE_AUTO_LOITER))
                {
                    self.mode = Mode::Hold;
                    self.hold_mode = if main == i64::from(MAIN_MODE_POSCTL) {
                        u32::from(MAIN_MODE_POSCTL)
                    } else {
                        u32::from(MAIN_MODE_AUTO) | (u32::from(SUB_MODE_AUTO_LOITER) << 8)
                    };
                    self.hold = state.x;
                } else if main == i64::from(MAIN_MODE_AUTO) && c.param3.round() as i64 == i64::from(SUB_MODE_AUTO_LAND)
                {
                    self.land(t, state);
                } else {
                    return MavResult::MAV_RESULT_UNSUPPORTED;
                }
                MavResult::MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_NAV_LAND => {
                self.land(t, state);
                MavResult::MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_NAV_TAKEOFF => {
                // param7: altitude AMSL (PX4), above home in GUIDED (ArduPilot, where it is
                // refused in other modes); NaN: the default height above here.
                let guided = self.mode == Mode::Hold && self.hold_mode == ap::GUIDED;
                if self.profile == Profile::ArduPilot && !guided {
                    return MavResult::MAV_RESULT_FAILED;
                }
                let z = if self.profile == Profile::ArduPilot {
                    self.armed_z + f64::from(c.param7)
                } else if c.param7.is_nan() {
                    state.x.z + self.params.get("MIS_TAKEOFF_ALT").unwrap_or(DEFAULT_TAKEOFF_HEIGHT)
                } else {
                    f64::from(c.param7) - super::status::HOME.2
                };
                if !self.armed || !z.is_finite() || z <= state.x.z {
                    return MavResult::MAV_RESULT_DENIED;
                }
                self.hold = state.x;
                self.mode = Mode::Takeoff { z };
                self.ramp = Some((t, state.x.z, TAKEOFF_SPEED));
                MavResult::MAV_RESULT_ACCEPTED
            }
            _ => MavResult::MAV_RESULT_UNSUPPORTED,
        }
    }

    fn land(&mut self, t: f64, state: &VehicleState) {
        self.mode = Mode::Land;
        self.hold = state.x;
        self.still_since = None;
        self.ramp = Some((t, state.x.z, -LAND_SPEED));
    }

    /// Advances the mode logic to `t`: the offboard-loss failsafe holds, then lands; a
    /// take-off ends holding at its height; a landing ends disarmed once it stopped descending.
    pub fn tick(&mut self, t: f64, state: &VehicleState) {
        if let Some((t0, z0, rate)) = self.ramp {
            self.hold.z = z0 + rate * (t - t0);
        }
        if let Mode::Takeoff { z } = self.mode {
            self.hold.z = self.hold.z.min(z);
            if state.x.z >= z - 0.05 {
                self.mode = Mode::Hold;
                // PX4 ends a take-off in AUTO.LOITER; ArduPilot stays in GUIDED.
                self.hold_mode = match self.profile {
                    Profile::Px4 => u32::from(MAIN_MODE_AUTO) | (u32::from(SUB_MODE_AUTO_LOITER) << 8),
                    Profile::ArduPilot => ap::GUIDED,
                };
                self.hold.z = z;
                self.ramp = None;
            }
        }
        if !matches!(self.mode, Mode::Takeoff { .. } | Mode::Land) {
            self.ramp = None;
        }
        if self.mode == Mode::Land && self.armed {
            if state.v.z > -0.1 * LAND_SPEED {
                let since = *self.still_since.get_or_insert(t);
                if t - since >= LANDED_AFTER {
                    self.armed = false;
                    self.mode = Mode::Hold;
                    self.failsafe_since = None;
                }
            } else {
                self.still_since = None;
            }
        }
        if self.mode == Mode::Offboard && !self.stream_alive(t) {
            self.offboard_lost(t, state);
        }
        if let Some(since) = self.failsafe_since {
            if self.mode == Mode::Hold && self.armed && t - since >= HOLD_BEFORE_LAND {
                self.land(t, state);
            }
        }
        self.gcs_failsafe(t, state);
    }

    /// The setpoint stream stopped for longer than the loss timeout. PX4 runs
    /// COM_OBL_RC_ACT: Land (4) lands, Terminate (6) and Disarm (7) cut the motors, the
    /// others hold (here: then land after [`HOLD_BEFORE_LAND`], no pilot taking over).
    /// ArduPilot levels and holds its height, still in GUIDED_NOGPS.
    fn offboard_lost(&mut self, t: f64, state: &VehicleState) {
        self.mode = Mode::Hold;
        self.hold = state.x;
        if self.profile == Profile::ArduPilot {
            self.hold_mode = self.offboard_mode;
            return;
        }
        self.hold_mode = u32::from(MAIN_MODE_POSCTL);
        match self.params.get("COM_OBL_RC_ACT").map_or(0, |a| a as i64) {
            4 => self.land(t, state),
            6 | 7 => self.disarm(),
            _ => self.failsafe_since = Some(t),
        }
    }

    /// ArduPilot's GCS failsafe: armed, with FS_GCS_ENABLE set, and no ground-station
    /// HEARTBEAT for FS_GCS_TIMEOUT after one was heard: Land (5) lands; the RTL family
    /// (1–4, 6) is shown as RTL and holds where it is (the emulated vehicle has no home to
    /// fly back to under a hose).
    fn gcs_failsafe(&mut self, t: f64, state: &VehicleState) {
        if self.profile != Profile::ArduPilot || !self.armed || matches!(self.mode, Mode::Land) {
            return;
        }
        let action = self.params.get("FS_GCS_ENABLE").map_or(0, |a| a as i64);
        let timeout = self.params.get("FS_GCS_TIMEOUT").unwrap_or(5.0);
        if action == 0 || self.last_gcs_heartbeat.is_none_or(|h| t - h < timeout) {
            return;
        }
        if self.mode == Mode::Hold && self.hold_mode == ap::RTL {
            return;
        }
        if action == 5 {
            self.land(t, state);
        } else {
            self.mode = Mode::Hold;
            self.hold_mode = ap::RTL;
            self.hold = state.x;
        }
    }

    /// The onboard loops over the next `dt`: (thrust f \[N\], moment M \[N m\]) for `state`
    /// under gravity `g`. The attitude goal comes from the setpoint in OFFBOARD (or
    /// GUIDED_NOGPS), else from the position hold: a PID on the vehicle's own mass whose
    /// integral carries unknown loads (the hose).
    ///
    /// The geometric loop is Lee's controller (ω_n ≈ 20 rad/s, critically damped for the
    /// paper's airframe), its thrust and moment lagging by [`Airframe::motor_tau`]. The native
    /// loops ([`super::onboard`]) drive the mixer and motors themselves.
    pub fn control(&mut self, state: &VehicleState, g: f64, dt: f64) -> (f64, Vector3<f64>) {
        let out = self.loops_output(state, g, dt);
        if self.moment_saturated() {
            self.saturated_time += dt;
        }
        out
    }

    /// Plant time it has spent with its moments saturated \[s\].
    pub fn saturated_time(&self) -> f64 {
        self.saturated_time
    }

    fn loops_output(&mut self, state: &VehicleState, g: f64, dt: f64) -> (f64, Vector3<f64>) {
        if self.native.is_some() {
            let goal = self.goal(state, g, dt);
            let native = self.native.as_mut().expect("checked");
            let Some((goal, f)) = goal else {
                native.stop();
                return (0.0, Vector3::zeros());
            };
            return native.step(&self.params, goal, f / self.airframe.max_thrust, &state.R, &state.Omega, dt);
        }
        let (f, M) = self.demand(state, g, dt);
        let tau = self.airframe.motor_tau;
        let k = if tau > 0.0 { 1.0 - (-dt / tau).exp() } else { 1.0 };
        let (mf, mM) = self.motors.get_or_insert((f, M));
        *mf += (f - *mf) * k;
        *mM += (M - *mM) * k;
        (*mf, *mM)
    }

    /// What the geometric loop asks of the motors.
    fn demand(&mut self, state: &VehicleState, g: f64, dt: f64) -> (f64, Vector3<f64>) {
        let Some((goal, f)) = self.goal(state, g, dt) else { return (0.0, Vector3::zeros()) };
        let a = self.airframe;
        let M = match goal {
            Goal::Rates(w) => {
                // Rate loop: M = −k_Ω (Ω − Ω_c) + Ω × JΩ.
                let (_, k_W) = a.attitude.gains(&a.J);
                -(state.Omega - w) * k_W + state.Omega.cross(&(a.J * state.Omega))
            }
            Goal::Attitude(R_c) => a.attitude.moment(&a.J, &state.R, &state.Omega, &R_c),
        };
        let limit = MOMENT_LIMIT_PER_INERTIA * a.J.trace() / 3.0;
        self.moment_limited = M.iter().any(|m| m.abs() > limit);
        (f, M.map(|m| m.clamp(-limit, limit)))
    }

    /// What the loops track and the thrust \[N\] they ask for (None: disarmed).
    fn goal(&mut self, state: &VehicleState, g: f64, dt: f64) -> Option<(Goal, f64)> {
        if !self.armed {
            return None;
        }
        let a = self.airframe;
        let (R_c, f) = match (self.mode, self.setpoint) {
            (Mode::Offboard, Some(Setpoint::Rates(w, thrust))) => {
                let f = (thrust * a.max_thrust).clamp(0.0, a.max_thrust);
                self.applied = Some((state.R, f / a.max_thrust));
                return Some((Goal::Rates(w), f));
            }
            (Mode::Offboard, Some(Setpoint::Attitude(R, thrust))) => (R, thrust * a.max_thrust),
            (Mode::Offboard, Some(Setpoint::Climb(R, rate))) => {
                // ArduPilot's climb-rate thrust: a vertical speed loop on the vehicle's own
                // mass, whatever hangs below it.
                let (_, kd, _) = HOLD_GAINS;
                let up = (state.R * Vector3::z()).z.max(0.2);
                (R, a.mass * (g + kd * (rate - state.v.z)) / up)
            }
            _ => {
                // Position hold, of a target that climbs at TAKEOFF_SPEED in a take-off and
                // descends at LAND_SPEED over its spot in a landing.
                let (kp, kd, ki) = HOLD_GAINS;
                let climbing = match self.mode {
                    Mode::Takeoff { z } if self.hold.z < z => TAKEOFF_SPEED,
                    Mode::Land => -LAND_SPEED,
                    _ => 0.0,
                };
                let target_v = Vector3::new(0.0, 0.0, climbing);
                let e_x = state.x - self.hold;
                self.integral += e_x * dt;
                let limit = HOLD_INTEGRAL_LIMIT / ki;
                self.integral = self.integral.map(|c| c.clamp(-limit, limit));
                let F = (Vector3::z() * g - e_x * kp - (state.v - target_v) * kd - self.integral * ki) * a.mass;
                let R = attitude_from_thrust(&F, 0.0).unwrap_or_else(Matrix3::identity);
                (R, F.dot(&(state.R * Vector3::z())).clamp(0.0, a.max_thrust))
            }
        };
        let f = f.clamp(0.0, a.max_thrust);
        self.applied = Some((R_c, f / a.max_thrust));
        Some((Goal::Attitude(R_c), f))
    }
}
