//! `serve` closes the loop over UDP: the emulated fleet on loopback sockets (sensor noise and
//! 20 ms latency each way), the service's estimator and cascaded LQR on what it hears,
//! setpoints, TIMESYNC and the offboard handshake back. Judged on the emulator's true
//! state, which the service never sees.

mod common;

use std::net::SocketAddr;

use skyhose::emulator::{Fleet, Mode, udp};
use skyhose::estimate::telemetry::TelemetryConfig;
use skyhose::service::{ServeConfig, ServeReport, VehicleEndpoint, serve};

fn free_port() -> SocketAddr {
    let s = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    s.local_addr().unwrap()
}

/// One flight at a time: two real-time serve + emulator pairs on a 2-core machine disturb
/// each other's timing (a clean-clone CI run, the two side by side: 2.7 cm; alone, 0.7 and
/// 1.1 cm).
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Runs serve (at `rate`) against the emulated fleet of `name` for `seconds`.
fn fly(name: &str, seconds: f64, rate: f64, cut: Option<(usize, f64)>) -> (ServeReport, udp::UdpStats, Fleet) {
    fly_with(name, seconds, rate, cut, None)
}

/// [`fly`] with a tick's work past `loop_stall` seconds a loop stall (None: the default).
fn fly_with(
    name: &str,
    seconds: f64,
    rate: f64,
    cut: Option<(usize, f64)>,
    loop_stall: Option<f64>,
) -> (ServeReport, udp::UdpStats, Fleet) {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let sc = common::scenario(name);
    let listen: Vec<SocketAddr> = (0..sc.system.n_q()).map(|_| free_port()).collect();
    let mut fleet = Fleet::new(&sc.plant, sc.initial.clone(), 1, skyhose::control::DEFAULT_THRUST_FACTOR);
    fleet.set_sensors(TelemetryConfig::default());
    let emu_cfg =
        udp::UdpConfig { gcs: listen.clone(), dt: sc.run.dt, duration: Some(seconds + 1.0), cut, signing: None };
    let vehicles = listen.iter().enumerate().map(|(j, &a)| VehicleEndpoint { listen: a, sysid: 1 + j as u8 }).collect();
    let serve_cfg = ServeConfig {
        forward: Vec::new(),
        vehicles,
        duration: Some(seconds),
        rate,
        profile: Default::default(),
        status: None,
        tlog: None,
        journal: None,
        // No site: the scenario's formation hangs below z = 0.
        limits: skyhose::safety::Limits::unbounded(),
        loop_stall,
        ..Default::default()
    };
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap();
    let (report, (stats, fleet)) = rt.block_on(async {
        let (done_tx, done_rx) = tokio::sync::oneshot::channel::<()>();
        let service = tokio::spawn({
            let sc = sc.clone();
            async move {
                let r = serve(&sc, serve_cfg, std::future::pending()).await;
                let _ = done_tx.send(());
                r
            }
        });
        // The vehicles start a moment later, as real ones would come up after the GCS.
        tokio::time::sleep(std::time::Duration::from_millis(100)).await;
        let emulator = tokio::spawn(udp::run(fleet, emu_cfg, async {
            let _ = done_rx.await;
        }));
        (service.await.unwrap().unwrap(), emulator.await.unwrap().unwrap())
    });
    (report, stats, fleet)
}

