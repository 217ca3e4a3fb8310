//! The nine gain values of `Command.values` (set-gains) and `Reply.gains`: Kp, Kd, Ki of
//! joints 1 to 3, in that order. The one place that layout is written; the daemon's core and
//! the clients convert through it.

/// Per-joint gains, in the order `SetGains` and `Reply::gains` carry them.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Gains {
    /// Proportional gains.
    pub kp: [f64; 3],
    /// Derivative gains.
    pub kd: [f64; 3],
    /// Integral gains.
    pub ki: [f64; 3],
}

impl Gains {
    /// From the nine values Kp, Kd, Ki a reply carries.
    pub fn from_values(v: &[f64; 9]) -> Self {
        let three = |i: usize| [v[i], v[i + 1], v[i + 2]];
        Self {
            kp: three(0),
            kd: three(3),
            ki: three(6),
        }
    }

    /// The nine values Kp, Kd, Ki a command carries.
    pub fn to_values(&self) -> [f64; 9] {
        let (p, d, i) = (self.kp, self.kd, self.ki);
        [p[0], p[1], p[2], d[0], d[1], d[2], i[0], i[1], i[2]]
    }
}

#[cfg(test)]
mod tests {
    use super::Gains;

    #[test]
    fn the_values_are_kp_kd_ki_of_joints_1_to_3() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0];
        let g = Gains::from_values(&v);
        assert_eq!(
            (g.kp, g.kd, g.ki),
            ([1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0])
        );
        assert_eq!(g.to_values(), v);
    }
}
