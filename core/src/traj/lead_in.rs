//! A smooth lead-in from rest, so that a trajectory that starts away from the arm never
//! asks for a jump.

use super::otg::{Generator, Motion, MotionLimits};
use super::{Setpoint, TrajError, Trajectory};
use crate::Joints;

/// The generator's time-optimal, jerk-limited motion from rest at the arm's pose to the
/// inner trajectory's initial state (position, velocity and acceleration all continuous),
/// then the inner trajectory, shifted in time.
#[derive(Debug, Clone)]
pub struct LeadIn<T> {
    lead: Option<Motion>,
    lead_s: f64,
    inner: T,
}

impl<T: Trajectory> LeadIn<T> {
    /// Lead-in from rest at `from` taking at least `min_s` seconds, within `limits` (the
    /// daemon's motion limits, the speed capped by `trajectory.lead_in_max_speed_rad_s`).
    /// A start moving faster than the limits allow raises them to its own speed and
    /// acceleration: the lead-in must arrive at it. No lead-in when the arm is already at
    /// the start.
    pub fn new(
        from: Joints,
        inner: T,
        min_s: f64,
        limits: &MotionLimits,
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
        let room = 1.0 + 1e-6;
        let limits = MotionLimits {
            qd: limits.qd.zip_map(&start.qd, |l, v| l.max(v.abs() * room)),
            qdd: limits.qdd.zip_map(&start.qdd, |l, a| l.max(a.abs() * room)),
            qddd: limits.qddd,
        };
        let mut lead = Motion::default();
        Generator::new(1e-3)
            .to_rest_at(
                0.0,
                &Setpoint::rest(from),
                &start,
                &limits,
                Some(min_s),
                &mut lead,
            )
            .map_err(TrajError::LeadIn)?;
        Ok(Self {
            lead_s: lead.duration(),
            lead: Some(lead),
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
            Some(lead) if t_s < self.lead_s => Ok(lead.eval(t_s)),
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
        let limits = crate::supervisor::Limits::from_config(&armd_config::Config::default())
            .motion
            .capped(1.0);
        let t = LeadIn::new(from, path, 1.0, &limits).unwrap();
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
        // Within the limits all the way, and not shorter than asked.
        assert!(t.lead_s() >= 1.0);
        for k in 0..=1000 {
            let s = t.sample(t.lead_s() * k as f64 / 1000.0).unwrap();
            for i in 0..3 {
                assert!(s.qd[i].abs() <= 1.0 + 1e-9, "{s:?}");
                assert!(s.qdd[i].abs() <= limits.qdd[i] * (1.0 + 1e-9), "{s:?}");
            }
        }
    }
}
