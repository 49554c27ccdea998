//! The emulated fleet: the hose-and-team plant with one PX4-like autopilot per quadrotor,
//! stepped at the plant rate, and the MAVLink traffic each vehicle exchanges. Pure: the UDP
//! runner feeds it messages and sends what it returns.
#![allow(non_snake_case)]

use std::collections::VecDeque;

use mavlink::dialects::common::{MavCmd, MavMessage};
use nalgebra::Vector3;

use super::autopilot::{Airframe, Autopilot, VehicleState, ack};
use super::faults::{Faults, VehicleClock};
use super::status::{attitude_target_echo, battery_status, global_position, sys_status};
use super::streams::{Schedule, Stream};
use crate::estimate::telemetry::TelemetryConfig;
use crate::link::codec::{attitude_quaternion, highres_imu, local_position, odometry};
use crate::math::{rng::Rng, so3};
use crate::model::{
    Accelerations, ChainDynamics, Dynamics, Inputs, Solve, State, SystemParams, point_accelerations, point_forces,
};
use crate::sim::{DEFAULT_HOSE_DAMPING, Environment, Ground, HoseDamping, Rkmk4, lying_on_ground};

pub use super::status::HOME;

/// The fleet and its plant.
pub struct Fleet {
    p: SystemParams,
    state: State,
    t: f64,
    autopilots: Vec<Autopilot>,
    integrator: Rkmk4<ChainDynamics>,
    inputs: Inputs,
    /// Per vehicle: what it streams and when.
    schedules: Vec<Schedule>,
    /// Sensor noise, loss and latency of the telemetry (none by default).
    sensors: Option<(TelemetryConfig, Rng)>,
    /// Messages waiting out their latency: (due time, vehicle, message).
    in_flight: VecDeque<(f64, usize, MavMessage)>,
    /// Messages to the vehicles waiting out the same latency: (due, vehicle, sender, message).
    uplink: VecDeque<(f64, usize, (u8, u8), MavMessage)>,
    /// The ground, if there is one under the team.
    ground: Option<Ground>,
    /// Contact forces of the ground on the points (scratch).
    contact: Vec<Vector3<f64>>,
    /// The hose's internal damping (none: the paper's undamped chain).
    damping: Option<HoseDamping>,
    /// Injected faults (none by default).
    faults: Faults,
    /// Per reboot of `faults`: whether it has happened.
    rebooted: Vec<bool>,
    /// Draws the latency jitter.
    jitter_rng: Rng,
    /// Wind, drag, bending and filling (none by default).
    environment: Environment,
    /// The dry plant a filling hose scales (set with the environment).
    dry: Option<SystemParams>,
    /// The forces on the points that an accelerometer feels (all but the ground's; scratch).
    felt: Vec<Vector3<f64>>,
}

impl Fleet {
    /// A fleet flying `p` from `initial`, every vehicle armed and holding its position (the
    /// emulator starts in the air: ground contact and take-off are not modelled yet); vehicle
    /// j gets system id `first_sysid + j` and `thrust_factor × m_Q g` at full throttle.
    pub fn new(p: &SystemParams, initial: State, first_sysid: u8, thrust_factor: f64) -> Self {
        let x = initial.positions(p);
        let autopilots = p
            .quads()
            .iter()
            .enumerate()
            .map(|(j, q)| {
                let airframe = Airframe::new(q.mass, q.J, thrust_factor * q.mass * p.g());
                let mut a = Autopilot::flying(first_sysid + j as u8, airframe, x[q.index]);
                a.learn_hover(p.g());
                a
            })
            .collect();
        Self {
            integrator: Rkmk4::new(p, ChainDynamics::new()),
            inputs: Inputs::zeros(p.n_q()),
            schedules: vec![Schedule::default(); p.n_q()],
            sensors: None,
            in_flight: VecDeque::new(),
            uplink: VecDeque::new(),
            ground: None,
            contact: Vec::new(),
            damping: Some(HoseDamping { rate: DEFAULT_HOSE_DAMPING }),
            faults: Faults::default(),
            rebooted: Vec::new(),
            jitter_rng: Rng::new(0x5eed_f417),
            environment: Environment::default(),
            dry: None,
            felt: Vec::new(),
            p: p.clone(),
            state: initial,
            t: 0.0,
            autopilots,
        }
    }

