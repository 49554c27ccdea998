//! The emulated fleet: the hose-and-team plant with one PX4-like autopilot per quadrotor,
//! stepped at the plant rate, and the MAVLink traffic each vehicle exchanges. Pure: the UDP
//! runner feeds it messages and sends what it returns.
#![allow(non_snake_case)]

use std::collections::VecDeque;

use mavlink::dialects::common::MavMessage;
use nalgebra::Vector3;

use super::autopilot::{Airframe, Autopilot, VehicleState};
use super::status::{attitude_target_echo, battery_status, global_position, sys_status};
use crate::estimate::telemetry::TelemetryConfig;
use crate::link::codec::{attitude_quaternion, highres_imu, local_position};
use crate::math::{rng::Rng, so3};
use crate::model::{
    Accelerations, ChainDynamics, Dynamics, Inputs, Solve, State, SystemParams, point_accelerations, point_forces,
};
use crate::sim::Rkmk4;

/// Telemetry rates \[Hz\] (PX4's onboard link defaults).
pub const ATTITUDE_RATE: f64 = 50.0;
/// LOCAL_POSITION_NED rate \[Hz\].
pub const POSITION_RATE: f64 = 50.0;
/// HIGHRES_IMU rate \[Hz\].
pub const IMU_RATE: f64 = 50.0;
/// HEARTBEAT, SYS_STATUS, BATTERY_STATUS rate \[Hz\].
pub const HEARTBEAT_RATE: f64 = 1.0;
/// GLOBAL_POSITION_INT rate \[Hz\].
pub const GLOBAL_POSITION_RATE: f64 = 10.0;
/// ATTITUDE_TARGET rate \[Hz\] (while tracking an attitude setpoint).
pub const ATTITUDE_TARGET_RATE: f64 = 50.0;
/// The home of the local frame (PX4 SITL's default): latitude, longitude \[deg\], altitude
/// AMSL \[m\].
pub const HOME: (f64, f64, f64) = (47.397_742, 8.545_594, 488.0);

