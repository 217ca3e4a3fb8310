//! The report's PID (§2.2–2.3) per joint.

use super::{ControlInput, Controller};
use crate::Joints;

/// Gains per joint: N·m/rad, N·m·s/rad, N·m/(rad·s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PidGains {
    /// Proportional gain on e = θd − θ, N·m/rad.
    pub kp: Joints,
    /// Derivative gain on θ̇d − θ̇, N·m·s/rad.
    pub kd: Joints,
    /// Integral gain on ∫e dt, N·m/(rad·s).
    pub ki: Joints,
}

/// τ = Kp e + Kd (θ̇d − θ̇) + Ki I with e = θd − θ, I the trapezoid-rule integral of e,
/// reset to zero while |e| ≥ threshold. With `ki = 0` this is the report's PD.
#[derive(Debug, Clone, Copy)]
pub struct Pid {
    /// Gains per joint.
    pub gains: PidGains,
    /// |e| at or above which a joint's integral is reset to zero, rad.
    pub threshold_rad: f64,
    integral: Joints,
    e_prev: Joints,
}

impl Pid {
    /// A PID with `gains` and integral threshold `threshold_rad` (rad), integral and
    /// previous error zero.
    pub fn new(gains: PidGains, threshold_rad: f64) -> Self {
        Self {
            gains,
            threshold_rad,
            integral: Joints::zeros(),
            e_prev: Joints::zeros(),
        }
    }

    /// The integral of the error, rad·s.
    pub fn integral(&self) -> Joints {
        self.integral
    }
}

impl Controller for Pid {
    fn name(&self) -> &'static str {
        "pid"
    }

    fn reset(&mut self) {
        self.integral = Joints::zeros();
        self.e_prev = Joints::zeros();
    }

    fn update(&mut self, s: &ControlInput) -> Joints {
        let e = s.des.q - s.q;
        let g = &self.gains;
        let mut tau = Joints::zeros();
        for i in 0..3 {
            if e[i].abs() < self.threshold_rad {
                self.integral[i] += (self.e_prev[i] + e[i]) * s.dt / 2.0;
            } else {
                self.integral[i] = 0.0;
            }
            tau[i] =
                g.kp[i] * e[i] + g.kd[i] * (s.des.qd[i] - s.qd[i]) + g.ki[i] * self.integral[i];
        }
        self.e_prev = e;
        tau
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::traj::Setpoint;

    fn input(q: f64, qd: f64, qd_des: f64) -> ControlInput {
        ControlInput {
            q: Joints::repeat(q),
            qd: Joints::repeat(qd),
            des: Setpoint {
                q: Joints::repeat(0.1),
                qd: Joints::repeat(qd_des),
                qdd: Joints::zeros(),
            },
            dt: 0.001,
        }
    }

    #[test]
    fn trapezoid_integral_and_gains() {
        let gains = PidGains {
            kp: Joints::repeat(60.0),
            kd: Joints::repeat(2.0),
            ki: Joints::repeat(20.0),
        };
        let mut pid = Pid::new(gains, 0.2);
        // e = 0.1 at both samples: I = (0 + 0.1)·0.0005 then + (0.1 + 0.1)·0.0005.
        pid.update(&input(0.0, 0.0, 0.0));
        let tau = pid.update(&input(0.0, 0.5, 0.2));
        let i = 0.1 * 0.0005 + 0.2 * 0.0005;
        assert!((pid.integral()[0] - i).abs() < 1e-15);
        assert!((tau[0] - (60.0 * 0.1 + 2.0 * (0.2 - 0.5) + 20.0 * i)).abs() < 1e-12);
    }

    #[test]
    fn integral_resets_outside_threshold() {
        let gains = PidGains {
            kp: Joints::zeros(),
            kd: Joints::zeros(),
            ki: Joints::repeat(1.0),
        };
        let mut pid = Pid::new(gains, 0.2);
        pid.update(&input(0.0, 0.0, 0.0));
        assert!(pid.integral()[0] > 0.0);
        pid.update(&input(-0.2, 0.0, 0.0)); // |e| = 0.3 ≥ 0.2
        assert_eq!(pid.integral()[0], 0.0);
    }
}
