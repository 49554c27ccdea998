//! Messy telemetry: every fault has a defined outcome.
#![allow(non_snake_case)]

mod common;

use nalgebra::Vector3;
use skyhose::control::{Controller, Lqr};
use skyhose::estimate::{EkfConfig, HoseFilter, Measurement, Observation, Rejection};
use skyhose::model::{ChainDynamics, Inputs, State, SystemParams};
use skyhose::scenario::sensors::{Telemetry, TelemetryConfig};
use skyhose::sim::Rkmk4;

/// The true run of setpoint-2quad under LQR: the commands and every measurement produced.
struct Recorded {
    p: SystemParams,
    start: State,
    truth: Vec<State>,
    inputs: Vec<Inputs>,
    measurements: Vec<Measurement>,
}

fn record(duration: f64, telemetry: TelemetryConfig, silence: Option<(usize, f64)>) -> Recorded {
    let sc = common::scenario("setpoint-2quad");
    let p = sc.system.clone();
    let mut lqr =
        Lqr::new(&p, sc.trajectory.as_ref().unwrap(), &sc.control.lqr, sc.control.limits.clone(), |_| {}).unwrap();
    let mut tel = Telemetry::new(&p, telemetry);
    if let Some((q, t)) = silence {
        tel.silence(q, t);
    }
    let mut integ = Rkmk4::new(&p, ChainDynamics::new());
    let mut x = sc.initial.clone();
    let mut out =
        Recorded { p: p.clone(), start: sc.initial.clone(), truth: vec![], inputs: vec![], measurements: vec![] };
    let mut u = Inputs::zeros(2);
    for k in 0..(duration / 1e-3).round() as usize {
        let t = k as f64 * 1e-3;
        lqr.control(t, &x, &mut u);
        tel.sample(&p, t, &x, &u, &[]);
        out.measurements.extend(tel.deliver(t + 1.0)); // collect all, delivery handled by tests
        out.truth.push(x.clone());
        out.inputs.push(u.clone());
        assert_eq!(integ.step(&p, &mut x, &u, &[], 1e-3), skyhose::model::Solve::Solved);
    }
    out
}

/// Feeds a filter: inputs every millisecond, measurements in `order` delivered at `deliver`.
fn feed(r: &Recorded, order: &[usize], deliver: impl Fn(&Measurement) -> f64, until: f64) -> HoseFilter {
    let mut f = HoseFilter::new(&r.p, EkfConfig::default(), 0.0, r.start.clone());
    let mut next = 0;
    for (k, u) in r.inputs.iter().enumerate() {
        let t = k as f64 * 1e-3;
        if t > until {
            break;
        }
        f.set_inputs(t, u);
        while next < order.len() && deliver(&r.measurements[order[next]]) <= t + 1e-12 {
            let _ = f.push(r.measurements[order[next]].clone());
            next += 1;
        }
        if k % 20 == 0 {
            f.estimate(t);
        }
    }
    // Whatever was still in flight arrives now (late, possibly out of order).
    for &i in &order[next..] {
        if r.measurements[i].t <= until {
            let _ = f.push(r.measurements[i].clone());
        }
    }
    f.estimate(until);
    f
}

fn distance(a: &State, b: &State) -> f64 {
    let q = a.q.iter().zip(&b.q).map(|(x, y)| (x - y).norm()).fold(0.0, f64::max);
    q.max((a.x0 - b.x0).norm())
}

#[test]
fn late_and_out_of_order_measurements_give_the_in_order_estimate() {
    let r = record(1.0, TelemetryConfig::default(), None);
    let in_order: Vec<usize> = (0..r.measurements.len()).collect();
    let a = feed(&r, &in_order, |m| m.t, 0.9);
    // Every third message arrives 60 ms late, so messages overtake each other.
    let late = |m: &Measurement| m.t + if ((m.t * 1000.0).round() as i64 / 10) % 3 == 0 { 0.06 } else { 0.0 };
    let mut shuffled = in_order.clone();
    shuffled.sort_by(|&i, &j| late(&r.measurements[i]).total_cmp(&late(&r.measurements[j])));
    assert_ne!(shuffled, in_order);
    let mut b = feed(&r, &shuffled, late, 0.9);
    let mut a = a;
    let (xa, xb) = (a.estimate(0.9).clone(), b.estimate(0.9).clone());
    let d = distance(&xa, &xb);
    eprintln!("out-of-order replay: largest difference from the in-order estimate {d:.2e}");
    assert!(d < 1e-9, "{d:e}");
}

