//! The margins (`control::margins`) against a numerical closed-loop check (issue 19): the
//! same linear loop stepped in the time domain (`margins::growth`), its extra delay and its
//! gain on one channel swept by bisection to where it goes unstable. The plant is the
//! hose's translational model with the emulated hose's internal damping
//! (`linearize::damped`); on the paper's undamped model the hose modes ring for ever and no
//! margin is meaningful (docs/autopilot-profiles.md).
#![allow(non_snake_case)]

use skyhose::config::Scenario;
use skyhose::control::cascade::thrust_vector_system;
use skyhose::control::margins::{VehicleResponse, growth, margins, sweep};
use skyhose::flatness::FlatTrajectory;
use skyhose::linearize::damped::damping_jacobian;
use skyhose::service::core::service_cascade;
use skyhose::sim::DEFAULT_HOSE_DAMPING;

/// The smallest x in [lo, hi] at which `unstable(x)` holds, to `tol` (hi if none): a grid
/// of `cells` first (the unstable set need not be one interval), then bisection in the
/// first cell that turns unstable.
fn first_unstable(lo: f64, hi: f64, cells: usize, tol: f64, unstable: impl Fn(f64) -> bool) -> f64 {
    let step = (hi - lo) / cells as f64;
    let Some(k) = (1..=cells).find(|&k| unstable(lo + step * k as f64)) else { return hi };
    let (mut a, mut b) = (lo + step * (k - 1) as f64, lo + step * k as f64);
    while b - a > tol {
        let mid = 0.5 * (a + b);
        if unstable(mid) { b = mid } else { a = mid }
    }
    0.5 * (a + b)
}

#[test]
fn the_margins_agree_with_the_time_domain_sweep_on_the_damped_hose() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let sc = Scenario::load(&root.join("configs/scenarios/setpoint-2quad.toml")).unwrap();
    let p = &sc.system;
    let traj = FlatTrajectory::hold(p, sc.equilibrium.as_ref().unwrap());
    let d = traj.sample(p, 0.0).unwrap();
    // PX4 defaults as identified in flight (docs/autopilot-profiles.md): τ 115 ms, d 55 ms.
    let vehicles = vec![VehicleResponse { tau: 0.115, delay: 0.055 }; p.n_q()];
    let lags: Vec<f64> = vehicles.iter().map(|v| v.tau + v.delay).collect();
    let max_thrust: Vec<f64> = p.quads().iter().map(|q| 2.5 * q.mass * p.g()).collect();
    let (ctrl, _) = service_cascade(p, &traj, &max_thrust, &lags).unwrap();
    let (A_T, B_F) = thrust_vector_system(p, &d);
    let nt = A_T.nrows();
    let dA = damping_jacobian(p, &d, DEFAULT_HOSE_DAMPING).unwrap();
    let A = &A_T + dA.view((0, 0), (nt, nt));
    let K = ctrl.gain();
    let m = margins(&A, &B_F, K, ctrl.lags(), &vehicles, &sweep());
    let nominal = growth(&A, &B_F, K, ctrl.lags(), &vehicles, 0, 1.0, 0.0, 20.0, 1e-3);
    let undamped = growth(&A_T, &B_F, K, ctrl.lags(), &vehicles, 0, 1.0, 0.0, 20.0, 1e-3);
    eprintln!("growth at the identified delay: damped {nominal:.3}, undamped {undamped:.3}");
    assert!(nominal < 0.5 && undamped > 1.0, "the damped loop decays where the undamped one grows");
    // Delays up to 5 s: their crossovers sit near 1 rad/s, so each run lasts 90 s.
    let h = 2e-3;
    for c in &m {
        let k = 3 * c.vehicle + c.axis;
        let dm = first_unstable(0.0, 5.0, 20, 5e-3, |e| {
            growth(&A, &B_F, K, ctrl.lags(), &vehicles, k, 1.0, e, 90.0, h) > 1.0
        });
        let gm = first_unstable(1.0, 20.0, 19, 1e-2, |g| {
            growth(&A, &B_F, K, ctrl.lags(), &vehicles, k, g, 0.0, 30.0, h) > 1.0
        });
        eprintln!(
            "vehicle {} axis {}: delay margin {:.0} ms (sweep {:.0} ms), gain margin {:.2} (sweep {:.2}), crossover {:.2} rad/s",
            c.vehicle,
            c.axis,
            c.delay_margin * 1e3,
            dm * 1e3,
            c.gain_margin,
            gm,
            c.crossover
        );
        let within = |a: f64, b: f64| (a - b).abs() <= 0.2 * b;
        if c.delay_margin.is_finite() && c.delay_margin < 5.0 {
            assert!(
                within(c.delay_margin, dm),
                "vehicle {} axis {}: {} against {dm}",
                c.vehicle,
                c.axis,
                c.delay_margin
            );
        } else {
            assert!(dm >= 5.0, "no delay up to 5 s destabilises it: {dm}");
        }
        if c.gain_margin < 20.0 {
            assert!(within(c.gain_margin, gm), "vehicle {} axis {}: {} against {gm}", c.vehicle, c.axis, c.gain_margin);
        } else {
            assert!(gm >= 20.0, "{gm}");
        }
    }
}
