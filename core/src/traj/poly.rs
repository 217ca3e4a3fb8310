//! Piecewise cubic or quintic polynomials through joint waypoints.

use super::{Setpoint, TrajError, Trajectory};
use crate::Joints;

/// A waypoint: time and the state to pass through there. Cubics use q and q̇; quintics
/// also q̈.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Waypoint {
    /// Time from the start, s.
    pub t_s: f64,
    /// Desired state at `t_s`.
    pub state: Setpoint,
}

/// Polynomial order of each segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Order {
    /// Third order: meets each waypoint's q and q̇; q̈ is ignored and may jump there.
    Cubic,
    /// Fifth order: meets q, q̇ and q̈, so the acceleration is continuous too.
    Quintic,
}

/// One polynomial segment between two waypoints, on the stack: per joint, coefficients of
/// local time τ = t − t0 (a0 + a1 τ + … + a5 τ⁵). Building and evaluating it are real-time
/// safe, so the daemon's move-to uses one directly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    t0: f64,
    t1: f64,
    coeffs: [[f64; 6]; 3],
}

impl Segment {
    /// End time of the segment.
    pub fn t1(&self) -> f64 {
        self.t1
    }

    /// The quintic from `from` at `t0_s` to rest at `target` `duration_s` later: a move,
    /// or a stop.
    pub fn to_rest(t0_s: f64, from: &Setpoint, target: Joints, duration_s: f64) -> Self {
        let a = Waypoint {
            t_s: t0_s,
            state: *from,
        };
        let b = Waypoint {
            t_s: t0_s + duration_s,
            state: Setpoint::rest(target),
        };
        Self::new(Order::Quintic, &a, &b)
    }

    /// The segment from `a` to `b`; `b.t_s` must exceed `a.t_s`.
    pub fn new(order: Order, a: &Waypoint, b: &Waypoint) -> Self {
        let t = b.t_s - a.t_s;
        let mut coeffs = [[0.0; 6]; 3];
        for (j, c) in coeffs.iter_mut().enumerate() {
            let (q0, v0, a0) = (a.state.q[j], a.state.qd[j], a.state.qdd[j]);
            let (q1, v1, a1) = (b.state.q[j], b.state.qd[j], b.state.qdd[j]);
            let h = q1 - q0;
            *c = match order {
                Order::Cubic => [
                    q0,
                    v0,
                    (3.0 * h - (2.0 * v0 + v1) * t) / t.powi(2),
                    (-2.0 * h + (v0 + v1) * t) / t.powi(3),
                    0.0,
                    0.0,
                ],
                Order::Quintic => [
                    q0,
                    v0,
                    a0 / 2.0,
                    (20.0 * h - (8.0 * v1 + 12.0 * v0) * t - (3.0 * a0 - a1) * t * t)
                        / (2.0 * t.powi(3)),
                    (-30.0 * h + (14.0 * v1 + 16.0 * v0) * t + (3.0 * a0 - 2.0 * a1) * t * t)
                        / (2.0 * t.powi(4)),
                    (12.0 * h - 6.0 * (v1 + v0) * t + (a1 - a0) * t * t) / (2.0 * t.powi(5)),
                ],
            };
        }
        Self {
            t0: a.t_s,
            t1: b.t_s,
            coeffs,
        }
    }

    /// The state at absolute time `t` (extrapolates outside [t0, t1]).
    pub fn eval(&self, t: f64) -> Setpoint {
        let tau = t - self.t0;
        let mut s = Setpoint::rest(Joints::zeros());
        for (j, c) in self.coeffs.iter().enumerate() {
            let (mut q, mut v, mut a) = (0.0, 0.0, 0.0);
            // Horner's scheme for the value and its two derivatives.
            for k in (0..6).rev() {
                a = a * tau + 2.0 * v;
                v = v * tau + q;
                q = q * tau + c[k];
            }
            s.q[j] = q;
            s.qd[j] = v;
            s.qdd[j] = a;
        }
        s
    }
}

/// Polynomial segments between consecutive waypoints; holds the last waypoint afterwards
/// and the first one before it.
#[derive(Debug, Clone, PartialEq)]
pub struct PolySegments {
    segments: Vec<Segment>,
}