#[test]
fn measurements_older_than_the_window_are_refused() {
    let r = record(1.0, TelemetryConfig::default(), None);
    let order: Vec<usize> = (0..r.measurements.len()).collect();
    let mut f = feed(&r, &order, |m| m.t, 0.95);
    let old = Measurement { t: 0.1, ..r.measurements[0].clone() };
    assert!(matches!(f.push(old), Err(Rejection::TooOld { .. })));
    assert_eq!(f.health(0.95).rejected, 1);
}

#[test]
fn non_finite_measurements_are_refused_and_change_nothing() {
    let r = record(0.5, TelemetryConfig::default(), None);
    let order: Vec<usize> = (0..r.measurements.len()).collect();
    let mut clean = feed(&r, &order, |m| m.t, 0.45);
    let mut f = feed(&r, &order, |m| m.t, 0.45);
    for bad in [
        Observation::Position(Vector3::new(f64::NAN, 0.0, 0.0)),
        Observation::SpecificForce(Vector3::new(0.0, f64::INFINITY, 0.0)),
        Observation::Attitude(nalgebra::Matrix3::identity() * 2.0),
    ] {
        let e = f.push(Measurement { t: 0.44, quad: 0, observation: bad }).unwrap_err();
        assert!(matches!(e, Rejection::NotFinite { .. }), "{e}");
    }
    assert!(matches!(
        f.push(Measurement { t: 0.44, quad: 7, observation: Observation::Position(Vector3::zeros()) }),
        Err(Rejection::Invalid { .. })
    ));
    assert_eq!(distance(clean.estimate(0.45), &f.estimate(0.45).clone()), 0.0);
    assert_eq!(f.health(0.45).rejected, 4);
}

#[test]
fn non_finite_commanded_inputs_are_ignored_and_the_previous_ones_stay_in_force() {
    let r = record(0.5, TelemetryConfig::default(), None);
    let order: Vec<usize> = (0..r.measurements.len()).collect();
    let mut clean = feed(&r, &order, |m| m.t, 0.45);
    let mut f = feed(&r, &order, |m| m.t, 0.45);
    let mut bad = r.inputs[450].clone();
    bad.f[0] = f64::NAN;
    f.set_inputs(0.45, &bad);
    bad.f[0] = 1.0;
    bad.M[1].x = f64::INFINITY;
    f.set_inputs(0.45, &bad);
    let (a, b) = (clean.estimate(0.5).clone(), f.estimate(0.5).clone());
    assert!(b.is_finite());
    assert_eq!(distance(&a, &b), 0.0);
}

#[test]
fn dropped_messages_slow_but_do_not_stop_convergence() {
    let mut tel = TelemetryConfig { loss: 0.3, ..TelemetryConfig::default() };
    tel.seed = 4;
    let r = record(3.0, tel, None);
    let order: Vec<usize> = (0..r.measurements.len()).collect();
    // Start from the hose every link 0.2 rad off.
    let mut start = r.start.clone();
    for q in start.q.iter_mut() {
        *q = skyhose::math::so3::rotate(&(q.cross(&Vector3::y()).normalize() * 0.2), q);
    }
    let mut r = r;
    r.start = start;
    let mut f = feed(&r, &order, |m| m.t + 0.02, 3.0);
    let est = f.estimate(2.99).clone();
    let truth = &r.truth[2990];
    let rms =
        (truth.q.iter().zip(&est.q).map(|(a, b)| a.dot(b).clamp(-1.0, 1.0).acos().to_degrees().powi(2)).sum::<f64>()
            / 10.0)
            .sqrt();
    eprintln!("30% packet loss: RMS link angle error at 3 s = {rms:.2} deg");
    assert!(rms < 2.0, "{rms}");
}

#[test]
fn a_silent_vehicle_is_flagged_and_its_uncertainty_grows() {
    let r = record(2.5, TelemetryConfig::default(), Some((1, 1.0)));
    let order: Vec<usize> = (0..r.measurements.len()).collect();
    let variance = |f: &HoseFilter| {
        // Variance of quadrotor 1's position (point n) through the chain: trace of the x0 and
        // link-angle blocks weighted as the position Jacobian; here simply the covariance trace.
        f.belief().P.trace()
    };
    let f1 = feed(&r, &order, |m| m.t + 0.02, 1.2);
    let f2 = feed(&r, &order, |m| m.t + 0.02, 2.4);
    let (h1, h2) = (f1.health(1.2), f2.health(2.4));
    eprintln!(
        "silent vehicle: flagged at 1.2 s {:?}, at 2.4 s {:?}; trace P {:.3e} -> {:.3e}",
        h1.silent,
        h2.silent,
        variance(&f1),
        variance(&f2)
    );
    assert_eq!(h1.silent, vec![false, false]);
    assert_eq!(h2.silent, vec![false, true]);
    let healthy = feed(&record(2.5, TelemetryConfig::default(), None), &order, |m| m.t + 0.02, 2.4);
    assert!(variance(&f2) > variance(&healthy), "losing a vehicle must leave more uncertainty");
}

