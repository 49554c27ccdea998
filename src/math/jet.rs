//! Truncated Taylor series ("jets") of a run-time order, for exact high derivatives.
//!
//! A [`Jet`] of order N holds c_0..c_N with c_k = f⁽ᵏ⁾(t)/k!; arithmetic follows the
//! standard recurrences (Griewank & Walther, *Evaluating Derivatives*, ch. 13), so any
//! composition of the operations here yields every derivative up to N exactly up to
//! round-off, with no finite differences. Binary operations on jets of different orders
//! truncate to the lower order. [`Jet3`] is a jet of a 3-vector.
//!
//! (crates.io has const-generic jets, e.g. `multicalc`, `peroxide`, whose order is fixed at
//! compile time; the flatness map needs an order that depends on the hose, 2n + 4.)

use std::ops::{Add, Mul, Neg, Sub};

use nalgebra::Vector3;

/// A scalar jet: Taylor coefficients c_k = f⁽ᵏ⁾(t)/k!, k = 0..=order.
#[derive(Debug, Clone, PartialEq)]
pub struct Jet {
    c: Vec<f64>,
}

/// k! as f64 (exact up to 22!, then correctly rounded products).
pub fn factorial(k: usize) -> f64 {
    (1..=k).fold(1.0, |acc, i| acc * i as f64)
}

impl Jet {
    /// From coefficients c_0..c_N.
    pub fn from_coefficients(c: Vec<f64>) -> Self {
        assert!(!c.is_empty(), "a jet has at least its value");
        Self { c }
    }
    /// A constant of the given order.
    pub fn constant(value: f64, order: usize) -> Self {
        let mut c = vec![0.0; order + 1];
        c[0] = value;
        Self { c }
    }
    /// The independent variable at t: t + 1·h.
    pub fn variable(t: f64, order: usize) -> Self {
        let mut c = Self::constant(t, order);
        if order >= 1 {
            c.c[1] = 1.0;
        }
        c
    }
    /// N.
    pub fn order(&self) -> usize {
        self.c.len() - 1
    }
    /// The coefficients.
    pub fn coefficients(&self) -> &[f64] {
        &self.c
    }
    /// f(t).
    pub fn value(&self) -> f64 {
        self.c[0]
    }
    /// The k-th derivative f⁽ᵏ⁾(t) = k! c_k (0 beyond the order).
    pub fn derivative(&self, k: usize) -> f64 {
        self.c.get(k).map_or(0.0, |c| c * factorial(k))
    }
    /// The jet of df/dt (one order lower).
    pub fn differentiate(&self) -> Self {
        if self.order() == 0 {
            return Self::constant(0.0, 0);
        }
        Self { c: (1..self.c.len()).map(|k| self.c[k] * k as f64).collect() }
    }
    /// Keeps coefficients up to `order`.
    pub fn truncate(&self, order: usize) -> Self {
        Self { c: self.c[..=order.min(self.order())].to_vec() }
    }
    /// Multiplies by a number.
    pub fn scale(&self, s: f64) -> Self {
        Self { c: self.c.iter().map(|c| c * s).collect() }
    }
    /// Adds a number.
    pub fn offset(&self, s: f64) -> Self {
        let mut r = self.clone();
        r.c[0] += s;
        r
    }
    /// 1 / self (None when the value is 0).
    pub fn recip(&self) -> Option<Self> {
        Self::constant(1.0, self.order()).div(self)
    }
    /// self / other: q_k = (a_k − Σ_{j=1..k} b_j q_{k−j}) / b_0. None when b_0 = 0.
    pub fn div(&self, other: &Jet) -> Option<Self> {
        let n = self.c.len().min(other.c.len());
        let b0 = other.c[0];
        if b0 == 0.0 || !b0.is_finite() {
            return None;
        }
        let mut q = vec![0.0; n];
        for k in 0..n {
            let s: f64 = (1..=k).map(|j| other.c[j] * q[k - j]).sum();
            q[k] = (self.c[k] - s) / b0;
        }
        Some(Self { c: q })
    }
    /// √self: s_k = (a_k − Σ_{j=1..k−1} s_j s_{k−j}) / (2 s_0). None unless the value is > 0.
    pub fn sqrt(&self) -> Option<Self> {
        let a0 = self.c[0];
        if !(a0 > 0.0 && a0.is_finite()) {
            return None;
        }
        let n = self.c.len();
        let mut s = vec![0.0; n];
        s[0] = a0.sqrt();
        for k in 1..n {
            let acc: f64 = (1..k).map(|j| s[j] * s[k - j]).sum();
            s[k] = (self.c[k] - acc) / (2.0 * s[0]);
        }
        Some(Self { c: s })
    }
    /// exp(self): e_k = (1/k) Σ_{j=1..k} j a_j e_{k−j}.
    pub fn exp(&self) -> Self {
        let n = self.c.len();
        let mut e = vec![0.0; n];
        e[0] = self.c[0].exp();
        for k in 1..n {
            let acc: f64 = (1..=k).map(|j| j as f64 * self.c[j] * e[k - j]).sum();
            e[k] = acc / k as f64;
        }
        Self { c: e }
    }
    /// (sin self, cos self) by the coupled recurrences.
    pub fn sin_cos(&self) -> (Self, Self) {
        let n = self.c.len();
        let (mut s, mut c) = (vec![0.0; n], vec![0.0; n]);
        (s[0], c[0]) = self.c[0].sin_cos();
        for k in 1..n {
            let (mut ss, mut cc) = (0.0, 0.0);
            for j in 1..=k {
                let ja = j as f64 * self.c[j];
                ss += ja * c[k - j];
                cc += ja * s[k - j];
            }
            s[k] = ss / k as f64;
            c[k] = -cc / k as f64;
        }
        (Self { c: s }, Self { c })
    }
    /// sin(self).
    pub fn sin(&self) -> Self {
        self.sin_cos().0
    }
    /// cos(self).
    pub fn cos(&self) -> Self {
        self.sin_cos().1
    }
    /// Whether every coefficient is finite.
    pub fn is_finite(&self) -> bool {
        self.c.iter().all(|c| c.is_finite())
    }
}