impl PolySegments {
    /// Segments through `waypoints`, whose times must strictly increase from 0.
    pub fn through(order: Order, waypoints: &[Waypoint]) -> Result<Self, TrajError> {
        if waypoints.len() < 2 {
            return Err(TrajError::Invalid(
                "a polynomial trajectory needs at least two waypoints",
            ));
        }
        if waypoints[0].t_s != 0.0 {
            return Err(TrajError::Invalid("the first waypoint must be at t = 0"));
        }
        let finite = |w: &Waypoint| {
            w.t_s.is_finite()
                && w.state
                    .q
                    .iter()
                    .chain(w.state.qd.iter())
                    .chain(w.state.qdd.iter())
                    .all(|v| v.is_finite())
        };
        if !waypoints.iter().all(finite) {
            return Err(TrajError::Invalid("waypoints must be finite"));
        }
        if waypoints.windows(2).any(|w| w[1].t_s <= w[0].t_s) {
            return Err(TrajError::Invalid("waypoint times must strictly increase"));
        }
        let segments = waypoints
            .windows(2)
            .map(|w| Segment::new(order, &w[0], &w[1]))
            .collect();
        Ok(Self { segments })
    }

    /// The report's cubic (§3): from `q0` at rest, +`amplitude` rad on every joint at 1 s,
    /// back to `q0` at 2 s.
    pub fn report_cubic(q0: Joints, amplitude: f64) -> Self {
        let wp = |t_s, q| Waypoint {
            t_s,
            state: Setpoint::rest(q),
        };
        let up = q0 + Joints::repeat(amplitude);
        Self::through(Order::Cubic, &[wp(0.0, q0), wp(1.0, up), wp(2.0, q0)])
            .unwrap_or_else(|_| unreachable!("fixed, increasing, finite waypoints"))
    }
}

impl Trajectory for PolySegments {
    fn sample(&self, t_s: f64) -> Result<Setpoint, TrajError> {
        let first = &self.segments[0];
        let last = &self.segments[self.segments.len() - 1];
        Ok(if t_s < first.t0 {
            Setpoint::rest(first.eval(first.t0).q)
        } else if t_s >= last.t1 {
            Setpoint::rest(last.eval(last.t1).q)
        } else {
            // Segments are few: a linear scan is cheaper than a search here.
            let seg = self.segments.iter().find(|s| t_s < s.t1).unwrap_or(last);
            seg.eval(t_s)
        })
    }

    fn duration(&self) -> f64 {
        self.segments[self.segments.len() - 1].t1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn report_cubic_matches_the_reports_coefficients() {
        // The report's MATLAB: x = [0;0;1.5;-1] on [0,1), x = [-2;6;-4.5;1] on [1,2].
        let c = PolySegments::report_cubic(Joints::zeros(), 0.5);
        for k in 0..=200 {
            let t = k as f64 * 0.01;
            let (y, yd, ydd) = if t < 1.0 {
                (
                    1.5 * t * t - t.powi(3),
                    3.0 * t - 3.0 * t * t,
                    3.0 - 6.0 * t,
                )
            } else {
                (
                    -2.0 + 6.0 * t - 4.5 * t * t + t.powi(3),
                    6.0 - 9.0 * t + 3.0 * t * t,
                    -9.0 + 6.0 * t,
                )
            };
            let s = c.sample(t).unwrap();
            assert!((s.q[1] - y).abs() < 1e-12, "t={t}");
            assert!((s.qd[1] - yd).abs() < 1e-12, "t={t}");
            if t != 2.0 {
                assert!((s.qdd[1] - ydd).abs() < 1e-11, "t={t}");
            }
        }
    }

    #[test]
    fn quintic_meets_its_boundary_conditions() {
        let a = Waypoint {
            t_s: 0.0,
            state: Setpoint {
                q: Joints::new(0.1, -0.2, 0.3),
                qd: Joints::new(0.5, 0.0, -1.0),
                qdd: Joints::new(0.0, 2.0, 1.0),
            },
        };
        let b = Waypoint {
            t_s: 1.5,
            state: Setpoint {
                q: Joints::new(1.0, 0.4, -0.3),
                qd: Joints::new(0.0, 0.7, 0.2),
                qdd: Joints::new(-1.0, 0.0, 3.0),
            },
        };
        let p = PolySegments::through(Order::Quintic, &[a, b]).unwrap();
        let s0 = p.segments[0].eval(0.0);
        let s1 = p.segments[0].eval(1.5);
        for (got, want) in [(s0, a.state), (s1, b.state)] {
            assert!((got.q - want.q).norm() < 1e-12);
            assert!((got.qd - want.qd).norm() < 1e-11);
            assert!((got.qdd - want.qdd).norm() < 1e-10);
        }
    }

    #[test]
    fn bad_waypoints_are_refused() {
        let w = |t_s| Waypoint {
            t_s,
            state: Setpoint::rest(Joints::zeros()),
        };
        assert!(PolySegments::through(Order::Cubic, &[w(0.0)]).is_err());
        assert!(PolySegments::through(Order::Cubic, &[w(0.0), w(0.0)]).is_err());
        assert!(PolySegments::through(Order::Cubic, &[w(0.5), w(1.0)]).is_err());
        assert!(PolySegments::through(Order::Cubic, &[w(0.0), w(f64::NAN)]).is_err());
    }
}
