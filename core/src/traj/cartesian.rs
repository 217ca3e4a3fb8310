//! The report's Cartesian trajectories (§4.7–4.9) through inverse kinematics, with exact
//! derivatives and a smooth start from rest and stop at rest.

use super::{Jet, Setpoint, TrajError, Trajectory};
use crate::model::Kinematics;
use crate::Cartesian;
use std::f64::consts::TAU;

/// Path shape in the x–z plane of the base frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    /// x = x0 + r sin φ, z = z0 + r cos φ (starts at the top).
    Circle,
    /// Figure-eight: s = 2/(3 − cos 2φ), x = x0 + r s cos φ, z = z0 + r s sin 2φ / 2.
    Infinity,
}

/// A periodic Cartesian path, φ = 2π σ(t)/T, where the phase time σ(t) ramps from rest to
/// full speed over `ramp_s`, runs `repetitions` periods in all, and ramps back to rest, so
/// the arm starts and ends at rest on the path's start point. Duration: repetitions·T + ramp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CartesianPath {
    /// The curve the tip traces.
    pub shape: Shape,
    /// Centre (x0, y0, z0), inches.
    pub center_in: Cartesian,
    /// Radius r, inches.
    pub radius_in: f64,
    /// Period T, seconds.
    pub period_s: f64,
    /// Periods traced in all, ramps included (> 0; may be fractional).
    pub repetitions: f64,
    /// Length of each speed ramp, seconds (0: start at full speed, as the report does).
    pub ramp_s: f64,
    /// Arm geometry for the inverse kinematics.
    pub kinematics: Kinematics,
}

impl CartesianPath {
    /// The report's circle: centre (10, 0, 8), r = 4 in, T = 10 s, one period, 1 s ramps.
    pub fn report_circle(kinematics: Kinematics) -> Self {
        Self {
            shape: Shape::Circle,
            center_in: Cartesian::new(10.0, 0.0, 8.0),
            radius_in: 4.0,
            period_s: 10.0,
            repetitions: 1.0,
            ramp_s: 1.0,
            kinematics,
        }
    }

    /// The report's figure-eight: as the circle with r = 6 in.
    pub fn report_infinity(kinematics: Kinematics) -> Self {
        Self {
            shape: Shape::Infinity,
            radius_in: 6.0,
            ..Self::report_circle(kinematics)
        }
    }

    /// Checks the parameters (not reachability: see [`Trajectory::check`]).
    pub fn validate(&self) -> Result<(), TrajError> {
        let c = &self.center_in;
        let finite = [
            c[0],
            c[1],
            c[2],
            self.radius_in,
            self.period_s,
            self.repetitions,
            self.ramp_s,
        ]
        .iter()
        .all(|v| v.is_finite());
        if !finite {
            return Err(TrajError::Invalid("path parameters must be finite"));
        }
        if self.radius_in < 0.0
            || self.period_s <= 0.0
            || self.repetitions <= 0.0
            || self.ramp_s < 0.0
        {
            return Err(TrajError::Invalid(
                "radius and ramp must be >= 0, period and repetitions > 0",
            ));
        }
        if self.ramp_s > self.repetitions * self.period_s {
            return Err(TrajError::Invalid(
                "the speed ramp must not be longer than the path",
            ));
        }
        Ok(())
    }

    /// Phase time σ with σ̇, σ̈ at wall time `t`.
    fn phase_time(&self, t: f64) -> Jet {
        let tr = self.ramp_s;
        let total = self.repetitions * self.period_s;
        let end = total + tr;
        // Speed rises as 3u² − 2u³ (smoothstep) over the ramp; σ, σ̇, σ̈ are continuous.
        let up = |t: f64| {
            let u = t / tr;
            Jet::new(
                tr * (u.powi(3) - u.powi(4) / 2.0),
                3.0 * u * u - 2.0 * u.powi(3),
                (6.0 * u - 6.0 * u * u) / tr,
            )
        };
        if t <= 0.0 {
            Jet::constant(0.0)
        } else if t >= end {
            Jet::constant(total)
        } else if t < tr {
            up(t)
        } else if t > end - tr {
            let m = up(end - t);
            Jet::new(total - m.v, m.d, -m.dd)
        } else {
            Jet::new(t - tr / 2.0, 1.0, 0.0)
        }
    }