    /// A fleet on the ground at height `ground`: the hose lying flat under the vehicles of
    /// `hanging` (its spans' hanging shapes laid down), every vehicle disarmed and level.
    pub fn on_ground(p: &SystemParams, hanging: &State, ground: f64, first_sysid: u8, thrust_factor: f64) -> Self {
        let start = lying_on_ground(p, hanging, ground);
        let mut fleet = Self::new(p, start, first_sysid, thrust_factor);
        for a in &mut fleet.autopilots {
            a.disarm();
        }
        fleet.ground = Some(Ground::at(ground));
        fleet
    }

    /// Every vehicle speaks `profile`'s protocol, with its default parameters and then
    /// `params` set (names not of that profile are skipped: the configuration checks them).
    pub fn set_profile(
        &mut self,
        profile: crate::link::profile::Profile,
        params: &std::collections::BTreeMap<String, f64>,
    ) {
        let g = self.p.g();
        for a in &mut self.autopilots {
            a.set_profile(profile);
            for (name, value) in params {
                a.params_mut().set(name, *value);
            }
            learn_hover_unless_given(a, g, params);
        }
    }

    /// Vehicle `j` speaks `profile` and flies `loops` on `airframe`, with its profile's
    /// default parameters and then `params` (names not of that profile are skipped).
    pub fn set_vehicle(
        &mut self,
        j: usize,
        profile: crate::link::profile::Profile,
        loops: super::onboard::Loops,
        airframe: Airframe,
        params: &std::collections::BTreeMap<String, f64>,
    ) {
        let Some(a) = self.autopilots.get_mut(j) else { return };
        a.set_profile(profile);
        for (name, value) in params {
            a.params_mut().set(name, *value);
        }
        a.set_airframe(airframe);
        a.set_loops(loops);
        learn_hover_unless_given(a, self.p.g(), params);
    }

    /// Every vehicle flies `loops` (the geometric loop, or its profile's own), its hover
    /// thrust learnt on them (call it before [`Self::set_profile`], whose parameters then
    /// win).
    pub fn set_loops(&mut self, loops: super::onboard::Loops) {
        let g = self.p.g();
        for a in &mut self.autopilots {
            a.set_loops(loops);
            a.learn_hover(g);
        }
    }

    /// Puts `ground` under the team (contact and friction on every point).
    pub fn set_ground(&mut self, ground: Ground) {
        self.ground = Some(ground);
    }

    /// The hose's internal damping (default [`DEFAULT_HOSE_DAMPING`]; `None`: undamped, as
    /// the paper's model).
    pub fn set_hose_damping(&mut self, damping: Option<HoseDamping>) {
        self.damping = damping;
    }

    /// Every vehicle's motor time constant \[s\] (default [`DEFAULT_MOTOR_TAU`]).
    pub fn set_motor_tau(&mut self, tau: f64) {
        self.autopilots.iter_mut().for_each(|a| a.set_motor_tau(tau));
    }

    /// Injects `faults` (replacing any before).
    pub fn set_faults(&mut self, faults: Faults) {
        self.rebooted = vec![false; faults.reboots.len()];
        self.faults = faults;
    }

    /// The air and the hose's unmodelled physics (replacing any before): wind and drag,
    /// bending, water filling the hose from the plant's present masses.
    pub fn set_environment(&mut self, environment: Environment) {
        self.dry = environment.filling.map(|_| self.p.clone());
        self.environment = environment;
    }

    /// The faults injected.
    pub fn faults(&self) -> &Faults {
        &self.faults
    }

    /// The ground, if any.
    pub fn ground(&self) -> Option<&Ground> {
        self.ground.as_ref()
    }