fn jump_positions(r: &mut Recorded, quads: &[usize], from: f64, by: Vector3<f64>) {
    for m in r.measurements.iter_mut() {
        if let (true, Observation::Position(x)) = (m.t >= from && quads.contains(&m.quad), &mut m.observation) {
            *x += by;
        }
    }
}

#[test]
fn one_bad_position_stream_is_gated_and_does_not_drag_the_estimate() {
    let mut r = record(2.0, TelemetryConfig::default(), None);
    jump_positions(&mut r, &[0], 1.0, Vector3::new(0.0, 0.4, 0.0));
    let order: Vec<usize> = (0..r.measurements.len()).collect();
    let mut f = feed(&r, &order, |m| m.t + 0.02, 1.9);
    let h = f.health(1.9);
    let est = f.estimate(1.9).clone();
    let err = (est.x0 - r.truth[1900].x0).norm();
    eprintln!("bad GPS on quadrotor 0: {h:?}; x0 error {err:.3} m");
    assert!(h.rejected >= 40 && h.resets == 0, "{h:?}");
    assert!(err < 0.05, "{err}");
}

#[test]
fn a_persistent_gross_error_everywhere_resets_to_the_quasi_static_estimate() {
    let mut r = record(2.0, TelemetryConfig::default(), None);
    // The local frame's origin jumps by 0.4 m for every vehicle (a re-initialised local
    // position estimator): the filter no longer matches anything it sees.
    let jump = Vector3::new(0.0, 0.4, 0.0);
    jump_positions(&mut r, &[0, 1], 1.0, jump);
    let order: Vec<usize> = (0..r.measurements.len()).collect();
    let mut f = feed(&r, &order, |m| m.t + 0.02, 1.9);
    let h = f.health(1.9);
    let est = f.estimate(1.9).clone();
    let x = est.positions(&r.p);
    let want = r.truth[1900].positions(&r.p);
    let off = ((x[0] - want[0] - jump).norm()).max((x[10] - want[10] - jump).norm());
    eprintln!("frame jump: {h:?}; quadrotors {off:.3} m from the jumped positions");
    assert!(h.resets >= 1, "{h:?}");
    assert!(off < 0.05, "the reset estimate follows what the vehicles now report: {off}");
}

#[test]
fn a_filter_not_advanced_keeps_bounded_buffers_and_then_estimates_as_before() {
    // Telemetry and inputs keep arriving while nothing calls estimate (the team on the ground
    // or on its own): discarding what is older than a second keeps both buffers to a second's
    // worth, and the measurements kept still give the estimate.
    let r = record(4.0, TelemetryConfig::default(), None);
    let mut f = HoseFilter::new(&r.p, EkfConfig::default(), 0.0, r.start.clone());
    let mut next = 0;
    let mut most = (0, 0);
    for (k, u) in r.inputs.iter().enumerate() {
        let t = k as f64 * 1e-3;
        f.set_inputs(t, u);
        while next < r.measurements.len() && r.measurements[next].t <= t {
            let _ = f.push(r.measurements[next].clone());
            next += 1;
        }
        if k % 10 == 0 {
            f.discard_before(t - 1.0);
        }
        let w = f.waiting();
        most = (most.0.max(w.0), most.1.max(w.1));
    }
    let per_second = r.measurements.iter().filter(|m| m.t < 1.0).count();
    eprintln!("most waiting: {most:?}; {per_second} measurements a second, 1000 inputs a second");
    assert!(most.0 <= per_second * 11 / 10 + 20, "measurements bounded to about a second: {most:?}");
    assert!(most.1 <= 1100, "inputs bounded to about a second: {most:?}");
    let x = f.estimate(4.0).clone();
    assert!(x.x0.iter().all(|v| v.is_finite()));
    // Without discarding, the queue is capped all the same.
    let mut g = HoseFilter::new(&r.p, EkfConfig::default(), 0.0, r.start.clone());
    for k in 0..skyhose::estimate::filter::MAX_PENDING + 50 {
        let mut m = r.measurements[k % r.measurements.len()].clone();
        m.t = 0.5 + k as f64 * 1e-6;
        let _ = g.push(m);
    }
    assert_eq!(g.waiting().0, skyhose::estimate::filter::MAX_PENDING);
}
