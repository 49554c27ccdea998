//! The hose-state estimator on simulated telemetry: convergence from a wrong hose, faults.
#![allow(non_snake_case)]

mod common;

use nalgebra::Vector3;
use skyhose::config::Scenario;
use skyhose::control::{Controller, Lqr};
use skyhose::estimate::{EkfConfig, HoseFilter, Measurement, Observation};
use skyhose::model::{ChainDynamics, Inputs, Solve, State};
use skyhose::scenario::sensors::{Telemetry, TelemetryConfig};
use skyhose::sim::Rkmk4;

/// Angle between the true and estimated link directions, degrees.
fn angles(truth: &State, est: &State) -> Vec<f64> {
    truth.q.iter().zip(&est.q).map(|(a, b)| a.dot(b).clamp(-1.0, 1.0).acos().to_degrees()).collect()
}

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
}

/// Every link rotated by `angle` about a horizontal axis perpendicular to it.
fn wrong_hose(s: &State, angle: f64) -> State {
    let mut w = s.clone();
    for (i, q) in w.q.iter_mut().enumerate() {
        let axis = q.cross(&Vector3::new(0.3 * (i as f64).cos(), 1.0, 0.2)).normalize();
        *q = skyhose::math::so3::rotate(&(axis * angle), q);
    }
    w.omega.iter_mut().for_each(|o| *o = Vector3::zeros());
    w.project_omega();
    w
}

struct Run {
    t: Vec<f64>,
    rms: Vec<f64>,
    max: Vec<f64>,
    /// NEES / n_z of the committed belief.
    nees: Vec<f64>,
    per_link: Vec<Vec<f64>>,
    /// (NIS, dof) of every update.
    nis: Vec<(f64, usize)>,
    /// Times the two-rate filter's chain ran out and it fell back on a dense update.
    restarts: usize,
}

fn nees(
    p: &skyhose::model::SystemParams,
    truth_at: &State,
    b: &skyhose::estimate::Belief,
    P: &nalgebra::DMatrix<f64>,
    u: &Inputs,
) -> f64 {
    use skyhose::linearize::{error_from, linearize, operating_point, reduce};
    let op = operating_point(p, b.t, &b.x, u).unwrap();
    let red = reduce(&linearize(p, &op), &op, Some(&b.axes));
    let z = &red.T_pinv * error_from(p, truth_at, &b.x);
    let chol = P.clone().cholesky().unwrap();
    (z.transpose() * chol.solve(&z))[(0, 0)] / z.len() as f64
}

/// An initial estimate whose error is drawn from the filter's own prior N(0, P0) (seeded).
fn sampled_estimate(p: &skyhose::model::SystemParams, truth: &State, cfg: &EkfConfig, seed: u64) -> State {
    use skyhose::linearize::{linearize, operating_point, reduce, retract_from};
    let u = Inputs { f: vec![13.0; p.n_q()], M: vec![Vector3::zeros(); p.n_q()] };
    let op = operating_point(p, 0.0, truth, &u).unwrap();
    let T = reduce(&linearize(p, &op), &op, None).T;
    let L = skyhose::estimate::ekf::initial_covariance(p, &cfg.initial_sigma).cholesky().unwrap().l();
    let mut rng = skyhose::math::rng::Rng::new(seed);
    let n = nalgebra::DVector::from_fn(L.nrows(), |_, _| rng.normal());
    let mut x = retract_from(p, truth, &(&T * (L * n)));
    x.project_omega();
    x
}

/// Flies the scenario with LQR on the true state; the filter watches the telemetry, starting
/// from the hose every link 0.3 rad off.
fn watch(sc: &Scenario, telemetry: TelemetryConfig, cfg: EkfConfig, duration: f64) -> Run {
    let start = wrong_hose(&sc.initial, 0.3);
    watch_from(sc, telemetry, cfg, duration, start)
}

fn watch_from(sc: &Scenario, telemetry: TelemetryConfig, cfg: EkfConfig, duration: f64, start: State) -> Run {
    watch_lagged(sc, telemetry, cfg, duration, start, Some(0))
}

