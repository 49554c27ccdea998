//! The hose as the ground knows it before take-off and after landing: the vehicles stand
//! where their positions say, the hose lies on the ground between them. The filter's model
//! has no ground contact, so its estimate there would be a hose hanging below the ground;
//! this is what is published instead, flagged `on_ground` (its shape between the vehicles is
//! not measured: the points are laid evenly on the ground between the vehicles carrying them,
//! and straight beyond the end vehicles). Pure.

use nalgebra::Vector3;

use crate::model::SystemParams;

/// Hose points x_0..x_n on the ground, given each vehicle's measured position (where it
/// stands is the ground; None if not heard: its point falls back on the filter's
/// `fallback`).
pub fn lying_points(
    p: &SystemParams,
    vehicles: &[Option<Vector3<f64>>],
    fallback: &[Vector3<f64>],
) -> Vec<Vector3<f64>> {
    let n = p.n();
    let anchors: Vec<(usize, Vector3<f64>)> = p
        .quads()
        .iter()
        .enumerate()
        .map(|(j, q)| (q.index, vehicles.get(j).copied().flatten().unwrap_or(fallback[q.index])))
        .collect();
    let mut x = vec![Vector3::zeros(); n + 1];
    for w in anchors.windows(2) {
        let ((a, xa), (b, xb)) = (w[0], w[1]);
        for (i, xi) in x.iter_mut().enumerate().take(b + 1).skip(a) {
            let s = (i - a) as f64 / (b - a).max(1) as f64;
            *xi = xa + (xb - xa) * s;
        }
    }
    // Beyond the end vehicles: straight on, link by link, away from the team.
    let (first, last) = (anchors[0], anchors[anchors.len() - 1]);
    let away = |from: Vector3<f64>, to: Vector3<f64>, default: Vector3<f64>| {
        let d = Vector3::new(from.x - to.x, from.y - to.y, 0.0);
        if d.norm() > 1e-9 { d / d.norm() } else { default }
    };
    let out_first = away(first.1, last.1, -Vector3::x());
    let out_last = away(last.1, first.1, Vector3::x());
    x[first.0] = first.1;
    for i in (0..first.0).rev() {
        x[i] = x[i + 1] + out_first * p.lengths()[i];
    }
    x[last.0] = last.1;
    for i in last.0 + 1..=n {
        x[i] = x[i - 1] + out_last * p.lengths()[i - 1];
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{QuadrotorSpec, SystemSpec};

    #[test]
    fn the_hose_lies_between_and_beyond_its_vehicles_at_their_height() {
        let quad = |index| QuadrotorSpec { index, mass: 1.0, inertia: nalgebra::Matrix3::identity() * 0.01 };
        let spec = SystemSpec {
            lengths: vec![0.1; 6],
            masses: vec![0.01; 7],
            quadrotors: vec![quad(1), quad(4)],
            gravity: 9.81,
            tether: None,
        };
        let p = SystemParams::new(spec).unwrap();
        let fallback = vec![Vector3::new(0.0, 0.0, -5.0); 7];
        let at = [Some(Vector3::new(0.0, 0.0, 0.2)), Some(Vector3::new(0.3, 0.0, 0.2))];
        let x = lying_points(&p, &at, &fallback);
        assert!(x.iter().all(|xi| (xi.z - 0.2).abs() < 1e-12), "on the ground the vehicles stand on: {x:?}");
        assert!((x[1] - at[0].unwrap()).norm() < 1e-12 && (x[4] - at[1].unwrap()).norm() < 1e-12);
        assert!((x[2].x - 0.1).abs() < 1e-12 && (x[0].x + 0.1).abs() < 1e-12 && (x[6].x - 0.5).abs() < 1e-12, "{x:?}");
        // A vehicle not heard yet: the filter's point stands in.
        let x = lying_points(&p, &[None, at[1]], &fallback);
        assert_eq!(x[1].z, -5.0);
    }
}
