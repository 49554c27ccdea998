//! The hose filter's disturbance states: a horizontal force on a vehicle, unknown to the
//! model, is estimated from the telemetry (and the estimate stays consistent).
#![allow(non_snake_case)]

mod common;

use nalgebra::Vector3;
use skyhose::control::{Controller, Lqr};
use skyhose::estimate::{DisturbanceModel, EkfConfig, HoseFilter};
use skyhose::model::{ChainDynamics, Inputs};
use skyhose::scenario::sensors::{Telemetry, TelemetryConfig};
use skyhose::sim::Rkmk4;

/// setpoint-2quad under the paper's LQR on the true state, with `force` on vehicle 0's point
/// from t = 1 s; the filter (with disturbance states) fed every measurement 20 ms late.
/// Returns (t, estimated d_0, mean NIS per degree of freedom, x_0 estimate error) every 100 ms.
fn fly(force: Vector3<f64>, duration: f64) -> Vec<(f64, Vector3<f64>, f64, f64)> {
    let sc = common::scenario("setpoint-2quad");
    let p = sc.system.clone();
    let mut lqr =
        Lqr::new(&p, sc.trajectory.as_ref().unwrap(), &sc.control.lqr, sc.control.limits.clone(), |_| {}).unwrap();
    let mut tel = Telemetry::new(&p, TelemetryConfig::default());
    let cfg = EkfConfig { disturbance: Some(DisturbanceModel::default()), ..EkfConfig::default() };
    let mut filter = HoseFilter::new(&p, cfg, 0.0, sc.initial.clone());
    let mut integ = Rkmk4::new(&p, ChainDynamics::new());
    let mut x = sc.initial.clone();
    let mut u = Inputs::zeros(2);
    let mut out = Vec::new();
    let k0 = p.quads()[0].index;
    for k in 0..(duration / 1e-3).round() as usize {
        let t = k as f64 * 1e-3;
        let mut external = vec![Vector3::zeros(); p.n() + 1];
        if t >= 1.0 {
            external[k0] = force;
        }
        lqr.control(t, &x, &mut u);
        filter.set_inputs(t, &u);
        tel.sample(&p, t, &x, &u, &external);
        for m in tel.deliver(t) {
            let _ = filter.push(m);
        }
        if k % 20 == 0 {
            let est = filter.estimate(t).clone();
            if k % 100 == 0 {
                let d = filter.belief().d[0];
                let nis = filter.health(t).mean_nis;
                out.push((t, d, nis, (est.x0 - x.x0).norm()));
            }
        }
        assert_eq!(integ.step(&p, &mut x, &u, &external, 1e-3), skyhose::model::Solve::Solved);
    }
    out
}

#[test]
fn a_steady_push_on_a_vehicle_is_estimated_within_a_second() {
    let force = Vector3::new(0.6, -0.4, 0.0);
    let run = fly(force, 4.0);
    for (t, d, nis, e) in &run {
        eprintln!("t {t:.1} d ({:.3}, {:.3}) NIS/dof {nis:.2} x0 error {e:.4}", d.x, d.y);
    }
    let late: Vec<_> = run.iter().filter(|r| r.0 >= 2.0).collect();
    let mean = late.iter().map(|r| r.1).sum::<Vector3<f64>>() / late.len() as f64;
    assert!((mean - force).norm() < 0.1, "mean d {mean} against {force}");
    for (t, d, nis, e) in &late {
        assert!((d - force).norm() < 0.5, "t {t}: d {d} against {force}");
        assert!(*e < 0.02, "t {t}: x0 estimate {e} m off");
        assert!(*nis < 3.0, "t {t}: NIS per dof {nis}: inconsistent");
    }
    // Before the push, nothing is made up.
    let early: Vec<_> = run.iter().filter(|r| r.0 < 1.0 && r.0 > 0.3).collect();
    let mean0 = early.iter().map(|r| r.1).sum::<Vector3<f64>>() / early.len() as f64;
    assert!(mean0.norm() < 0.2, "before the push: mean d {mean0}");
}