/// [`watch_from`]; a two-rate filter's covariance jobs are installed `lag` estimates (10 ms
/// apart) after they are taken, or before the estimate would pass the chain's end, its
/// chain linearised about the scenario's reference as the service's is. `lag` None: every
/// job is dropped, as though it failed.
fn watch_lagged(
    sc: &Scenario,
    telemetry: TelemetryConfig,
    cfg: EkfConfig,
    duration: f64,
    start: State,
    lag: Option<usize>,
) -> Run {
    let p = &sc.system;
    let traj = sc.trajectory.clone().unwrap();
    let mut lqr = Lqr::new(p, &traj, &sc.control.lqr, sc.control.limits.clone(), |_| {}).unwrap();
    let mut truth = sc.initial.clone();
    let two_rate = cfg.lane_window > 0;
    let mut filter = HoseFilter::new(p, cfg, 0.0, start);
    if two_rate {
        let (p2, tr) = (p.clone(), traj.clone());
        filter.follow_reference(std::sync::Arc::new(move |t| tr.sample(&p2, t).ok().map(|s| (s.state(), s.inputs()))));
    }
    let mut tel = Telemetry::new(p, telemetry);
    let mut integ = Rkmk4::new(p, ChainDynamics::new());
    let mut u = Inputs::zeros(p.n_q());
    let dt = 1e-3;
    let mut run = Run { t: vec![], rms: vec![], max: vec![], nees: vec![], per_link: vec![], nis: vec![], restarts: 0 };
    let mut last_nis_t = f64::NEG_INFINITY;
    let mut history: std::collections::VecDeque<(f64, State)> = std::collections::VecDeque::new();
    let mut job: Option<(usize, u64, skyhose::estimate::CovarianceJob)> = None;
    let mut estimates = 0;
    for k in 0..(duration / dt).round() as usize {
        let t = k as f64 * dt;
        lqr.control(t, &truth, &mut u);
        filter.set_inputs(t, &u);
        tel.sample(p, t, &truth, &u, &[]);
        for m in tel.deliver(t) {
            let _ = filter.push(m);
        }
        history.push_back((t, truth.clone()));
        while history.len() > 200 {
            history.pop_front();
        }
        if k % 10 == 0 {
            // Installed `lag` estimates on, or before the estimate would pass the chain.
            let needed = filter.lane_horizon().is_some_and(|h| h < t + 0.01);
            if job.as_ref().is_some_and(|(due, ..)| *due <= estimates || needed) {
                let (_, generation, j) = job.take().unwrap();
                filter.install_covariance(generation, if lag.is_some() { j.run() } else { None });
            }
            let est = filter.estimate(t).clone();
            if job.is_none() {
                job = filter.take_covariance_job().map(|(g, j)| (estimates + lag.unwrap_or(0), g, j));
            }
            estimates += 1;
            let a = angles(&truth, &est);
            run.t.push(t);
            run.rms.push(rms(&a));
            run.max.push(a.iter().copied().fold(0.0, f64::max));
            run.per_link.push(a);
            let b = filter.belief();
            let then = history.iter().find(|(s, _)| (s - b.t).abs() < 5e-4).map(|x| x.1.clone());
            run.nees.push(then.map_or(f64::NAN, |x| nees(p, &x, b, &filter.covariance(), &u)));
        }
        if let Some((tu, nis, dof)) = filter.last_update() {
            if tu > last_nis_t {
                last_nis_t = tu;
                run.nis.push((nis, dof));
            }
        }
        assert_eq!(integ.step(p, &mut truth, &u, &[], dt), Solve::Solved);
    }
    run.restarts = filter.lane_restarts();
    run
}

fn at(run: &Run, t: f64) -> (f64, f64) {
    let k = run.t.iter().position(|s| *s >= t - 1e-9).unwrap();
    (run.rms[k], run.max[k])
}

fn first_below(run: &Run, bound: f64) -> f64 {
    // The time after which the RMS stays below `bound`.
    let last_above = run.rms.iter().rposition(|r| *r >= bound);
    last_above.map_or(0.0, |k| run.t[(k + 1).min(run.t.len() - 1)])
}