    /// Makes the telemetry imperfect as `cfg` says: seeded Gaussian noise on positions,
    /// velocities, attitudes, rates and the accelerometer; each message lost with
    /// probability `loss`; every message delivered `latency` late, in both directions (a
    /// radio link's delay is symmetric, which is what TIMESYNC's offset estimate assumes).
    pub fn set_sensors(&mut self, cfg: TelemetryConfig) {
        let rng = Rng::new(cfg.seed);
        self.sensors = Some((cfg, rng));
    }

    /// Every vehicle's attitude loop tuned as `servo`.
    pub fn set_attitude_servo(&mut self, servo: crate::estimate::AttitudeServo) {
        for a in &mut self.autopilots {
            a.set_attitude_servo(servo);
        }
    }

    /// Simulated time \[s\].
    pub fn time(&self) -> f64 {
        self.t
    }
    /// The plant's state.
    pub fn state(&self) -> &State {
        &self.state
    }
    /// The autopilots.
    pub fn autopilots(&self) -> &[Autopilot] {
        &self.autopilots
    }

    fn vehicle(&self, j: usize) -> VehicleState {
        let k = self.p.quads()[j].index;
        let (x, v) = (self.state.positions(&self.p), self.state.velocities(&self.p));
        VehicleState { x: x[k], v: v[k], R: self.state.R[j], Omega: self.state.Omega[j] }
    }

    fn latency(&self) -> f64 {
        self.sensors.as_ref().map_or(0.0, |(cfg, _)| cfg.latency)
    }

    /// One message's latency: the configured one plus its jitter.
    fn draw_latency(&mut self) -> f64 {
        let jitter = if self.faults.jitter > 0.0 { self.faults.jitter * self.jitter_rng.uniform() } else { 0.0 };
        self.latency() + jitter
    }

    /// Queues a message due at `due`, keeping the queue in time order (jitter lets a later
    /// message overtake an earlier one).
    fn queue_downlink(&mut self, due: f64, j: usize, msg: MavMessage) {
        let at = self.in_flight.partition_point(|(d, _, _)| *d <= due);
        self.in_flight.insert(at, (due, j, msg));
    }

    /// A message for vehicle `j` from `from`. Without latency it is handled now and its
    /// replies returned; with latency it reaches the vehicle that much later and its replies
    /// come back, as late again, among the [`Self::telemetry`].
    pub fn receive(&mut self, j: usize, from: (u8, u8), msg: &MavMessage) -> Vec<MavMessage> {
        if j >= self.autopilots.len() {
            return vec![];
        }
        if self.faults.down(j, self.t) {
            return vec![];
        }
        let latency = self.draw_latency();
        if latency > 0.0 {
            let due = self.t + latency;
            let at = self.uplink.partition_point(|(d, ..)| *d <= due);
            self.uplink.insert(at, (due, j, from, msg.clone()));
            return vec![];
        }
        self.handle(j, from, msg)
    }

