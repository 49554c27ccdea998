//! Jets (truncated Taylor series) against closed forms and against finite differences.

use nalgebra::Complex;
use skyhose::math::jet::{Jet, Jet3, factorial};

const ORDER: usize = 30;

fn assert_coefficients(name: &str, got: &Jet, want: impl Fn(usize) -> f64) {
    for k in 0..=ORDER {
        let w = want(k);
        let err = (got.coefficients()[k] - w).abs() / w.abs().max(1e-300);
        assert!(err <= 1e-12, "{name}: coefficient {k}: {} vs {w} (relative {err:e})", got.coefficients()[k]);
    }
}

#[test]
fn sin_cos_exp_match_their_closed_forms_to_order_30() {
    for t0 in [0.3, -1.7, 2.9] {
        let t = Jet::variable(t0, ORDER);
        // d^k sin = sin(t + kπ/2); c_k = that / k!.
        let half = std::f64::consts::FRAC_PI_2;
        assert_coefficients("sin", &t.sin(), |k| (t0 + k as f64 * half).sin() / factorial(k));
        assert_coefficients("cos", &t.cos(), |k| (t0 + k as f64 * half).cos() / factorial(k));
        assert_coefficients("exp", &t.exp(), |k| t0.exp() / factorial(k));
    }
}

#[test]
fn a_rational_function_matches_its_closed_form_to_order_30() {
    // 1/(1 + t²) = Im(1/(t − i)) ... expanded: c_k = (−1)^k Im((t0 − i)^{−(k+1)}).
    for t0 in [0.0, 0.4, 1.3] {
        let t = Jet::variable(t0, ORDER);
        let f = (&t * &t).offset(1.0).recip().unwrap();
        let z = Complex::new(t0, -1.0);
        assert_coefficients("1/(1+t^2)", &f, |k| {
            let c = z.powi(-(k as i32 + 1)).im * if k % 2 == 0 { 1.0 } else { -1.0 };
            if c.abs() < 1e-300 { 0.0 } else { c }
        });
    }
}

#[test]
fn a_composite_function_agrees_with_finite_differences() {
    // g(t) = sqrt(1 + sin(t)^2) * exp(-t/3), normalised vector direction in the mix too.
    let g = |t: f64| (1.0 + t.sin().powi(2)).sqrt() * (-t / 3.0).exp();
    let t0 = 0.8;
    let t = Jet::variable(t0, 4);
    let s = t.sin();
    let jet = &(&s * &s).offset(1.0).sqrt().unwrap() * &t.scale(-1.0 / 3.0).exp();
    let h = 1e-3;
    let d1 = (g(t0 + h) - g(t0 - h)) / (2.0 * h);
    let d2 = (g(t0 + h) - 2.0 * g(t0) + g(t0 - h)) / (h * h);
    let d3 = (g(t0 + 2.0 * h) - 2.0 * g(t0 + h) + 2.0 * g(t0 - h) - g(t0 - 2.0 * h)) / (2.0 * h * h * h);
    assert!((jet.derivative(1) - d1).abs() < 1e-6, "{} vs {d1}", jet.derivative(1));
    assert!((jet.derivative(2) - d2).abs() < 1e-5, "{} vs {d2}", jet.derivative(2));
    assert!((jet.derivative(3) - d3).abs() < 1e-4, "{} vs {d3}", jet.derivative(3));
    // A vector: the unit direction of (cos t, sin 2t, 1 + t).
    let v = |t: f64| nalgebra::Vector3::new(t.cos(), (2.0 * t).sin(), 1.0 + t).normalize();
    let tv = Jet::variable(t0, 3);
    let vj = Jet3::from_components(&tv.cos(), &tv.scale(2.0).sin(), &tv.offset(1.0)).normalize().unwrap();
    let fd = (v(t0 + h) - v(t0 - h)) / (2.0 * h);
    assert!((vj.derivative(1) - fd).norm() < 1e-6);
    let fd2 = (v(t0 + h) - v(t0) * 2.0 + v(t0 - h)) / (h * h);
    assert!((vj.derivative(2) - fd2).norm() < 1e-5);
}
