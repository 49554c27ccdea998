//! An engaged air start that settles first (`[control] settle_first`): the flight manager
//! leaves the vehicles on their own position hold while the estimate settles, sends them no
//! setpoint meanwhile, then takes the team on the LQR where it is (the formation held at the
//! estimated x₀), so the scenario's perturbation is never flown as a setpoint transient.
//! Engaged at once, the same start is on the LQR from the first tick.

mod common;

use std::ops::ControlFlow;

use skyhose::emulator::{Fleet, Mode};
use skyhose::safety::Limits;
use skyhose::service::flight::{FlightManager, TeamMode};
use skyhose::service::virtual_mission::fly_manager_until;

/// Flies the air start for `seconds`: (when the LQR took the team, its reason, the largest
/// commanded thrust fraction over any vehicle, whether a setpoint reached a vehicle before
/// the LQR took it, x₀ at the take-over and the desired x₀ after it).
fn air_start(settle_first: bool, seconds: f64) -> (Option<f64>, String, f64, bool, [f64; 3], [f64; 3]) {
    let sc = common::scenario("setpoint-2quad");
    let p = sc.system.clone();
    let mut fleet = Fleet::new(&p, sc.initial.clone(), 1, skyhose::control::DEFAULT_THRUST_FACTOR);
    fleet.set_sensors(sc.telemetry.clone());
    let core = skyhose::service::ControlCore::new(&sc).unwrap();
    let eq = sc.equilibrium.clone().unwrap();
    let mut fm = FlightManager::new(core, vec![1, 2], Default::default(), eq, Limits::unbounded(), true);
    if settle_first {
        fm = fm.settling_first();
    }
    let (mut engaged, mut why, mut peak, mut early) = (None, String::new(), 0.0f64, false);
    let (mut x0_then, mut x0d) = ([0.0; 3], [0.0; 3]);
    fly_manager_until(&mut fleet, &mut fm, 1, seconds, 1e-3, 10, |t, fm, fleet| {
        let (mode, _, reason) = fm.mode();
        if engaged.is_none() && mode == TeamMode::Flying {
            engaged = Some(t);
            why = reason.to_string();
            x0_then = fleet.state().x0.into();
        }
        if engaged.is_none() && fleet.autopilots().iter().any(|a| !matches!(a.mode(), Mode::Hold)) {
            early = true;
        }
        if engaged.is_some() {
            let (reference, origin) = fm.core().reference();
            x0d = reference.x0.jet(t - origin, 0).value().into();
        }
        for a in fleet.autopilots() {
            if let Some((_, u)) = a.attitude_setpoint() {
                peak = peak.max(u);
            }
        }
        ControlFlow::Continue(())
    });
    (engaged, why, peak, early, x0_then, x0d)
}

#[test]
fn the_team_is_taken_over_where_it_hangs_once_the_estimate_has_settled() {
    let (at, why, peak, early, x0_then, x0d) = air_start(true, 12.0);
    let (at_once, _, peak_at_once, _, _, _) = air_start(false, 12.0);
    eprintln!(
        "settling first: LQR at {at:?} s ({why}), peak thrust {peak:.3}, x0 then {x0_then:?}, held at {x0d:?}; \
         engaged at once: at {at_once:?} s, peak thrust {peak_at_once:.3}"
    );
    let at = at.expect("the LQR takes the team");
    assert!(at >= skyhose::service::flight::TAKEOFF_SETTLE, "not before the estimate has settled: {at}");
    assert!(why.contains("settled on the vehicles' own hold"), "{why}");
    assert!(!early, "no vehicle leaves its own hold before the take-over");
    let held = nalgebra::Vector3::from(x0d) - nalgebra::Vector3::from(x0_then);
    assert!(held.norm() < 0.05, "the formation is held where the team is: {held:?}");
    assert!(at_once.is_some_and(|t| t < 0.1), "engaged at once from the first tick");
}