#[test]
fn serve_holds_setpoint_2quad_over_udp_at_50_hz_with_noisy_late_telemetry() {
    const SECONDS: f64 = 20.0;
    let (report, stats, fleet) = fly("setpoint-2quad", SECONDS, 50.0, None);
    let sc = common::scenario("setpoint-2quad");
    let d = sc.trajectory.as_ref().unwrap().sample(&sc.system, 0.0).unwrap();
    let s = fleet.state();
    let x0 = (s.x0 - d.x[0]).norm();
    let psi_q = s.q.iter().zip(&d.q).map(|(q, qd)| 1.0 - qd.dot(q)).fold(0.0, f64::max);
    eprintln!(
        "serve over udp: {} ticks, {} telemetry, {} setpoints, offboard at {:?}; emulator {stats:?}; \
         truth at {:.2} s: |x0 - x0d| = {x0:.3e} m, max Psi_q = {psi_q:.3e}",
        report.ticks,
        report.telemetry,
        report.setpoints,
        report.offboard_at,
        fleet.time()
    );
    // The run ends leaving the team holding on its own (acknowledged).
    assert!(fleet.autopilots().iter().all(|a| a.mode() == Mode::Hold), "{:?}", report.held);
    assert_eq!(report.held, vec![true, true]);
    assert!(report.offboard_at.iter().all(|t| t.is_some_and(|t| t < 3.0)), "{:?}", report.offboard_at);
    // 50 Hz for ~19.9 s on a shared machine: at least 80 % of the ticks.
    assert!(report.ticks as f64 > 0.8 * 50.0 * (SECONDS - 0.2), "{}", report.ticks);
    assert_eq!(report.withheld, 0);
    eprintln!(
        "control deadline: {} of {} ticks missed their 20 ms ({:?}); longest {:?}",
        report.miss_causes.total(),
        report.ticks,
        report.miss_causes,
        report.longest_tick
    );
    // A link lost (a starved emulator or service: once, under a busy loop on each core)
    // stops the setpoints: say so before counting them.
    assert!(
        report.link_lost.iter().all(Option::is_none),
        "link lost {:?}; misses {:?}",
        report.link_lost,
        report.miss_causes
    );
    assert_eq!(report.setpoints, 2 * report.ticks, "held {:?}", report.held);
    // A shared 2-core machine: a few misses may happen; most ticks are on time.
    assert!(report.miss_causes.total() * 20 < report.ticks, "{} misses", report.miss_causes.total());
    assert!(x0 <= 0.02 && psi_q <= 1e-3, "x0 {x0} psi_q {psi_q}");
}

#[test]
fn a_tick_past_the_stall_bound_holds_the_team_on_its_own() {
    // A bound of 0.1 ms: every tick's own work (the estimate, the LQR, the setpoints) is past
    // it, so the first tick that flies stalls, by the loop's own clock.
    let (report, _, fleet) = fly_with("setpoint-2quad", 3.0, 50.0, None, Some(1e-4));
    eprintln!(
        "stalls {} (first {:?}), {} ticks, {} setpoints, link lost {:?}",
        report.stalls.len(),
        report.stalls.first(),
        report.ticks,
        report.setpoints,
        report.link_lost
    );
    let (t, work) = *report.stalls.first().expect("a stall was seen");
    assert!(t < 1.0 && work > 1e-4, "{t} {work}");
    // Held at the first stall: the team gets its own hold, no more attitude setpoints.
    assert!(report.setpoints <= 2 * 2, "{} setpoints", report.setpoints);
    assert!(report.ticks > 100, "{}", report.ticks);
    assert!(fleet.autopilots().iter().all(|a| a.mode() == Mode::Hold));
    assert!(report.link_lost.iter().all(Option::is_none), "{:?}", report.link_lost);
}

#[test]
fn a_vehicle_that_stops_sending_is_detected_within_half_a_second() {
    let (report, stats, fleet) = fly("setpoint-3quad", 6.0, 100.0, Some((1, 4.0)));
    let cut = stats.cut_at.expect("the cut happened");
    let lost = report.link_lost[1].expect("detected");
    let started = report.started.unwrap();
    let delay = (started + std::time::Duration::from_secs_f64(lost)).saturating_duration_since(cut).as_secs_f64();
    eprintln!("link cut at emulator t = 4 s; detected {delay:.3} s later; link_lost {:?}", report.link_lost);
    assert!(delay <= 0.5, "{delay}");
    assert!(report.link_lost[0].is_none() && report.link_lost[2].is_none());
    // The cut vehicle no longer hears setpoints: its own failsafe leaves OFFBOARD after 1 s.
    assert_ne!(fleet.autopilots()[1].mode(), Mode::Offboard);
}
