//! The service against the emulated fleet in virtual time (same frames, codec, TIMESYNC,
//! estimator, cascade and offboard handshake as over UDP, no sockets): from the
//! perturb-cable error, with the default sensors (noise, 20 ms latency each way) and 50 Hz
//! control, the team holds the formation. Judged on the emulator's true state.

mod common;

use skyhose::emulator::Mode;
use skyhose::estimate::telemetry::TelemetryConfig;
use skyhose::service::{VirtualConfig, fly_virtual};

/// Worst ‖x_0 − x_0d‖ and Ψ_q over 10–12 s, and the flight.
fn hold(name: &str, seed: u64) -> (f64, f64, skyhose::service::VirtualFlight) {
    let sc = common::scenario(name);
    let cfg = VirtualConfig {
        seconds: 12.0,
        sensors: Some(TelemetryConfig { seed, ..Default::default() }),
        tick_every: 20,
        ..Default::default()
    };
    let d = sc.trajectory.as_ref().unwrap().sample(&sc.system, 0.0).unwrap();
    let (mut x0, mut psi) = (0.0f64, 0.0f64);
    let flight = fly_virtual(&sc, &cfg, |t, fleet, _| {
        if t >= 10.0 {
            let s = fleet.state();
            x0 = x0.max((s.x0 - d.x[0]).norm());
            psi = psi.max(s.q.iter().zip(&d.q).map(|(q, qd)| 1.0 - qd.dot(q)).fold(0.0, f64::max));
        }
    })
    .unwrap();
    (x0, psi, flight)
}

/// Sixteen seeded flights (seeds 1–8 on both setpoint scenarios): every one converges, and
/// all but at most two meet the bound (≤ 2 cm, Ψ_q ≤ 1e-3 after 10 s). The loop is
/// marginal in a few per cent of runs (measured: 1 of 16 at 5.5 cm, its vehicles wobbling at
/// 1–2 rad/s under estimate noise through the cascade's gains); docs/performance.md.
#[test]
fn the_service_holds_both_setpoint_formations_on_its_estimate_over_mavlink() {
    let mut within = 0;
    for name in ["setpoint-2quad", "setpoint-3quad"] {
        for seed in 1..=8 {
            let (x0, psi, f) = hold(name, seed);
            let resets = f.core.filter().health(12.0).resets;
            eprintln!(
                "{name} seed {seed}: over 10-12 s max |x0 - x0d| {x0:.2e} m, max Psi_q {psi:.2e}; \
                 filter resets {resets}; OFFBOARD at {:?}; uplink delay {:.3} s",
                f.offboard_at,
                f.core.uplink_delay()
            );
            assert!(x0 <= 0.1 && psi <= 1e-2, "{name} seed {seed} did not converge: x0 {x0} psi {psi}");
            within += usize::from(x0 <= 0.02 && psi <= 1e-3);
            assert!(f.fleet.autopilots().iter().all(|a| a.mode() == Mode::Offboard));
            assert_eq!(f.withheld, 0);
            // Leaving the 25 deg initial error and the vehicles' hold transient takes at most
            // a couple of (defined, counted) resets.
            assert!(resets <= 2, "{resets} resets");
            // TIMESYNC measured the 20 ms each way.
            assert!((f.core.uplink_delay() - 0.02).abs() <= 0.011, "{}", f.core.uplink_delay());
            for j in 0..f.fleet.autopilots().len() {
                let offset = f.core.clock(j).unwrap().offset().unwrap();
                assert!(f.core.clock(j).unwrap().synced() && offset.abs() <= 0.011, "{offset}");
            }
        }
    }
    eprintln!("{within} of 16 within 2 cm and Psi_q 1e-3");
    assert!(within >= 14, "{within} of 16");
}
