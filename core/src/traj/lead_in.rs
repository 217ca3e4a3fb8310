//! A smooth lead-in from rest, so that a trajectory that starts away from the arm never
//! asks for a jump.

use super::{Order, PolySegments, Setpoint, TrajError, Trajectory, Waypoint};
use crate::Joints;

/// A quintic from rest at the arm's pose to the inner trajectory's initial state (position,
/// velocity and acceleration all continuous), then the inner trajectory, shifted in time.
#[derive(Debug, Clone)]
pub struct LeadIn<T> {
    lead: Option<PolySegments>,
    lead_s: f64,
    inner: T,
}

impl<T: Trajectory> LeadIn<T> {
    /// Lead-in from rest at `from` taking at least `min_s` seconds and as long as needed to
    /// keep the quintic's peak speed (1.875·Δq/T for a rest-to-rest move) under
    /// `max_speed_rad_s`. No lead-in when the arm is already at the start.
    pub fn new(
        from: Joints,
        inner: T,
        min_s: f64,
        max_speed_rad_s: f64,
    ) -> Result<Self, TrajError> {
        let start = inner.sample(0.0)?;
        let gap = (start.q - from).amax();
        if gap < 1e-9 && start.qd.amax() < 1e-9 {
            return Ok(Self {
                lead: None,
                lead_s: 0.0,
                inner,
            });
        }
        let lead_s = min_s.max(1.875 * gap / max_speed_rad_s).max(1e-3);
        let lead = PolySegments::through(
            Order::Quintic,
            &[
                Waypoint {
                    t_s: 0.0,
                    state: Setpoint::rest(from),
                },
                Waypoint {
                    t_s: lead_s,
                    state: start,
                },
            ],
        )?;
        Ok(Self {
            lead: Some(lead),
            lead_s,
            inner,
        })
    }

    /// Seconds spent on the lead-in.
    pub fn lead_s(&self) -> f64 {
        self.lead_s
    }
}

impl<T: Trajectory> Trajectory for LeadIn<T> {
    fn sample(&self, t_s: f64) -> Result<Setpoint, TrajError> {
        match &self.lead {
            Some(lead) if t_s < self.lead_s => lead.sample(t_s),
            _ => self.inner.sample(t_s - self.lead_s),
        }
    }

    fn duration(&self) -> f64 {
        self.lead_s + self.inner.duration()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Kinematics;
    use crate::traj::CartesianPath;

    #[test]
    fn is_continuous_into_the_trajectory() {
        let path = CartesianPath {
            ramp_s: 0.0,
            ..CartesianPath::report_circle(Kinematics::default())
        };
        let from = Joints::new(0.0, std::f64::consts::PI, std::f64::consts::FRAC_PI_2);
        let t = LeadIn::new(from, path, 1.0, 1.0).unwrap();
        let s0 = t.sample(0.0).unwrap();
        assert!((s0.q - from).norm() < 1e-12 && s0.qd.norm() < 1e-12);
        let (a, b) = (
            t.sample(t.lead_s() - 1e-9).unwrap(),
            t.sample(t.lead_s()).unwrap(),
        );
        assert!(
            (a.q - b.q).norm() < 1e-6
                && (a.qd - b.qd).norm() < 1e-5
                && (a.qdd - b.qdd).norm() < 1e-3
        );
        // Peak speed respects the limit on the joint that moves furthest.
        assert!(t.lead_s() >= 1.875 * (b.q - from).amax() / 1.0 - 1e-12);
    }
}
