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

/// Moves a span's link directions along random admissible directions (keeping both supports
/// fixed) by a step of size `eps`, and returns the new points.
fn perturb_span(
    p: &skyhose::model::SystemParams,
    x: &[Vector3<f64>],
    q: &[Vector3<f64>],
    (a, b): (usize, usize),
    rng: &mut common::Rng,
    eps: f64,
) -> Vec<Vector3<f64>> {
    use nalgebra::{DMatrix, DVector};
    use skyhose::math::so3::{hat, rotate};
    let links: Vec<usize> = (a + 1..=b).collect();
    // Closure map: rotation vectors ξ_i of the links -> change of the span end, −Σ l_i q̂_i ξ_i.
    let jacobian = |q: &[Vector3<f64>]| {
        let mut m = DMatrix::<f64>::zeros(3, 3 * links.len());
        for (c, &i) in links.iter().enumerate() {
            m.view_mut((0, 3 * c), (3, 3)).copy_from(&(-hat(&q[i - 1]) * p.l(i)));
        }
        m
    };
    let mut q = q.to_vec();
    let j = jacobian(&q);
    let xi = DVector::from_fn(3 * links.len(), |_, _| rng.uniform(-1.0, 1.0));
    let pinv = j.clone().pseudo_inverse(1e-12).unwrap();
    let mut xi = &xi - &pinv * (&j * &xi);
    xi *= eps / xi.norm();
    for (c, &i) in links.iter().enumerate() {
        q[i - 1] = rotate(&Vector3::new(xi[3 * c], xi[3 * c + 1], xi[3 * c + 2]), &q[i - 1]);
    }
    // Newton on the closure so that the span still ends on its support.
    for _ in 0..8 {
        let end: Vector3<f64> = x[a] + links.iter().map(|&i| q[i - 1] * p.l(i)).sum::<Vector3<f64>>();
        let r = x[b] - end;
        let j = jacobian(&q);
        let step = j.clone().pseudo_inverse(1e-12).unwrap() * DVector::from_column_slice(r.as_slice());
        for (c, &i) in links.iter().enumerate() {
            q[i - 1] = rotate(&Vector3::new(step[3 * c], step[3 * c + 1], step[3 * c + 2]), &q[i - 1]);
        }
    }
    let mut out = x.to_vec();
    for &i in &links {
        out[i] = out[i - 1] + q[i - 1] * p.l(i);
    }
    assert!((out[b] - x[b]).norm() < 1e-12, "closure after perturbation");
    out
}

#[test]
fn the_hanging_shape_minimises_potential_energy() {
    let mut rng = common::Rng::new(3);
    for name in ["setpoint-2quad", "setpoint-3quad"] {
        let sc = common::scenario(name);
        let p = &sc.system;
        let eq = sc.equilibrium.unwrap();
        let potential = |x: &[Vector3<f64>]| -> f64 { x.iter().zip(p.m_bar()).map(|(x, m)| m * p.g() * x.z).sum() };
        let u0 = potential(&eq.x);
        let supports: Vec<usize> = p.quads().iter().map(|q| q.index).collect();
        let mut smallest = f64::INFINITY;
        for _ in 0..50 {
            let mut x = eq.x.clone();
            for w in supports.windows(2) {
                x = perturb_span(p, &x, &eq.q, (w[0], w[1]), &mut rng, 0.05);
            }
            let du = potential(&x) - u0;
            smallest = smallest.min(du);
            assert!(du > 0.0, "{name}: a perturbation lowered the potential by {du:e} J");
        }
        eprintln!("{name}: smallest rise of the potential over 50 perturbations: {smallest:.3e} J");
    }
}