/// The fleet and its plant.
pub struct Fleet {
    p: SystemParams,
    state: State,
    t: f64,
    autopilots: Vec<Autopilot>,
    integrator: Rkmk4<ChainDynamics>,
    inputs: Inputs,
    /// Per vehicle, per stream: next send time.
    next: Vec<[f64; 8]>,
    /// Sensor noise, loss and latency of the telemetry (none by default).
    sensors: Option<(TelemetryConfig, Rng)>,
    /// Messages waiting out their latency: (due time, vehicle, message).
    in_flight: VecDeque<(f64, usize, MavMessage)>,
    /// Messages to the vehicles waiting out the same latency: (due, vehicle, sender, message).
    uplink: VecDeque<(f64, usize, (u8, u8), MavMessage)>,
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
                let airframe = Airframe { mass: q.mass, J: q.J, max_thrust: thrust_factor * q.mass * p.g() };
                Autopilot::flying(first_sysid + j as u8, airframe, x[q.index])
            })
            .collect();
        Self {
            integrator: Rkmk4::new(p, ChainDynamics::new()),
            inputs: Inputs::zeros(p.n_q()),
            next: vec![[0.0; 8]; p.n_q()],
            sensors: None,
            in_flight: VecDeque::new(),
            uplink: VecDeque::new(),
            p: p.clone(),
            state: initial,
            t: 0.0,
            autopilots,
        }
    }

    /// Makes the telemetry imperfect as `cfg` says: seeded Gaussian noise on positions,
    /// velocities, attitudes, rates and the accelerometer; each message lost with
    /// probability `loss`; every message delivered `latency` late, in both directions (a
    /// radio link's delay is symmetric, which is what TIMESYNC's offset estimate assumes).
    pub fn set_sensors(&mut self, cfg: TelemetryConfig) {
        let rng = Rng::new(cfg.seed);
        self.sensors = Some((cfg, rng));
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

    /// A message for vehicle `j` from `from`. Without latency it is handled now and its
    /// replies returned; with latency it reaches the vehicle that much later and its replies
    /// come back, as late again, among the [`Self::telemetry`].
    pub fn receive(&mut self, j: usize, from: (u8, u8), msg: &MavMessage) -> Vec<MavMessage> {
        if j >= self.autopilots.len() {
            return vec![];
        }
        let latency = self.latency();
        if latency > 0.0 {
            self.uplink.push_back((self.t + latency, j, from, msg.clone()));
            return vec![];
        }
        let s = self.vehicle(j);
        self.autopilots[j].handle(self.t, from, msg, &s)
    }

    /// Hands the vehicles the messages whose latency has passed; queues their replies.
    fn deliver_uplink(&mut self) {
        let latency = self.latency();
        while self.uplink.front().is_some_and(|(due, ..)| *due <= self.t + 1e-9) {
            let (_, j, from, msg) = self.uplink.pop_front().expect("checked");
            let s = self.vehicle(j);
            for reply in self.autopilots[j].handle(self.t, from, &msg, &s) {
                self.in_flight.push_back((self.t + latency, j, reply));
            }
        }
    }

    /// Steps the plant by `dt` with every autopilot's loops (the hose weighs on the vehicles;
    /// the autopilots do not know it, as on real vehicles). Returns false if the plant
    /// became singular (the state is then left as it was).
    pub fn step(&mut self, dt: f64) -> bool {
        self.deliver_uplink();
        for j in 0..self.autopilots.len() {
            let s = self.vehicle(j);
            self.autopilots[j].tick(self.t, &s);
            let (f, M) = self.autopilots[j].control(&s, self.p.g(), dt);
            self.autopilots[j].battery.draw(f, dt);
            self.inputs.f[j] = f;
            self.inputs.M[j] = M;
        }
        let ok = self.integrator.step(&self.p, &mut self.state, &self.inputs, &[], dt) == Solve::Solved;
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
            let rates = [
                HEARTBEAT_RATE,
                ATTITUDE_RATE,
                POSITION_RATE,
                IMU_RATE,
                HEARTBEAT_RATE,
                HEARTBEAT_RATE,
                GLOBAL_POSITION_RATE,
                ATTITUDE_TARGET_RATE,
            ];
            for (s, rate) in rates.iter().enumerate() {
                if t + 1e-9 < self.next[j][s] {
                    continue;
                }
                self.next[j][s] += 1.0 / rate;
                let v = self.vehicle(j);
                let noisy = self.sensors.as_mut().map(|(cfg, rng)| {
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
                let msg = match s {
                    0 => self.autopilots[j].heartbeat(),
                    1 => attitude_quaternion(t, &R, &Omega),
                    2 => local_position(t, &(v.x + dx), &(v.v + dv)),
                    3 => {
                        let a: &Vec<Vector3<f64>> = accel.get_or_insert_with(|| self.point_accelerations());
                        let k = self.p.quads()[j].index;
                        let f = v.R.transpose() * (a[k] + Vector3::z() * self.p.g());
                        highres_imu(t, &(f + df), &Omega)
                    }
                    4 => sys_status(&self.autopilots[j].battery),
                    5 => battery_status(&self.autopilots[j].battery),
                    6 => global_position(t, &v.x, &v.v, &v.R),
                    _ => match self.autopilots[j].attitude_setpoint() {
                        Some((R, thrust)) => attitude_target_echo(t, &R, thrust),
                        None => continue,
                    },
                };
                let latency = self.latency();
                self.in_flight.push_back((t + latency, j, msg));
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
        point_forces(&self.p, &self.state, &self.inputs, &[], &mut u);
        let mut acc = Accelerations::zeros(&self.p);
        let _ = ChainDynamics::new().accelerations(&self.p, &self.state, &u, &self.inputs.M, &mut acc);
        point_accelerations(&self.p, &self.state, &acc)
    }
}
