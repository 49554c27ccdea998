//! Static equilibria of the shipped formations: balance, closure, and the round trip
//! through the flat outputs.

mod common;

use nalgebra::Vector3;
use skyhose::flatness::Equilibrium;

#[test]
fn shipped_equilibria_balance_and_close() {
    for name in common::SHIPPED {
        let sc = common::scenario(name);
        let p = &sc.system;
        let eq = sc.equilibrium.unwrap();
        let residual = eq.force_residual(p);
        assert!(residual <= 1e-10, "{name}: force residual {residual:e} N");
        // Closure: the shape's points are the chained links, and the quadrotors sit on them.
        for i in 1..=p.n() {
            let link = eq.x[i] - eq.x[i - 1];
            assert!((link.norm() - p.l(i)).abs() <= 1e-12, "{name}: link {i} length");
            assert!(eq.T[i - 1].dot(&eq.q[i - 1]) > 0.0, "{name}: link {i} in compression");
        }
        for q in &eq.quads {
            assert!((q.R.column(2) * q.f - q.thrust_vector).norm() < 1e-12);
        }
    }
}

#[test]
fn formations_close_on_the_requested_positions() {
    let sc = common::scenario("setpoint-3quad");
    let p = &sc.system;
    let targets = [Vector3::new(0.0, 0.0, 0.0), Vector3::new(0.8, 0.0, 0.0), Vector3::new(1.6, 0.0, 0.0)];
    let eq = Equilibrium::from_positions(p, &targets, &[0.0; 3]).unwrap();
    for (q, target) in eq.quads.iter().zip(&targets) {
        assert!((eq.x[q.index] - target).norm() <= 1e-12, "{:?}", eq.x[q.index] - target);
    }
    // An asymmetric, tilted formation also closes.
    let targets = [Vector3::new(0.0, 0.0, 0.0), Vector3::new(0.5, 0.4, 0.3), Vector3::new(1.1, 0.2, -0.4)];
    let eq = Equilibrium::from_positions(p, &targets, &[0.3, -0.2, 1.0]).unwrap();
    for (q, target) in eq.quads.iter().zip(&targets) {
        assert!((eq.x[q.index] - target).norm() <= 1e-12);
    }
    assert!(eq.force_residual(p) <= 1e-10);
}

#[test]
fn the_flat_outputs_of_an_equilibrium_reproduce_it() {
    let sc = common::scenario("setpoint-3quad");
    let p = &sc.system;
    let eq = sc.equilibrium.unwrap();
    let tensions: Vec<Vector3<f64>> = p.quads().iter().filter(|q| q.index < p.n()).map(|q| eq.T[q.index]).collect();
    let again = Equilibrium::from_flat_outputs(p, &eq.x[0], &tensions, &[0.0; 3]).unwrap();
    for k in 0..=p.n() {
        assert!((again.x[k] - eq.x[k]).norm() < 1e-12);
    }
}