fn zip_with(a: &[f64], b: &[f64], f: impl Fn(f64, f64) -> f64) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| f(*x, *y)).collect()
}

impl Add for &Jet {
    type Output = Jet;
    fn add(self, o: &Jet) -> Jet {
        Jet { c: zip_with(&self.c, &o.c, |x, y| x + y) }
    }
}

impl Sub for &Jet {
    type Output = Jet;
    fn sub(self, o: &Jet) -> Jet {
        Jet { c: zip_with(&self.c, &o.c, |x, y| x - y) }
    }
}

impl Neg for &Jet {
    type Output = Jet;
    fn neg(self) -> Jet {
        self.scale(-1.0)
    }
}

/// Cauchy product of coefficient slices, truncated to the shorter.
fn cauchy(a: &[f64], b: &[f64]) -> Vec<f64> {
    let n = a.len().min(b.len());
    (0..n).map(|k| (0..=k).map(|j| a[j] * b[k - j]).sum()).collect()
}

impl Mul for &Jet {
    type Output = Jet;
    fn mul(self, o: &Jet) -> Jet {
        Jet { c: cauchy(&self.c, &o.c) }
    }
}

/// A jet of a 3-vector: c_k ∈ R³.
#[derive(Debug, Clone, PartialEq)]
pub struct Jet3 {
    c: Vec<Vector3<f64>>,
}

