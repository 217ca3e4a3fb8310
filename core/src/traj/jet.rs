//! Second-order forward-mode differentiation: a value with its first and second time
//! derivatives, so Cartesian paths get exact velocity and acceleration by the chain rule.

use std::ops::{Add, Mul, Neg, Sub};

/// f, ḟ, f̈ at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Jet {
    /// Value f.
    pub v: f64,
    /// First time derivative ḟ.
    pub d: f64,
    /// Second time derivative f̈.
    pub dd: f64,
}

impl Jet {
    /// From f, ḟ and f̈.
    pub const fn new(v: f64, d: f64, dd: f64) -> Self {
        Self { v, d, dd }
    }

    /// A constant: both derivatives zero.
    pub const fn constant(v: f64) -> Self {
        Self::new(v, 0.0, 0.0)
    }

    /// sin f, derivatives by the chain rule.
    pub fn sin(self) -> Self {
        let (s, c) = self.v.sin_cos();
        Self::new(s, c * self.d, -s * self.d * self.d + c * self.dd)
    }

    /// cos f, derivatives by the chain rule.
    pub fn cos(self) -> Self {
        let (s, c) = self.v.sin_cos();
        Self::new(c, -s * self.d, -c * self.d * self.d - s * self.dd)
    }

    /// 1/f, derivatives by the chain rule (not finite at f = 0).
    pub fn recip(self) -> Self {
        let u = self.v;
        Self::new(
            1.0 / u,
            -self.d / (u * u),
            2.0 * self.d * self.d / (u * u * u) - self.dd / (u * u),
        )
    }

    /// k·f for a constant k.
    pub fn scale(self, k: f64) -> Self {
        Self::new(self.v * k, self.d * k, self.dd * k)
    }
}

impl Add for Jet {
    type Output = Jet;
    fn add(self, o: Jet) -> Jet {
        Jet::new(self.v + o.v, self.d + o.d, self.dd + o.dd)
    }
}

impl Sub for Jet {
    type Output = Jet;
    fn sub(self, o: Jet) -> Jet {
        Jet::new(self.v - o.v, self.d - o.d, self.dd - o.dd)
    }
}

impl Neg for Jet {
    type Output = Jet;
    fn neg(self) -> Jet {
        self.scale(-1.0)
    }
}

impl Mul for Jet {
    type Output = Jet;
    fn mul(self, o: Jet) -> Jet {
        Jet::new(
            self.v * o.v,
            self.d * o.v + self.v * o.d,
            self.dd * o.v + 2.0 * self.d * o.d + self.v * o.dd,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivatives_of_a_composite_match_finite_differences() {
        let f = |t: f64| {
            let x = Jet::new(t, 1.0, 0.0);
            (x.scale(2.0).cos().scale(-1.0) + Jet::constant(3.0)).recip() * x.sin()
        };
        let (t, h) = (0.8, 1e-4);
        let j = f(t);
        let d = (f(t + h).v - f(t - h).v) / (2.0 * h);
        let dd = (f(t + h).v - 2.0 * j.v + f(t - h).v) / (h * h);
        assert!((j.d - d).abs() < 1e-7 && (j.dd - dd).abs() < 1e-5);
    }
}
