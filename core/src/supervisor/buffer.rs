//! The trajectory buffer: time-stamped points sent ahead by the client in control, sampled
//! by the loop at each cycle's time, as ros2_control's joint_trajectory_controller samples
//! its trajectory in `update()`. Between two points the loop follows the quintic through
//! both points' q, q̇ and q̈, so points may be sparser than the period.
//!
//! Fixed capacity, allocated once: pushing, passing and sampling never allocate.

use crate::traj::{Order, Segment, Setpoint, Waypoint};
use std::collections::VecDeque;

/// Points the buffer holds: 4.096 s at 1 kHz, 41 s at arm-traj's default 100 points/s.
pub const CAPACITY: usize = 4096;

/// One accepted point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    /// When the arm is to be at this point, on the loop's clock, ns.
    pub t_ns: u64,
    /// The client's sequence number (0 for the anchor a trajectory starts from).
    pub seq: u64,
    /// The desired state at `t_ns`.
    pub state: Setpoint,
    /// The trajectory ends here (at rest).
    pub last: bool,
}

/// What the buffer asks the loop to follow at a given time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Sample {
    /// On the path between two points.
    Follow(Setpoint),
    /// The last point was passed: hold it.
    Done(Point),
    /// The buffer ran dry after `Point`, which is not a last point.
    Dry(Point),
}

/// The points not yet passed, and the segment being followed.
#[derive(Debug, Clone)]
pub struct TrajBuffer {
    /// The point most recently passed (the start of the current segment): when the
    /// trajectory began, the state the loop was commanding then.
    from: Option<Point>,
    ahead: VecDeque<Point>,
    /// The segment `from` → `ahead[0]`, built once per point passed.
    segment: Option<Segment>,
}

impl Default for TrajBuffer {
    fn default() -> Self {
        Self {
            from: None,
            ahead: VecDeque::with_capacity(CAPACITY),
            segment: None,
        }
    }
}

fn seconds(t_ns: u64) -> f64 {
    t_ns as f64 * 1e-9
}

/// The quintic from `a` to `b`.
pub fn segment(a: &Point, b: &Point) -> Segment {
    let wp = |p: &Point| Waypoint {
        t_s: seconds(p.t_ns),
        state: p.state,
    };
    Segment::new(Order::Quintic, &wp(a), &wp(b))
}

impl TrajBuffer {
    /// Whether a trajectory is under way (started and not yet ended).
    pub fn active(&self) -> bool {
        self.from.is_some()
    }

    /// Points not yet passed.
    pub fn len(&self) -> usize {
        self.ahead.len()
    }

    pub fn is_full(&self) -> bool {
        self.ahead.len() >= CAPACITY
    }

    /// The newest accepted point, or the start: what the next point must follow.
    pub fn back(&self) -> Option<&Point> {
        self.ahead.back().or(self.from.as_ref())
    }

    /// Starts a trajectory at `anchor`, the state commanded at its time.
    pub fn start(&mut self, anchor: Point) {
        self.clear();
        self.from = Some(anchor);
    }

    /// Appends an accepted point (the caller checked it and that the buffer is not full).
    pub fn push(&mut self, p: Point) {
        if self.ahead.len() < CAPACITY {
            self.ahead.push_back(p);
        }
    }

    pub fn clear(&mut self) {
        self.from = None;
        self.ahead.clear();
        self.segment = None;
    }

    /// The state the trajectory commands at `t_ns` (not before the current segment's
    /// start), without passing any point; `None` when no trajectory is under way.
    pub fn state_at(&self, t_ns: u64) -> Option<Setpoint> {
        let mut from = self.from?;
        for next in &self.ahead {
            if next.t_ns > t_ns {
                return Some(segment(&from, next).eval(seconds(t_ns)));
            }
            from = *next;
        }
        Some(from.state)
    }

    /// The state at `t_ns`: passes every point whose time has come, then interpolates.
    /// `None` when no trajectory is under way.
    pub fn sample(&mut self, t_ns: u64) -> Option<Sample> {
        let mut from = self.from?;
        while let Some(next) = self.ahead.front() {
            if next.t_ns > t_ns {
                break;
            }
            from = *next;
            self.ahead.pop_front();
            self.segment = None;
        }
        self.from = Some(from);
        let Some(next) = self.ahead.front() else {
            self.segment = None;
            return Some(if from.last {
                Sample::Done(from)
            } else {
                Sample::Dry(from)
            });
        };
        let seg = *self.segment.get_or_insert_with(|| segment(&from, next));
        Some(Sample::Follow(seg.eval(seconds(t_ns))))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Joints;

    fn point(t_ms: u64, q: f64, qd: f64, last: bool) -> Point {
        Point {
            t_ns: t_ms * 1_000_000,
            seq: t_ms,
            state: Setpoint {
                q: Joints::new(q, 0.0, 0.0),
                qd: Joints::new(qd, 0.0, 0.0),
                qdd: Joints::zeros(),
            },
            last,
        }
    }

    #[test]
    fn samples_pass_through_the_points_and_interpolate_a_cubic_exactly() {
        // q(t) = t³ (t in s) sampled every 100 ms: the quintic through q, q̇, q̈ of a cubic
        // is that cubic, so every cycle in between is exact.
        let q = |t: f64| t.powi(3);
        let mk = |k: u64| {
            let t = k as f64 * 0.1;
            Point {
                t_ns: k * 100_000_000,
                seq: k,
                state: Setpoint {
                    q: Joints::new(q(t), 0.0, 0.0),
                    qd: Joints::new(3.0 * t * t, 0.0, 0.0),
                    qdd: Joints::new(6.0 * t, 0.0, 0.0),
                },
                last: false,
            }
        };
        let mut b = TrajBuffer::default();
        b.start(mk(0));
        for k in 1..=10 {
            b.push(mk(k));
        }
        for ms in 0..1000 {
            let Some(Sample::Follow(s)) = b.sample(ms * 1_000_000) else {
                panic!("following at {ms} ms");
            };
            let t = ms as f64 * 1e-3;
            assert!(
                (s.q[0] - q(t)).abs() < 1e-12,
                "{ms} ms: {} vs {}",
                s.q[0],
                q(t)
            );
            assert!((s.qd[0] - 3.0 * t * t).abs() < 1e-9);
        }
        assert_eq!(b.len(), 1);
        assert!(matches!(b.sample(1_000_000_000), Some(Sample::Dry(p)) if p.seq == 10));
    }

    #[test]
    fn a_last_point_ends_in_done_and_an_empty_inactive_buffer_samples_nothing() {
        let mut b = TrajBuffer::default();
        assert_eq!(b.sample(0), None);
        b.start(point(0, 0.0, 0.0, false));
        b.push(point(10, 0.1, 0.0, true));
        assert!(matches!(b.sample(5_000_000), Some(Sample::Follow(_))));
        assert!(matches!(b.sample(10_000_000), Some(Sample::Done(p)) if p.last));
    }

    #[test]
    fn the_buffer_never_grows_past_its_capacity() {
        let mut b = TrajBuffer::default();
        b.start(point(0, 0.0, 0.0, false));
        for k in 1..=(CAPACITY as u64 + 10) {
            b.push(point(k, 0.0, 0.0, false));
        }
        assert_eq!(b.len(), CAPACITY);
        assert!(b.is_full());
    }
}
