//! Faults the emulated fleet can be told to have, for scripted robustness tests: vehicles
//! weaker than modelled, clocks skewed between vehicles, wind gusts on hose and quadrotors,
//! jitter on the link's latency, a vehicle rebooting mid-flight. (Packet loss and latency are
//! the telemetry's own settings; a hose heavier than configured is a plant built from other
//! parameters than the service's.) Pure: time is an argument.

use nalgebra::Vector3;

/// A wind gust: a disturbance acceleration on every point of hose and team (the force on a
/// point is its lumped mass times it), rising and falling as ½(1 − cos) over `duration`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gust {
    /// When it starts (plant time) \[s\].
    pub start: f64,
    /// How long it lasts \[s\].
    pub duration: f64,
    /// Its peak acceleration (model frame) \[m/s²\].
    pub peak: Vector3<f64>,
}

impl Gust {
    /// The gust's acceleration at time `t`.
    pub fn at(&self, t: f64) -> Vector3<f64> {
        let s = (t - self.start) / self.duration;
        if !(0.0..=1.0).contains(&s) || self.duration <= 0.0 {
            return Vector3::zeros();
        }
        self.peak * 0.5 * (1.0 - (2.0 * std::f64::consts::PI * s).cos())
    }
}

/// A vehicle's clock against plant time: vehicle = (t − boot) × (1 + drift) + offset.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct VehicleClock {
    /// Constant offset \[s\].
    pub offset: f64,
    /// Rate error (50e-6: 50 ppm fast).
    pub drift: f64,
    /// Plant time of its last boot \[s\] (a reboot sets it).
    pub boot: f64,
}

impl VehicleClock {
    /// The vehicle's time at plant time `t` (never negative: a clock starts at boot).
    pub fn at(&self, t: f64) -> f64 {
        ((t - self.boot) * (1.0 + self.drift) + self.offset).max(0.0)
    }
}

/// A reboot: vehicle `vehicle` goes silent at `at`, its motors stop, and after `down` it
/// comes back fresh (disarmed, its clock from zero, its streams at their defaults).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reboot {
    /// The vehicle (index).
    pub vehicle: usize,
    /// When \[s\].
    pub at: f64,
    /// How long it stays silent \[s\].
    pub down: f64,
}

/// Every fault of a fleet (none by default).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Faults {
    /// Per vehicle: the thrust it produces per unit the autopilot asks for (0.8: a vehicle
    /// 20 % weaker than modelled). Missing entries are 1.
    pub thrust_scale: Vec<f64>,
    /// Per vehicle: its clock. Missing entries: the plant's clock.
    pub clocks: Vec<VehicleClock>,
    /// Wind gusts.
    pub gusts: Vec<Gust>,
    /// Extra latency per message, uniform in [0, jitter], both ways (messages can then
    /// overtake one another, as on a radio link) \[s\].
    pub jitter: f64,
    /// Reboots.
    pub reboots: Vec<Reboot>,
}

impl Faults {
    /// The thrust factor of vehicle `j`.
    pub fn thrust_scale(&self, j: usize) -> f64 {
        self.thrust_scale.get(j).copied().unwrap_or(1.0)
    }

    /// Vehicle `j`'s clock at plant time `t`.
    pub fn clock(&self, j: usize, t: f64) -> f64 {
        self.clocks.get(j).map_or(t, |c| c.at(t))
    }

    /// The sum of the gusts' accelerations at `t`.
    pub fn wind(&self, t: f64) -> Vector3<f64> {
        self.gusts.iter().map(|g| g.at(t)).sum()
    }

    /// Whether vehicle `j` is rebooting (silent, motors off) at `t`.
    pub fn down(&self, j: usize, t: f64) -> bool {
        self.reboots.iter().any(|r| r.vehicle == j && t >= r.at && t < r.at + r.down)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gusts_rise_and_fall_and_clocks_skew() {
        let g = Gust { start: 2.0, duration: 4.0, peak: Vector3::new(3.0, 0.0, 0.0) };
        assert_eq!(g.at(1.9), Vector3::zeros());
        assert!((g.at(4.0).x - 3.0).abs() < 1e-12, "peak at the middle");
        assert!(g.at(6.0).norm() < 1e-12 && g.at(6.1).norm() == 0.0);
        let c = VehicleClock { offset: 3.0, drift: 1e-4, boot: 0.0 };
        assert!((c.at(100.0) - 103.01).abs() < 1e-9);
        let rebooted = VehicleClock { boot: 50.0, ..Default::default() };
        assert_eq!(rebooted.at(49.0), 0.0);
        assert!((rebooted.at(52.5) - 2.5).abs() < 1e-12);
        let f = Faults { reboots: vec![Reboot { vehicle: 1, at: 5.0, down: 2.0 }], ..Default::default() };
        assert!(!f.down(1, 4.9) && f.down(1, 5.0) && f.down(1, 6.9) && !f.down(1, 7.0) && !f.down(0, 6.0));
        assert_eq!((f.thrust_scale(3), f.clock(0, 7.5)), (1.0, 7.5));
    }
}