    /// The tip's position, velocity and acceleration at wall time `t`, inches.
    pub fn tip(&self, t: f64) -> [Jet; 3] {
        let phi = self.phase_time(t).scale(TAU / self.period_s);
        let c = &self.center_in;
        let r = self.radius_in;
        let (dx, dz) = match self.shape {
            Shape::Circle => (phi.sin().scale(r), phi.cos().scale(r)),
            Shape::Infinity => {
                let two_phi = phi.scale(2.0);
                let s = (Jet::constant(3.0) - two_phi.cos()).recip().scale(2.0);
                ((s * phi.cos()).scale(r), (s * two_phi.sin()).scale(r / 2.0))
            }
        };
        [
            dx + Jet::constant(c[0]),
            Jet::constant(c[1]),
            dz + Jet::constant(c[2]),
        ]
    }
}

impl Trajectory for CartesianPath {
    fn sample(&self, t_s: f64) -> Result<Setpoint, TrajError> {
        let [x, y, z] = self.tip(t_s);
        let p = Cartesian::new(x.v, y.v, z.v);
        let fail = |source| TrajError::Unreachable {
            t_s,
            point: p,
            source,
        };
        let q = self.kinematics.ik(&p).map_err(fail)?;
        let (qd, qdd) = self
            .kinematics
            .joint_rates(
                &q,
                &Cartesian::new(x.d, y.d, z.d),
                &Cartesian::new(x.dd, y.dd, z.dd),
            )
            .map_err(fail)?;
        Ok(Setpoint { q, qd, qdd })
    }

    fn duration(&self) -> f64 {
        self.repetitions * self.period_s + self.ramp_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fd_check(path: &CartesianPath) {
        let h = 1e-5;
        let mut t = 0.013;
        while t < path.duration() {
            let s = path.sample(t).unwrap();
            let (a, b) = (path.sample(t - h).unwrap(), path.sample(t + h).unwrap());
            let qd = (b.q - a.q) / (2.0 * h);
            let qdd = (b.q - 2.0 * s.q + a.q) / (h * h);
            assert!((qd - s.qd).norm() < 1e-6, "t={t}: {qd:?} vs {:?}", s.qd);
            assert!((qdd - s.qdd).norm() < 2e-3, "t={t}: {qdd:?} vs {:?}", s.qdd);
            t += 0.37;
        }
    }

    #[test]
    fn circle_derivatives_match_finite_differences() {
        fd_check(&CartesianPath::report_circle(Kinematics::default()));
    }

    #[test]
    fn infinity_derivatives_match_finite_differences() {
        fd_check(&CartesianPath::report_infinity(Kinematics::default()));
    }

    #[test]
    fn starts_and_ends_at_rest_on_the_path() {
        let k = Kinematics::default();
        for path in [
            CartesianPath::report_circle(k),
            CartesianPath::report_infinity(k),
        ] {
            for t in [0.0, path.duration()] {
                let s = path.sample(t).unwrap();
                assert!(s.qd.norm() < 1e-12 && s.qdd.norm() < 1e-12);
            }
            let start = k.fk(&path.sample(0.0).unwrap().q);
            let end = k.fk(&path.sample(path.duration()).unwrap().q);
            assert!((start - end).norm() < 1e-9);
        }
        let top = k.fk(&CartesianPath::report_circle(k).sample(0.0).unwrap().q);
        assert!((top - Cartesian::new(10.0, 0.0, 12.0)).norm() < 1e-9);
    }

    #[test]
    fn traces_the_reports_shape_at_full_speed() {
        // Without a ramp φ = 2πt/T, so the tip is the report's formula at every t.
        let k = Kinematics::default();
        let path = CartesianPath {
            ramp_s: 0.0,
            ..CartesianPath::report_infinity(k)
        };
        for i in 0..50 {
            let t = i as f64 * 0.2;
            let phi = TAU * t / 10.0;
            let s = 2.0 / (3.0 - (2.0 * phi).cos());
            let want = Cartesian::new(
                10.0 + 6.0 * s * phi.cos(),
                0.0,
                8.0 + 6.0 * s * (2.0 * phi).sin() / 2.0,
            );
            let got = k.fk(&path.sample(t).unwrap().q);
            assert!((got - want).norm() < 1e-9, "t={t}");
        }
    }

    #[test]
    fn unreachable_centre_names_time_and_point() {
        let path = CartesianPath {
            center_in: Cartesian::new(14.0, 0.0, 8.0),
            ..CartesianPath::report_circle(Kinematics::default())
        };
        let e = path.check(0.001).unwrap_err();
        match e {
            TrajError::Unreachable { t_s, point, .. } => {
                assert!(point.norm() > 20.0 && t_s > 0.0);
            }
            other => panic!("{other:?}"),
        }
    }
}
