//! `serve` closes the loop over UDP: the emulated fleet on loopback sockets, the service's
//! estimator and cascaded LQR on what it hears, setpoints and the offboard handshake back.
//! Judged on the emulator's true state, which the service never sees.

mod common;

use std::net::SocketAddr;

use skyhose::emulator::{Fleet, Mode, udp};
use skyhose::service::{ServeConfig, serve};

const SECONDS: f64 = 20.0;

fn free_port() -> SocketAddr {
    let s = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    s.local_addr().unwrap()
}

#[test]
fn serve_holds_the_formation_over_udp_on_its_own_estimate() {
    let sc = common::scenario("setpoint-3quad");
    let listen: Vec<SocketAddr> = (0..sc.system.n_q()).map(|_| free_port()).collect();
    let fleet = Fleet::new(&sc.plant, sc.initial.clone(), 1, skyhose::control::DEFAULT_THRUST_FACTOR);
    let emu_cfg = udp::UdpConfig { gcs: listen.clone(), dt: sc.run.dt, duration: Some(SECONDS + 1.0) };
    let serve_cfg = ServeConfig { listen, first_sysid: 1, duration: Some(SECONDS) };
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
    let p = &sc.system;
    let d = sc.trajectory.as_ref().unwrap().sample(p, 0.0).unwrap();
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
    assert!(fleet.autopilots().iter().all(|a| a.mode() == Mode::Offboard));
    assert!(report.offboard_at.iter().all(|t| t.is_some_and(|t| t < 3.0)), "{:?}", report.offboard_at);
    // 100 Hz for ~14.9 s on a shared machine: at least 80 % of the ticks.
    assert!(report.ticks as f64 > 0.8 * 100.0 * (SECONDS - 0.2), "{}", report.ticks);
    assert_eq!(report.withheld, 0);
    assert_eq!(report.setpoints, 3 * report.ticks);
    assert!(x0 < 0.05 && psi_q < 1e-2, "x0 {x0} psi_q {psi_q}");
}
