//! Long hoses are stiff: the stable-step estimate keeps the explicit integrator stable.

mod common;

use skyhose::bench::two_quad_system;
use skyhose::model::{ChainDynamics, energy};
use skyhose::sim::stability::highest_frequency;
use skyhose::sim::{Accuracy, RunOutcome, RunSettings, run_open_loop, stable_step};

#[test]
fn a_1000_link_hose_needs_and_gets_a_smaller_step() {
    let (p, s0, inputs) = two_quad_system(1000, 1.0, 1.0);
    let w = highest_frequency(&p, &s0, &inputs);
    let dt = stable_step(&p, &s0, &inputs, 1e-3);
    assert!(dt < 1e-3 && (dt * w - 1.0).abs() < 1e-12, "dt = {dt}, w = {w}");
    let e0 = energy::total(&p, &s0);
    let settings = RunSettings { duration: 0.5, dt, sample_every: usize::MAX, accuracy: Accuracy::Default };
    let mut s = s0.clone();
    let outcome = run_open_loop(&p, ChainDynamics::new(), &mut s, &inputs, &[], &settings, |_| {});
    assert!(matches!(outcome, RunOutcome::Completed { .. }));
    let forces = skyhose::bench::thrust_forces(&p, &s0, &inputs);
    let de = (energy::total(&p, &s) + energy::constant_force_potential(&p, &s, &forces)
        - e0
        - energy::constant_force_potential(&p, &s0, &forces))
    .abs()
        / energy::energy_scale(&p);
    eprintln!("n = 1000: w_max = {w:.0} rad/s, dt = {:.3} ms, energy drift {de:.2e} over 0.5 s", dt * 1e3);
    assert!(de < 1e-5, "{de:e}");
}

#[test]
fn the_paper_systems_are_fine_at_the_default_step() {
    for name in common::SHIPPED {
        let sc = common::scenario(name);
        assert_eq!(stable_step(&sc.system, &sc.initial, &sc.inputs, 1e-3), 1e-3, "{name}");
    }
}
