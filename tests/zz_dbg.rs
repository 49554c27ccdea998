mod common;
use skyhose::config::schema::ControllerKind;
use skyhose::scenario::{EstimatorKind, StateSource, build_controller, fly};
#[test]
#[ignore]
fn dbg() {
    let mut sc = common::scenario(&std::env::var("SC").unwrap_or("setpoint-2quad".into()));
    sc.run.duration = 4.0;
    sc.telemetry.seed = std::env::var("SEED").map(|s| s.parse().unwrap()).unwrap_or(1);
    let mut c = build_controller(&sc, ControllerKind::Lqr, |_| {}).unwrap();
    let mut src = StateSource::new(&sc, EstimatorKind::Ekf, Default::default());
    let r = fly(&sc, c.as_mut(), &mut src, 10, &[], |_| {}).unwrap();
    for k in (0..r.t.len()).step_by(20) {
        eprintln!(
            "t {:.2} x0err {:.3e} est_rms {:.2} est_x0 {:.3e} thrust {:.2} {:.2} psiR {:.2e}",
            r.t[k],
            r.x0_error[k],
            r.estimate_link_rms[k],
            r.estimate_x0_error[k],
            r.thrust[0][k],
            r.thrust[1][k],
            r.psi_R[0][k]
        );
    }
    eprintln!("{:?}", src.filter().unwrap().health(2.0));
}
#[test]
#[ignore]
fn dbg_watch_nominal() {
    // LQR on truth; EKF starting at the nominal shape.
    let sc = common::scenario(&std::env::var("SC").unwrap_or("setpoint-2quad".into()));
    let kind = if std::env::var("OL").is_ok() { ControllerKind::OpenLoop } else { ControllerKind::Lqr };
    let mut c = build_controller(&sc, kind, |_| {}).unwrap();
    // A state source that starts nominal, but feed the controller truth: emulate with Ekf source and ignore its output.
    let mut src = StateSource::new(&sc, EstimatorKind::Ekf, Default::default());
    let p = &sc.system;
    let mut x = sc.initial.clone();
    let mut integ = skyhose::sim::Rkmk4::new(p, skyhose::model::ChainDynamics::new());
    let mut u = skyhose::model::Inputs::zeros(2);
    for k in 0..3000 {
        let t = k as f64 * 1e-3;
        let est = src.observe(&sc, t, &x).clone();
        c.control(t, &x, &mut u);
        src.command(&sc, t, &x, &u);
        if k % 200 == 0 {
            let a: Vec<f64> =
                x.q.iter().zip(&est.q).map(|(a, b)| a.dot(b).clamp(-1.0, 1.0).acos().to_degrees()).collect();
            eprintln!(
                "t {t:.1} rms {:.2} x0 err {:.3} per link {:?} {:?}",
                (a.iter().map(|v| v * v).sum::<f64>() / a.len() as f64).sqrt(),
                (est.x0 - x.x0).norm(),
                a.iter().map(|v| format!("{v:.1}")).collect::<Vec<_>>(),
                src.filter().unwrap().health(t)
            );
        }
        integ.step(p, &mut x, &u, &[], 1e-3);
    }
    eprintln!("{:?}", src.filter().unwrap().health(3.0));
}
#[test]
#[ignore]
fn dbg_sampled() {
    use skyhose::model::{Inputs, State};
    let sc = common::scenario("trajectory-2quad");
    let mut c = build_controller(&sc, ControllerKind::OpenLoop, |_| {}).unwrap();
    let mut src = StateSource::new(&sc, EstimatorKind::Ekf, Default::default());
    let mut state = sc.initial.clone();
    let mut settings = sc.run;
    settings.duration = 0.4;
    settings.sample_every = 100;
    let mut law = |t: f64, s: &State, out: &mut Inputs| {
        let est = src.observe(&sc, t, s).clone();
        c.control(t, &est, out);
        src.command(&sc, t, s, out);
        if (t * 1000.0).round() as i64 % 10 == 0 {
            let f = src.filter().unwrap();
            eprintln!(
                "t {t:.2} x0 est err {:.4} sigma {:.1} last {:?} {:?}",
                (est.x0 - s.x0).norm(),
                skyhose::scenario::estimation_sigma(f),
                f.last_update(),
                f.health(t)
            );
        }
    };
    let _ = skyhose::sim::run_sampled(
        &sc.plant,
        skyhose::model::ChainDynamics::new(),
        &mut state,
        &mut law,
        skyhose::sim::Sampling::Hold { every: 1 },
        &[],
        &settings,
        |_| {},
    );
}
#[test]
#[ignore]
fn dbg_zero_noise() {
    use skyhose::estimate::{EkfConfig, HoseFilter};
    use skyhose::scenario::sensors::{Telemetry, TelemetryConfig};
    let sc = common::scenario("trajectory-2quad");
    let p = &sc.system;
    let mut c = build_controller(&sc, ControllerKind::OpenLoop, |_| {}).unwrap();
    let mut tc = TelemetryConfig::default();
    tc.noise.position = 1e-9;
    tc.noise.velocity = 1e-9;
    tc.noise.attitude = 1e-9;
    tc.noise.body_rates = 1e-9;
    tc.noise.specific_force = 1e-9;
    let mut tel = Telemetry::new(p, tc);
    let mut f = HoseFilter::new(p, EkfConfig::default(), 0.0, sc.initial.clone());
    let mut x = sc.initial.clone();
    let mut integ = skyhose::sim::Rkmk4::new(p, skyhose::model::ChainDynamics::new());
    let mut u = skyhose::model::Inputs::zeros(2);
    for k in 0..300 {
        let t = k as f64 * 1e-3;
        for m in tel.deliver(t) {
            let _ = f.push(m);
        }
        let est = f.estimate(t).clone();
        c.control(t, &est, &mut u);
        f.set_inputs(t, &u);
        tel.sample(p, t, &x, &u);
        if k % 50 == 0 {
            eprintln!("t {t:.2} x0 err {:.2e} {:?}", (est.x0 - x.x0).norm(), f.health(t));
        }
        integ.step(p, &mut x, &u, &[], 1e-3);
    }
}