    /// Vehicle `j` handles `msg`: stream commands here (the fleet owns the schedules), the
    /// rest by its autopilot.
    fn handle(&mut self, j: usize, from: (u8, u8), msg: &MavMessage) -> Vec<MavMessage> {
        if let MavMessage::COMMAND_LONG(c) = msg {
            let sysid = self.autopilots[j].sysid();
            if c.target_system == sysid || c.target_system == 0 {
                let result = match c.command {
                    MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
                        Some(self.schedules[j].set_interval(c.param1, c.param2, self.t))
                    }
                    MavCmd::MAV_CMD_REQUEST_MESSAGE => Some(self.schedules[j].request(c.param1)),
                    _ => None,
                };
                if let Some(r) = result {
                    return vec![ack(c.command, r, from)];
                }
            }
        }
        let s = self.vehicle(j);
        let mut replies = self.autopilots[j].handle(self.t, from, msg, &s);
        // TIMESYNC answers carry the vehicle's own clock.
        for r in &mut replies {
            if let MavMessage::TIMESYNC(ts) = r {
                ts.tc1 = (self.faults.clock(j, self.t) * 1e9) as i64;
            }
        }
        replies
    }

    /// Hands the vehicles the messages whose latency has passed; queues their replies.
    fn deliver_uplink(&mut self) {
        while self.uplink.front().is_some_and(|(due, ..)| *due <= self.t + 1e-9) {
            let (_, j, from, msg) = self.uplink.pop_front().expect("checked");
            if self.faults.down(j, self.t) {
                continue;
            }
            for reply in self.handle(j, from, &msg) {
                let due = self.t + self.draw_latency();
                self.queue_downlink(due, j, reply);
            }
        }
    }

    /// Starts the reboots due by now: the vehicle's autopilot fresh (disarmed, motors
    /// stopped), its clock from zero, its streams at their defaults.
    fn start_reboots(&mut self) {
        for (k, r) in self.faults.reboots.clone().iter().enumerate() {
            if self.rebooted[k] || self.t < r.at || r.vehicle >= self.autopilots.len() {
                continue;
            }
            self.rebooted[k] = true;
            let position = self.vehicle(r.vehicle).x;
            self.autopilots[r.vehicle] = self.autopilots[r.vehicle].rebooted(position);
            self.schedules[r.vehicle] = Schedule::default();
            let n = self.autopilots.len();
            if self.faults.clocks.len() < n {
                self.faults.clocks.resize(n, VehicleClock::default());
            }
            self.faults.clocks[r.vehicle] = VehicleClock { boot: r.at, ..self.faults.clocks[r.vehicle] };
            self.in_flight.retain(|(_, j, _)| *j != r.vehicle);
            self.uplink.retain(|(_, j, ..)| *j != r.vehicle);
        }
    }

    /// Steps the plant by `dt` with every autopilot's loops (the hose weighs on the vehicles;
    /// the autopilots do not know it, as on real vehicles). Returns false if the plant
    /// became singular (the state is then left as it was).
    pub fn step(&mut self, dt: f64) -> bool {
        self.start_reboots();
        self.deliver_uplink();
        for j in 0..self.autopilots.len() {
            let s = self.vehicle(j);
            self.autopilots[j].tick(self.t, &s);
            let (f, M) = self.autopilots[j].control(&s, self.p.g(), dt);
            self.autopilots[j].battery.draw(f, dt);
            self.inputs.f[j] = f * self.faults.thrust_scale(j);
            self.inputs.M[j] = M;
        }
        if let (Some(filling), Some(dry)) = (self.environment.filling, &self.dry) {
            let scale = filling.scale_at(self.t);
            if (self.p.hose_masses()[0] / dry.hose_masses()[0] - scale).abs() > 1e-4 {
                self.p = dry.scaled(scale, 1.0);
            }
        }
        self.felt.clear();
        self.felt.resize(self.p.n() + 1, Vector3::zeros());
        if let Some(d) = &self.damping {
            d.add_forces(&self.p, &self.state, &mut self.felt);
        }
        self.environment.add_forces(&self.p, &self.state, self.t, &mut self.felt);
        let wind = self.faults.wind(self.t);
        for (f, m) in self.felt.iter_mut().zip(self.p.m_bar()) {
            *f += wind * *m;
        }
        match &self.ground {
            Some(g) => g.forces(&self.p, &self.state, &mut self.contact),
            None => self.contact.clear(),
        }
        if self.contact.len() <= self.p.n() {
            self.contact.resize(self.p.n() + 1, Vector3::zeros());
        }
        for (c, f) in self.contact.iter_mut().zip(&self.felt) {
            *c += f;
        }
        let ok = self.integrator.step(&self.p, &mut self.state, &self.inputs, &self.contact, dt) == Solve::Solved;
        if ok {
            self.t += dt;
        }
        ok
    }

    /// Telemetry due at the current time, per vehicle (HEARTBEAT, ATTITUDE_QUATERNION,
    /// LOCAL_POSITION_NED, HIGHRES_IMU at their rates).
    pub fn telemetry(&mut self) -> Vec<(usize, MavMessage)> {
        let t = self.t;
        let mut out = Vec::new();
        let mut accel = None;
        for j in 0..self.autopilots.len() {
            if self.faults.down(j, t) {
                continue;
            }
            let tv = self.faults.clock(j, t);
            for stream in self.schedules[j].due(t) {
                let v = self.vehicle(j);
                // ATTITUDE is for ground stations' displays: it draws no random numbers, so
                // the noise and loss of the streams the service estimates from stay as they
                // were without it (measured: one seed of tests/faults.rs's 20 %-weaker row
                // goes from 0.041 m to 0.313 m with 5 filter resets when it draws).
                let display = stream == Stream::AttitudeEuler;
                let noisy = self.sensors.as_mut().filter(|_| !display).map(|(cfg, rng)| {
                    let n = cfg.noise;
                    let (dx, dv, dr, dw, df) = (
                        rng.normal3(n.position),
                        rng.normal3(n.velocity),
                        rng.normal3(n.attitude),
                        rng.normal3(n.body_rates),
                        rng.normal3(n.specific_force),
                    );
                    (dx, dv, dr, dw, df, rng.uniform() < cfg.loss)
                });
                let (dx, dv, dr, dw, df, lost) = noisy.unwrap_or_default();
                if lost {
                    continue;
                }
                let (R, Omega) = (v.R * so3::exp(&dr), v.Omega + dw);
                let msg = match stream {
                    Stream::Heartbeat => self.autopilots[j].heartbeat(),
                    Stream::Attitude => attitude_quaternion(tv, &R, &Omega),
                    Stream::LocalPosition => local_position(tv, &(v.x + dx), &(v.v + dv)),
                    Stream::Imu => {
                        let a: &Vec<Vector3<f64>> = accel.get_or_insert_with(|| self.point_accelerations());
                        let k = self.p.quads()[j].index;
                        let f = v.R.transpose() * (a[k] + Vector3::z() * self.p.g());
                        highres_imu(tv, &(f + df), &Omega)
                    }
                    Stream::SysStatus => sys_status(&self.autopilots[j].battery),
                    Stream::Battery => battery_status(&self.autopilots[j].battery),
                    Stream::GlobalPosition => global_position(tv, &v.x, &v.v, &v.R),
                    Stream::AttitudeTarget => match self.autopilots[j].attitude_setpoint() {
                        Some((R, thrust)) => attitude_target_echo(tv, &R, thrust),
                        None => continue,
                    },
                    Stream::Odometry => odometry(tv, &(v.x + dx), &(v.v + dv), &R, &Omega),
                    Stream::AttitudeEuler => crate::link::vehicle_messages::attitude_euler(tv, &R, &Omega),
                };
                let due = if display { t } else { t + self.draw_latency() };
                self.queue_downlink(due, j, msg);
            }
        }
        while self.in_flight.front().is_some_and(|(due, _, _)| *due <= t + 1e-9) {
            let (_, j, msg) = self.in_flight.pop_front().expect("checked");
            out.push((j, msg));
        }
        out
    }

    fn point_accelerations(&self) -> Vec<Vector3<f64>> {
        let mut u = vec![Vector3::zeros(); self.p.n() + 1];
        // The accelerometer feels drag, gusts and the hose's internal forces (not the
        // ground's contact: on the ground the emulated IMU keeps reading as in flight).
        point_forces(&self.p, &self.state, &self.inputs, &self.felt, &mut u);
        let mut acc = Accelerations::zeros(&self.p);
        let _ = ChainDynamics::new().accelerations(&self.p, &self.state, &u, &self.inputs.M, &mut acc);
        point_accelerations(&self.p, &self.state, &acc)
    }
}

/// Sets `a`'s hover-thrust parameter to what it would have learnt, unless `params` (the
/// configuration) gives it.
fn learn_hover_unless_given(a: &mut Autopilot, g: f64, params: &std::collections::BTreeMap<String, f64>) {
    if !params.contains_key(a.profile().hover_thrust_param()) {
        a.learn_hover(g);
    }
}