#[test]
fn the_filter_finds_a_wrong_hose_within_seconds() {
    for name in ["setpoint-2quad", "trajectory-2quad"] {
        let sc = common::scenario(name);
        let run = watch(&sc, TelemetryConfig::default(), EkfConfig::default(), 4.0);
        let (r15, _) = at(&run, 1.5);
        let (r3, m3) = at(&run, 3.0);
        eprintln!(
            "{name}: RMS link angle error {:.2} deg at 0, {r15:.2} at 1.5 s, {r3:.2} at 3 s (max link {m3:.2}); below 2 deg from {:.2} s, below 1 deg from {:.2} s",
            run.rms[0],
            first_below(&run, 2.0),
            first_below(&run, 1.0)
        );
        assert!(first_below(&run, 2.0) <= 1.5, "{name}");
        assert!(first_below(&run, 1.0) <= 3.0, "{name}");
        assert!(m3 <= 2.0, "{name}: worst link {m3} deg at 3 s");
    }
}

#[test]
fn measurement_jacobians_match_finite_differences() {
    use skyhose::estimate::{Measurement, Observation};
    use skyhose::linearize::{linearize, operating_point, reduce, retract_from};
    let sc = common::scenario("setpoint-3quad");
    let p = &sc.system;
    let mut x = sc.initial.clone();
    let mut rng = common::Rng::new(8);
    for w in x.omega.iter_mut() {
        *w = rng.vector(1.0);
    }
    x.project_omega();
    x.Omega[1] = rng.vector(0.5);
    let u = Inputs { f: vec![14.0, 12.0, 13.5], M: vec![rng.vector(0.01), rng.vector(0.01), rng.vector(0.01)] };
    let op = operating_point(p, 0.0, &x, &u).unwrap();
    let lin = linearize(p, &op);
    let T = reduce(&lin, &op, None).T;
    let kinds = [
        Observation::Position(Vector3::zeros()),
        Observation::Velocity(Vector3::zeros()),
        Observation::Attitude(x.R[1]),
        Observation::BodyRates(Vector3::zeros()),
        Observation::SpecificForce(Vector3::zeros()),
        Observation::Marker { link: 3, fraction: 0.4, position: Vector3::zeros() },
        Observation::LoadCell { link: 6, tension: 0.0 },
    ];
    for obs in kinds {
        let m = Measurement { t: 0.0, quad: 1, observation: obs.clone() };
        let (_, H) = m.model(p, &op, &lin.A);
        let Hz = &H * &T;
        let h = 1e-6;
        let mut worst = 0.0_f64;
        for c in 0..T.ncols() {
            let dx = T.column(c).into_owned();
            let r = |s: f64| {
                let xs = retract_from(p, &x, &(&dx * s));
                let ops = operating_point(p, 0.0, &xs, &u).unwrap();
                m.model(p, &ops, &linearize(p, &ops).A).0
            };
            let fd = -(r(h) - r(-h)) / (2.0 * h);
            worst = worst.max((fd - Hz.column(c)).norm() / (1.0 + Hz.column(c).norm()));
        }
        eprintln!("{obs:?}: relative Jacobian error {worst:.2e}");
        assert!(worst < 1e-5, "{obs:?}: {worst:e}");
    }
}

/// χ² quantile by the Wilson–Hilferty approximation.
fn chi2_quantile(p: f64, k: usize) -> f64 {
    let z = if p > 0.5 { 1.959964 } else { -1.959964 };
    let k = k as f64;
    k * (1.0 - 2.0 / (9.0 * k) + z * (2.0 / (9.0 * k)).sqrt()).powi(3)
}

/// Over 20 seeds on setpoint-2quad for 3 s, the initial error drawn from the filter's own
/// prior: the fractions of NEES samples and NIS updates within their 95 % bounds, and the
/// mean over seeds of the RMS link-angle error over the last second \[deg\].
/// With it, the two-rate filter's fall-backs on a dense update (all seeds).
fn consistency(lane_window: usize, lane_stride: usize, rate: f64, lag: Option<usize>) -> (f64, f64, f64, usize) {
    consistency_of(EkfConfig { lane_window, lane_stride, ..EkfConfig::default() }, rate, lag)
}

