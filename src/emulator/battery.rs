//! A simple battery for the emulated vehicles: power from thrust by momentum theory
//! (P ∝ f^{3/2}), a linear open-circuit voltage over the state of charge and an internal
//! resistance. Enough for SYS_STATUS / BATTERY_STATUS to move as a real pack does.
//!
//! The pack and the rotors are sized for the airframe ([`Battery::for_airframe`]): a
//! heavy-lift vehicle has larger rotors (the same disk loading, so the power per newton of
//! thrust falls as 1/√mass) and a bigger pack of more cells (the same hover time on its own
//! weight as the paper's 0.85 kg vehicle on its 5 Ah 4S pack).

/// LiPo cell full and empty open-circuit voltages \[V\].
pub const CELL_FULL: f64 = 4.2;
/// Empty.
pub const CELL_EMPTY: f64 = 3.3;
/// Internal resistance per cell \[Ω\].
pub const R_CELL: f64 = 0.005;
/// Electrical power at thrust f of the reference airframe: P = POWER_COEFF × f^{3/2}
/// \[W/N^{3/2}\] (≈ 150 W at the paper's 0.85 kg hover).
pub const POWER_COEFF: f64 = 6.2;
/// The reference airframe's mass \[kg\] (the paper's vehicle).
pub const REFERENCE_MASS: f64 = 0.85;
/// The reference pack: capacity \[mAh\] and cells.
pub const REFERENCE_PACK: (f64, u32) = (5000.0, 4);
/// Avionics draw \[W\].
pub const IDLE_POWER: f64 = 5.0;

/// A battery pack.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Battery {
    /// Capacity \[mAh\].
    pub capacity_mah: f64,
    /// Cells in series.
    pub cells: u32,
    /// Rotor power coefficient: P = power_coeff × f^{3/2} \[W/N^{3/2}\].
    pub power_coeff: f64,
    /// Charge used \[mAh\].
    pub used_mah: f64,
    /// Last current \[A\].
    pub current: f64,
}

impl Battery {
    /// A full 4S pack of `capacity_mah` on the reference airframe's rotors.
    pub fn full(capacity_mah: f64) -> Self {
        Self { capacity_mah, cells: REFERENCE_PACK.1, power_coeff: POWER_COEFF, used_mah: 0.0, current: 0.0 }
    }

    /// The full pack and rotors of an airframe of `mass` \[kg\]: rotor disk area in
    /// proportion to the mass (power coefficient × √(m_ref / m)); 4 cells up to 2 kg, 6 up
    /// to 5 kg, 12 above; the capacity giving the reference's hover energy per kilogram of
    /// hover power. A 10 kg vehicle: 1.81 W/N^{3/2}, 12S, 19.6 Ah.
    pub fn for_airframe(mass: f64) -> Self {
        let mass = if mass.is_finite() && mass > 0.0 { mass } else { REFERENCE_MASS };
        let power_coeff = POWER_COEFF * (REFERENCE_MASS / mass).sqrt();
        let cells: u32 = if mass <= 2.0 {
            4
        } else if mass <= 5.0 {
            6
        } else {
            12
        };
        let hover = |k: f64, m: f64| k * (m * 9.81_f64).powf(1.5);
        let energy_ratio = hover(power_coeff, mass) / hover(POWER_COEFF, REFERENCE_MASS);
        let capacity_mah = REFERENCE_PACK.0 * energy_ratio * f64::from(REFERENCE_PACK.1) / f64::from(cells);
        Self { capacity_mah, cells, power_coeff, used_mah: 0.0, current: 0.0 }
    }
    /// Remaining charge fraction in [0, 1].
    pub fn remaining(&self) -> f64 {
        (1.0 - self.used_mah / self.capacity_mah).clamp(0.0, 1.0)
    }
    /// Terminal voltage under the last current \[V\].
    pub fn voltage(&self) -> f64 {
        let cells = f64::from(self.cells);
        cells * (CELL_EMPTY + (CELL_FULL - CELL_EMPTY) * self.remaining() - R_CELL * self.current)
    }
    /// Draws the power for total thrust `f` \[N\] over `dt` \[s\].
    pub fn draw(&mut self, f: f64, dt: f64) {
        let power = IDLE_POWER + self.power_coeff * f.max(0.0).powf(1.5);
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
        assert!(b.voltage() < 4.0 * CELL_FULL && b.voltage() > 4.0 * CELL_EMPTY);
    }

    #[test]
    fn a_heavy_lift_pack_hovers_its_own_weight_as_long_as_the_reference_and_drains_on_its_load() {
        let minutes_to = |mut b: Battery, f: f64, left: f64| -> f64 {
            let mut t = 0.0_f64;
            while b.remaining() > left && t < 7200.0 {
                b.draw(f, 0.1);
                t += 0.1;
            }
            t / 60.0
        };
        let reference = minutes_to(Battery::for_airframe(0.85), 0.85 * 9.81, 0.2);
        let heavy = Battery::for_airframe(10.0);
        assert_eq!(heavy.cells, 12);
        assert!((heavy.power_coeff - 1.808).abs() < 1e-3, "{}", heavy.power_coeff);
        let own = minutes_to(heavy, 10.0 * 9.81, 0.2);
        // Same energy per hover power; the 12S pack's lower current loses less in its
        // resistance, so within a few percent.
        assert!((own / reference - 1.0).abs() < 0.05, "{own} vs {reference} min");
        // Carrying its share of the 30 m hose (157 N, 1.6 × its weight) it lasts about
        // 1.6^{-3/2} ≈ 0.49 as long.
        let loaded = minutes_to(heavy, 157.0, 0.2);
        assert!((loaded / own - 0.49).abs() < 0.05, "{loaded} vs {own} min");
        // Half a minute of that hover leaves the pack almost full (the rehearsals fly for
        // about a minute).
        assert!(minutes_to(heavy, 157.0, 0.98) > 0.3);
        assert!(heavy.voltage() < 65.0, "SYS_STATUS carries mV in a u16");
    }
}