impl Jet3 {
    /// From coefficients.
    pub fn from_coefficients(c: Vec<Vector3<f64>>) -> Self {
        assert!(!c.is_empty(), "a jet has at least its value");
        Self { c }
    }
    /// From three scalar jets (truncated to the lowest order).
    pub fn from_components(x: &Jet, y: &Jet, z: &Jet) -> Self {
        let n = x.c.len().min(y.c.len()).min(z.c.len());
        Self { c: (0..n).map(|k| Vector3::new(x.c[k], y.c[k], z.c[k])).collect() }
    }
    /// A constant vector.
    pub fn constant(v: Vector3<f64>, order: usize) -> Self {
        let mut c = vec![Vector3::zeros(); order + 1];
        c[0] = v;
        Self { c }
    }
    /// N.
    pub fn order(&self) -> usize {
        self.c.len() - 1
    }
    /// The coefficients.
    pub fn coefficients(&self) -> &[Vector3<f64>] {
        &self.c
    }
    /// v(t).
    pub fn value(&self) -> Vector3<f64> {
        self.c[0]
    }
    /// v⁽ᵏ⁾(t) (0 beyond the order).
    pub fn derivative(&self, k: usize) -> Vector3<f64> {
        self.c.get(k).map_or(Vector3::zeros(), |c| c * factorial(k))
    }
    /// Component `i` as a scalar jet.
    pub fn component(&self, i: usize) -> Jet {
        Jet { c: self.c.iter().map(|v| v[i]).collect() }
    }
    /// The jet of dv/dt.
    pub fn differentiate(&self) -> Self {
        if self.order() == 0 {
            return Self::constant(Vector3::zeros(), 0);
        }
        Self { c: (1..self.c.len()).map(|k| self.c[k] * k as f64).collect() }
    }
    /// Multiplies by a number.
    pub fn scale(&self, s: f64) -> Self {
        Self { c: self.c.iter().map(|c| c * s).collect() }
    }
    /// Adds a constant vector.
    pub fn offset(&self, v: &Vector3<f64>) -> Self {
        let mut r = self.clone();
        r.c[0] += v;
        r
    }
    /// Multiplies by a scalar jet.
    pub fn mul_scalar(&self, s: &Jet) -> Self {
        let n = self.c.len().min(s.c.len());
        Self { c: (0..n).map(|k| (0..=k).map(|j| self.c[j] * s.c[k - j]).sum()).collect() }
    }
    /// v · w.
    pub fn dot(&self, o: &Jet3) -> Jet {
        let n = self.c.len().min(o.c.len());
        Jet { c: (0..n).map(|k| (0..=k).map(|j| self.c[j].dot(&o.c[k - j])).sum()).collect() }
    }
    /// v × w.
    pub fn cross(&self, o: &Jet3) -> Jet3 {
        let n = self.c.len().min(o.c.len());
        Jet3 { c: (0..n).map(|k| (0..=k).map(|j| self.c[j].cross(&o.c[k - j])).sum()).collect() }
    }
    /// |v| (None at v = 0).
    pub fn norm(&self) -> Option<Jet> {
        self.dot(self).sqrt()
    }
    /// v / |v| (None at v = 0).
    pub fn normalize(&self) -> Option<Jet3> {
        let inv = self.norm()?.recip()?;
        Some(self.mul_scalar(&inv))
    }
    /// Whether every coefficient is finite.
    pub fn is_finite(&self) -> bool {
        self.c.iter().all(|v| v.iter().all(|c| c.is_finite()))
    }
}

impl Add for &Jet3 {
    type Output = Jet3;
    fn add(self, o: &Jet3) -> Jet3 {
        Jet3 { c: self.c.iter().zip(&o.c).map(|(x, y)| x + y).collect() }
    }
}

impl Sub for &Jet3 {
    type Output = Jet3;
    fn sub(self, o: &Jet3) -> Jet3 {
        Jet3 { c: self.c.iter().zip(&o.c).map(|(x, y)| x - y).collect() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polynomial_derivatives_are_exact() {
        // f(t) = t³ − 2t at t = 1.5: f = 0.375, f' = 4.75, f'' = 9, f''' = 6.
        let t = Jet::variable(1.5, 5);
        let f = &(&(&t * &t) * &t) - &t.scale(2.0);
        assert_eq!([0, 1, 2, 3, 4].map(|k| f.derivative(k)), [0.375, 4.75, 9.0, 6.0, 0.0]);
        let d = f.differentiate();
        assert_eq!(d.value(), 4.75);
        assert_eq!(d.derivative(1), 9.0);
    }

    #[test]
    fn division_and_sqrt_invert_multiplication() {
        let t = Jet::variable(0.7, 12);
        let a = (&t * &t).offset(1.0).exp();
        let b = t.sin().offset(2.0);
        let q = (&a * &b).div(&b).unwrap();
        for k in 0..=12 {
            assert!((q.coefficients()[k] - a.coefficients()[k]).abs() < 1e-12 * a.coefficients()[0]);
        }
        let s = a.sqrt().unwrap();
        let back = &s * &s;
        for k in 0..=12 {
            assert!((back.coefficients()[k] - a.coefficients()[k]).abs() < 1e-12 * a.coefficients()[0]);
        }
        assert!(Jet::constant(0.0, 3).sqrt().is_none());
        assert!(a.div(&Jet::constant(0.0, 3)).is_none());
    }

    #[test]
    fn vector_normalisation_gives_unit_vectors_with_orthogonal_derivative() {
        let t = Jet::variable(0.3, 8);
        let v = Jet3::from_components(&t.sin(), &t.cos().offset(0.5), &t.scale(2.0));
        let u = v.normalize().unwrap();
        let uu = u.dot(&u);
        assert!((uu.value() - 1.0).abs() < 1e-15);
        for k in 1..=8 {
            assert!(uu.coefficients()[k].abs() < 1e-13, "{k}");
        }
        assert!(Jet3::constant(Vector3::zeros(), 2).normalize().is_none());
    }
}