/// [`consistency`] of the filter `base` (its initial sigmas scaled as there).
fn consistency_of(base: EkfConfig, rate: f64, lag: Option<usize>) -> (f64, f64, f64, usize) {
    let (lane_window, lane_stride) = (base.lane_window, base.lane_stride);
    let sc = common::scenario("setpoint-2quad");
    let nz = 6 + 4 * 10 + 12;
    let (lo, hi) = (chi2_quantile(0.025, nz) / nz as f64, chi2_quantile(0.975, nz) / nz as f64);
    let (mut nees_in, mut nees_all, mut nis_in, mut nis_all) = (0usize, 0usize, 0usize, 0usize);
    let mut late_rms = Vec::new();
    let mut restarts = 0;
    for seed in 0..20 {
        let telemetry = TelemetryConfig { seed: 1000 + seed, rate, ..TelemetryConfig::default() };
        // Monte Carlo consistency: the initial error is drawn from the filter's own prior,
        // here a moderate one (0.3 × the default: link angles 5°, link rates 0.09 rad/s).
        let mut cfg = base.clone();
        cfg.initial_sigma.iter_mut().for_each(|s| *s *= 0.3);
        let start = sampled_estimate(&sc.system, &sc.initial, &cfg, 5000 + seed);
        let run = watch_lagged(&sc, telemetry, cfg, 3.0, start, lag);
        restarts += run.restarts;
        if seed < 3 {
            let bins: Vec<String> = (0..6)
                .map(|b| {
                    let v: Vec<f64> = run
                        .t
                        .iter()
                        .zip(&run.nees)
                        .filter(|(t, _)| **t >= b as f64 * 0.5 && **t < (b + 1) as f64 * 0.5)
                        .map(|x| *x.1)
                        .collect();
                    format!("{:.2}", v.iter().sum::<f64>() / v.len().max(1) as f64)
                })
                .collect();
            eprintln!("seed {seed}: mean NEES/nz per 0.5 s: {}", bins.join(" "));
        }
        for v in run.nees.iter().filter(|v| v.is_finite()) {
            nees_all += 1;
            nees_in += usize::from(*v >= lo && *v <= hi);
        }
        for (nis, dof) in &run.nis {
            nis_all += 1;
            nis_in += usize::from(*nis >= chi2_quantile(0.025, *dof) && *nis <= chi2_quantile(0.975, *dof));
        }
        let late: Vec<f64> = run.t.iter().zip(&run.rms).filter(|(t, _)| **t >= 2.0).map(|x| *x.1).collect();
        late_rms.push(rms(&late));
    }
    let (fe, fi) = (nees_in as f64 / nees_all as f64, nis_in as f64 / nis_all as f64);
    let late = late_rms.iter().sum::<f64>() / late_rms.len() as f64;
    eprintln!(
        "20 seeds, setpoint-2quad, 3 s, {rate} Hz, lane window {lane_window}, stride {lane_stride}, lag {lag:?}: NEES within its 95% bounds {:.1}% of {nees_all} samples; NIS {:.1}% of {nis_all} updates; link angles RMS over the last second {late:.3} deg; fall-backs on a dense update {restarts}",
        100.0 * fe,
        100.0 * fi
    );
    (fe, fi, late, restarts)
}

#[test]
fn the_filter_is_consistent_over_twenty_seeds() {
    let (fe, fi, ..) = consistency(0, 1, 50.0, Some(0));
    assert!(fe > 0.5 && fi > 0.8, "NEES {fe}, NIS {fi}");
}

