//! The flight manager flown against the emulated fleet in virtual time: the same frames,
//! codec and [`FlightManager`] as `serve`, with in-memory queues for the sockets and the
//! plant's clock for the wall clock. Deterministic: missions, take-offs and safety responses
//! can be judged over tens of seconds in a test, and a fault found in a real run replayed.

use std::ops::ControlFlow;

use mavlink::MavHeader;

use super::flight::FlightManager;
use crate::emulator::Fleet;
use crate::link::codec::{decode, from_frame, to_frame};
use crate::link::gcs::{GCS_COMPID, GCS_SYSID};
use crate::link::health::LinkHealth;

/// Flies `fleet` under `fm` from plant time `fleet.time()` for `seconds`, a control tick
/// every `tick_every` plant steps of `dt`. Vehicle j is system `first_sysid + j`. `each_tick`
/// runs after every tick (commands, observations); ground time is the plant's.
pub fn fly_manager(
    fleet: &mut Fleet,
    fm: &mut FlightManager,
    first_sysid: u8,
    seconds: f64,
    dt: f64,
    tick_every: usize,
    mut each_tick: impl FnMut(f64, &mut FlightManager, &Fleet),
) {
    fly_manager_until(fleet, fm, first_sysid, seconds, dt, tick_every, |t, fm, fleet| {
        each_tick(t, fm, fleet);
        ControlFlow::Continue(())
    });
}

/// [`fly_manager`], ended early when `each_tick` breaks (which may also change the fleet:
/// a fault injected at a moment of the mission); returns the plant time it stopped.
pub fn fly_manager_until(
    fleet: &mut Fleet,
    fm: &mut FlightManager,
    first_sysid: u8,
    seconds: f64,
    dt: f64,
    tick_every: usize,
    mut each_tick: impl FnMut(f64, &mut FlightManager, &mut Fleet) -> ControlFlow<()>,
) -> f64 {
    let n_q = fleet.autopilots().len();
    let gcs = MavHeader { system_id: u32::from(GCS_SYSID), component_id: GCS_COMPID, sequence: 0 };
    let mut health = vec![LinkHealth::default(); n_q];
    let mut sequence = vec![0u8; n_q];
    let mut inbox: Vec<(usize, Vec<u8>)> = Vec::new();
    let steps = (seconds / dt).round() as usize;
    for k in 0..steps {
        let t = fleet.time();
        for (j, msg) in fleet.telemetry() {
            let header = MavHeader { system_id: u32::from(first_sysid) + j as u32, component_id: 1, sequence: 0 };
            inbox.push((j, to_frame(header, &msg)));
        }
        if k % tick_every.max(1) == 0 {
            for (j, bytes) in inbox.drain(..) {
                let Ok((_, msg)) = from_frame(&bytes) else { continue };
                health[j].heard(t, sequence[j]);
                sequence[j] = sequence[j].wrapping_add(1);
                if let Ok(telemetry) = decode(&msg) {
                    fm.heard(j, t, &msg, &telemetry);
                }
            }
            let reports: Vec<_> = health.iter().map(|h| h.report(t)).collect();
            for (j, msg) in fm.tick(t, &reports) {
                let Ok((_, msg)) = from_frame(&to_frame(gcs, &msg)) else { continue };
                for reply in fleet.receive(j, (GCS_SYSID, GCS_COMPID), &msg) {
                    let header =
                        MavHeader { system_id: u32::from(first_sysid) + j as u32, component_id: 1, sequence: 0 };
                    inbox.push((j, to_frame(header, &reply)));
                }
            }
            if each_tick(t, fm, fleet).is_break() {
                return t;
            }
        }
        fleet.step(dt);
    }
    fleet.time()
}
