//! A simple battery for the emulated vehicles: power from thrust by momentum theory
//! (P ∝ f^{3/2}), a linear open-circuit voltage over the state of charge and an internal
//! resistance. Enough for SYS_STATUS / BATTERY_STATUS to move as a real pack does.

/// 4S LiPo full and empty open-circuit voltages \[V\].
pub const V_FULL: f64 = 16.8;
/// Empty.
pub const V_EMPTY: f64 = 13.2;
/// Internal resistance \[Ω\].
pub const R_INTERNAL: f64 = 0.02;
/// Electrical power at thrust f: P = POWER_COEFF × f^{3/2} \[W/N^{3/2}\] (≈ 150 W at the
/// paper's 0.85 kg hover).
pub const POWER_COEFF: f64 = 6.2;
/// Avionics draw \[W\].
pub const IDLE_POWER: f64 = 5.0;

/// A battery pack.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Battery {
    /// Capacity \[mAh\].
    pub capacity_mah: f64,
    /// Charge used \[mAh\].
    pub used_mah: f64,
    /// Last current \[A\].
    pub current: f64,
}

impl Battery {
    /// A full pack of `capacity_mah`.
    pub fn full(capacity_mah: f64) -> Self {
        Self { capacity_mah, used_mah: 0.0, current: 0.0 }
    }
    /// Remaining charge fraction in [0, 1].
    pub fn remaining(&self) -> f64 {
        (1.0 - self.used_mah / self.capacity_mah).clamp(0.0, 1.0)
    }
    /// Terminal voltage under the last current \[V\].
    pub fn voltage(&self) -> f64 {
        V_EMPTY + (V_FULL - V_EMPTY) * self.remaining() - R_INTERNAL * self.current
    }
    /// Draws the power for total thrust `f` \[N\] over `dt` \[s\].
    pub fn draw(&mut self, f: f64, dt: f64) {
        let power = IDLE_POWER + POWER_COEFF * f.max(0.0).powf(1.5);
        self.current = power / self.voltage().max(1.0);
        self.used_mah += self.current * dt / 3.6;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hovering_drains_the_pack_at_a_plausible_rate() {
        let mut b = Battery::full(5000.0);
        for _ in 0..60_000 {
            b.draw(8.34, 1e-2); // 10 minutes of hover
        }
        // ~155 W at ~15 V ≈ 10 A: 10 minutes use about a third of 5 Ah.
        assert!(b.remaining() > 0.55 && b.remaining() < 0.75, "{}", b.remaining());
        assert!(b.voltage() < V_FULL && b.voltage() > V_EMPTY);
    }
}