/// The two-rate filter (its chain 5 periods a job, linearised about the reference, each
/// job installed only when the chain is about to run out: the latest it can be) against the
/// dense EKF on the same seeds. Measured: NEES within its bounds 49 % of samples against 52 %,
/// NIS 92.6 % against 92.5 %, link angles 0.80° against 0.77° (its chain counts the samples
/// on a 20 ms grid while the two vehicles sample 10 ms apart, and it does not iterate its
/// update). About the mean instead of the reference, the same 20 seeds diverged to 21°.
///
/// With every job failing, the chain runs out a period after each dense update: the filter
/// falls back on a dense update and starts over, about as good as the dense EKF. (Before the
/// fall-back, the mean went on with the last period's prior, downdated batch after batch to
/// nothing: on the 10 m hose's move the gain vanished and the estimate lagged by 5 cm.)
#[test]
fn the_two_rate_filter_is_consistent_and_close_to_the_dense_one() {
    let (fe0, fi0, late0, _) = consistency(0, 1, 50.0, Some(0));
    let (fe, fi, late, restarts) = consistency(5, 1, 50.0, Some(1000));
    assert!(fe > 0.45 && fi > 0.9, "two-rate: NEES {fe}, NIS {fi}");
    assert!(late <= 1.1 * late0, "two-rate {late} deg against dense {late0} deg (NEES {fe} / {fe0}, NIS {fi} / {fi0})");
    assert_eq!(restarts, 0, "installed in time, the chain never runs out");
    let (fe, fi, late, restarts) = consistency(5, 1, 50.0, None);
    // Measured: 1840 fall-backs (31 a second), NEES 54 % within its bounds, NIS 92.4 %,
    // 0.77°: the dense EKF's precision and consistency.
    assert!(restarts > 20 * 3 * 10, "every job failed: {restarts} fall-backs in 20 × 3 s");
    assert!(fe > 0.3 && fi > 0.85 && late <= 1.33 * late0, "jobs failing: NEES {fe}, NIS {fi}, {late} deg");
}

/// The two-rate chain stepping two sample intervals at a time (`lane_stride` 2, the
/// longest hoses' setting: half the products per second) uses the samples of each period's
/// last interval only: it is the two-rate filter on half the data. Against that filter fed
/// 25 Hz telemetry, on the same 20 seeds, installed at the last moment. Measured: NEES
/// within its bounds 34 % against 21 %, NIS 90.8 % against 92.2 %, link angles 1.08°
/// against 1.23° (at 50 Hz and stride 1: 49 %, 92.6 %, 0.80°; the dense EKF at 25 Hz: 23 %,
/// 91 %, 1.16°). At 25 Hz this stiff 1 m hose is estimated worse, and overconfidently.
#[test]
fn the_two_rate_chain_at_stride_two_is_the_filter_on_half_the_data() {
    let (fe, fi, late, restarts) = consistency(5, 2, 50.0, Some(1000));
    let (fe_half, fi_half, late_half, _) = consistency(5, 1, 25.0, Some(1000));
    eprintln!(
        "stride 2 against 25 Hz: NEES {fe:.3} / {fe_half:.3}, NIS {fi:.3} / {fi_half:.3}, {late:.3} / {late_half:.3} deg"
    );
    assert!(fi > 0.85 && fe >= 0.9 * fe_half, "stride 2: NEES {fe} (25 Hz: {fe_half}), NIS {fi}");
    assert!(late <= 1.05 * late_half, "stride 2 {late} deg against 25 Hz {late_half} deg");
    assert_eq!(restarts, 0, "installed in time, the chain never runs out");
}

/// The two-rate filter's chain starts after [`skyhose::estimate::LANE_DENSE_START`] of
/// dense updates: a chain started at the first update (the prior's covariance, the start's
/// large corrections) is frozen over its periods about a linearisation they move away from.
/// Measured on the same 20 seeds: NEES within its bounds 49 % against 40 %, link angles
/// 0.80° against 0.91°, NIS 92.6 % against 92.2 %.
#[test]
fn the_two_rate_chain_starts_after_a_few_dense_updates() {
    let base = EkfConfig { lane_window: 5, ..EkfConfig::default() };
    let (fe, fi, late, _) = consistency_of(base.clone(), 50.0, Some(1000));
    let (fe0, fi0, late0, _) = consistency_of(EkfConfig { lane_dense_start: 0.0, ..base }, 50.0, Some(1000));
    eprintln!("dense start against none: NEES {fe:.3} / {fe0:.3}, NIS {fi:.3} / {fi0:.3}, {late:.3} / {late0:.3} deg");
    assert!(fe > fe0 + 0.05 && fi >= fi0 - 0.01, "NEES {fe} against {fe0}, NIS {fi} against {fi0}");
    assert!(late < 0.95 * late0, "{late} deg against {late0} deg");
}

#[test]
fn accelerometer_noise_and_absence_degrade_the_estimate() {
    use skyhose::scenario::sensors::SensorSet;
    let sc = common::scenario("setpoint-2quad");
    let mut rows = Vec::new();
    for (label, sigma, accel) in [("0.1", 0.1, true), ("0.3", 0.3, true), ("1.0", 1.0, true), ("none", 0.1, false)] {
        let mut telemetry = TelemetryConfig::default();
        telemetry.noise.specific_force = sigma;
        telemetry.sensors = SensorSet { specific_force: accel, ..SensorSet::default() };
        let mut cfg = EkfConfig::default();
        cfg.noise.specific_force = sigma;
        let run = watch(&sc, telemetry, cfg, 4.0);
        let (r15, r3) = (at(&run, 1.5).0, at(&run, 3.0).0);
        eprintln!("accelerometer sigma {label} m/s^2: RMS link angle error {r15:.2} deg at 1.5 s, {r3:.2} deg at 3 s");
        rows.push(r3);
    }
    assert!(rows[0] < rows[3], "the accelerometer must help: {rows:?}");
    assert!(rows[0] <= rows[2] * 1.05, "noisier accelerometer should not help: {rows:?}");
}

/// A two-rate chain just started, or with its next job out, holds the measurements past
/// its end back for that job (the mean predicted on) instead of falling back on a dense
/// update on the caller's thread; once the job is in they are used, and a chain whose job
/// failed falls back as before.
#[test]
fn measurements_past_the_chain_wait_for_its_job_and_a_failed_job_falls_back() {
    let sc = common::scenario("setpoint-2quad");
    let p = &sc.system;
    let cfg = EkfConfig { lane_window: 5, lane_dense_start: 0.0, ..EkfConfig::default() };
    let mut filter = HoseFilter::new(p, cfg, 0.0, sc.initial.clone());
    let points = sc.initial.positions(p);
    // Each vehicle's position and attitude every 20 ms.
    let offer = |filter: &mut HoseFilter, t: f64| {
        for (j, q) in p.quads().iter().enumerate() {
            for observation in [Observation::Position(points[q.index]), Observation::Attitude(sc.initial.R[j])] {
                filter.push(Measurement { t, quad: j, observation }).unwrap();
            }
        }
    };
    offer(&mut filter, 0.02);
    filter.estimate(0.02);
    let horizon = filter.lane_horizon().expect("the chain started at the first update");
    assert!(horizon < 0.1, "{horizon}");
    for k in 2..=10 {
        offer(&mut filter, k as f64 * 0.02);
    }
    // Just started, no job taken: what is past the chain waits.
    filter.estimate(0.2);
    assert!(
        filter.belief().t <= horizon + 1e-9 && filter.waiting().0 > 0,
        "{} {:?}",
        filter.belief().t,
        filter.waiting()
    );
    assert_eq!(filter.lane_restarts(), 0);
    // With the job out, still; with it in, used.
    let (generation, job) = filter.take_covariance_job().expect("a job for the chain");
    filter.estimate(0.2);
    assert!(filter.belief().t <= horizon + 1e-9, "{}", filter.belief().t);
    filter.install_covariance(generation, job.run());
    let longer = filter.lane_horizon().unwrap();
    assert!(longer > horizon + 0.05, "{longer} after {horizon}");
    filter.estimate(longer);
    assert!(filter.belief().t > horizon && filter.lane_restarts() == 0, "{}", filter.belief().t);
    // A failed job: the chain runs out and a dense update starts a new one.
    let (generation, _) = filter.take_covariance_job().expect("the next job");
    filter.install_covariance(generation, None);
    for k in 11..=(longer / 0.02).ceil() as usize + 3 {
        offer(&mut filter, k as f64 * 0.02);
    }
    filter.estimate(longer + 0.06);
    assert_eq!(filter.lane_restarts(), 1, "fell back once");
    assert!(filter.belief().t > longer, "{} after the chain's end {longer}", filter.belief().t);
}
