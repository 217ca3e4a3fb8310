//! The checks that refuse a plan before anything moves, by the daemon's own rules, and
//! the offline simulator's prediction of how the arm follows it.

use crate::build::Plan;
use crate::motion::{self, StopCheck};
use crate::refusal::{point, refusal_at, violation, when, PlanError};
use armd_config::{Config, ControllerKind};
use armd_core::control::{GainLayout, PidGains};
use armd_core::metrics::{TrackingAccumulator, TrackingMetrics};
use armd_core::model::Kinematics;
use armd_core::sim::Simulation;
use armd_core::supervisor::{path_within_limits, Limits, TipInVolume, TrajPoint};
use armd_core::traj::{Setpoint, TrajError, Trajectory};
use armd_core::{Cartesian, Joints};

/// Samples the whole plan every control period and returns the first reason the daemon
/// would refuse it or the arm could not follow it, naming the time and the point:
/// reach (inverse kinematics), soft joint limits, speed limits, the path between the points
/// sent every `every_ns` (the daemon's own check) and, for Cartesian paths, the safe volume. The lead-in may start outside the safe volume
/// (the arm hanging at rest is), as the daemon's own Cartesian moves may, but once the tip
/// is inside it must stay inside, and the path proper must lie inside entirely. A plan that
/// keeps the daemon's own motion limits ([`Plan::motion_limited`]) is held to them at every
/// period, and the stop from each of its points to the soft limits (the daemon's look-ahead
/// rule).
pub fn check(plan: &Plan, cfg: &Config, every_ns: u64) -> Result<(), PlanError> {
    check_samples(plan, cfg)?;
    check_points(plan, cfg, every_ns)
}

/// The daemon's check of the path between consecutive points, on the points this client
/// will send.
fn check_points(plan: &Plan, cfg: &Config, every_ns: u64) -> Result<(), PlanError> {
    let limits = Limits::from_config(cfg);
    let n = (plan.duration() * 1e9 / every_ns as f64).ceil() as u64;
    let mut previous: Option<TrajPoint> = None;
    let mut stop = plan.motion_limited.then(|| StopCheck::new(&limits));
    for k in 0..=n {
        let t = ((k * every_ns) as f64 * 1e-9).min(plan.duration());
        let state = plan
            .traj
            .sample(t)
            .map_err(|e| refusal_at(t, plan.lead_s, &e))?;
        if let Some(stop) = stop.as_mut() {
            stop.point(plan, &limits, t, &state)?;
        }
        let p = TrajPoint {
            t_ns: k * every_ns,
            seq: k,
            state,
            last: false,
        };
        if let Some(a) = previous {
            if !path_within_limits(&limits, &a, &p) {
                return Err(PlanError::Between(format!(
                    "{} the path between two points {:.1} ms apart leaves the soft joint or \
                     speed limits (the daemon would refuse the point): slow the trajectory \
                     down, or send points more often (--point-hz)",
                    when(t, plan.lead_s),
                    every_ns as f64 * 1e-6
                )));
            }
        }
        previous = Some(p);
    }
    Ok(())
}

/// Every control period of the plan through the daemon's own state checks
/// ([`Limits::check_state`]), with the time, the joint and the tip named.
fn check_samples(plan: &Plan, cfg: &Config) -> Result<(), PlanError> {
    let kin = Kinematics::new(cfg.model.link_length_in);
    let limits = Limits::from_config(cfg);
    let l = &cfg.limits;
    let dt = cfg.period_s();
    let n = (plan.duration() / dt).ceil() as u64;
    let mut volume = limits.safe_volume_watch();
    for k in 0..=n {
        let t = k as f64 * dt;
        let s = plan
            .traj
            .sample(t)
            .map_err(|e| refusal_at(t, plan.lead_s, &e))?;
        let tip = kin.fk(&s.q);
        let at = when(t, plan.lead_s);
        limits
            .check_state(&s)
            .map_err(|v| violation(&at, v, l, &point(&tip)))?;
        if plan.motion_limited {
            motion::check_state(plan, &limits, t, &s, &tip)?;
        }
        if plan.cartesian {
            // The daemon's rule lets the lead-in enter the volume; the path proper must
            // lie inside entirely.
            let refused = match volume.next(&tip) {
                TipInVolume::Inside => false,
                TipInVolume::NotEntered => t >= plan.lead_s,
                TipInVolume::Left => true,
            };
            if refused {
                return Err(PlanError::SafeVolume(format!(
                    "{at} the tip would be at {}, outside the safe volume {} .. {} \
                     (limits.safe_min_in, safe_max_in)",
                    point(&tip),
                    point(&Cartesian::from(l.safe_min_in)),
                    point(&Cartesian::from(l.safe_max_in))
                )));
            }
        }
    }
    Ok(())
}

/// The daemon's published limits (its `limits` service) in place of the configuration's,
/// so that [`check`] refuses what that daemon would refuse, whatever configuration the
/// client has (a safety setting is never changed on the daemon). The rate is not among
/// them: a client compares it, or takes it, itself.
pub fn on_daemon_limits(cfg: &mut Config, l: &armd_ipc_types::Limits) {
    cfg.limits.q_min_rad = l.q_min_rad;
    cfg.limits.q_max_rad = l.q_max_rad;
    cfg.limits.qd_max_rad_s = l.qd_max_rad_s;
    cfg.limits.qdd_max_rad_s2 = l.qdd_max_rad_s2;
    cfg.limits.qddd_max_rad_s3 = l.qddd_max_rad_s3;
    cfg.limits.plan_speed_fraction = l.plan_speed_fraction;
    cfg.limits.safe_min_in = l.safe_min_in;
    cfg.limits.safe_max_in = l.safe_max_in;
    cfg.daemon.joint_limit_margin_rad = l.joint_limit_margin_rad;
    cfg.daemon.max_setpoint_jump_rad = l.max_setpoint_jump_rad;
}

/// What the offline simulator predicts for a plan.
#[derive(Debug, Clone, Copy)]
pub struct Prediction {
    /// Tracking over the motion proper (after the lead-in).
    pub path: TrackingMetrics,
}

/// Longest stretch of a plan the simulator predicts (a periodic path repeats itself).
const PREDICT_MAX_S: f64 = 120.0;

/// A borrowed trajectory, for the simulator that takes one by value.
struct ByRef<'a>(&'a dyn Trajectory);

impl Trajectory for ByRef<'_> {
    fn sample(&self, t_s: f64) -> Result<Setpoint, TrajError> {
        self.0.sample(t_s)
    }
    fn duration(&self) -> f64 {
        self.0.duration()
    }
}

/// Runs the plan through the offline simulator (the daemon's control code against the
/// simulated arm, from rest at `q0`) with the daemon's controller and `gains` (the
/// daemon's Kp, Kd, Ki per joint as `get-status` reports them). Refuses a plan whose
/// simulated response exceeds the speed limits, which would fault the daemon (a large step
/// does: 0.5 rad already peaks near 9.6 rad/s against the default 10 rad/s).
pub fn predict(
    plan: &Plan,
    cfg: &Config,
    controller: ControllerKind,
    gains: &[f64; 9],
    q0: Joints,
) -> Result<Prediction, PlanError> {
    let mut cfg = cfg.clone();
    GainLayout::of(controller).write(&mut cfg.controller, &PidGains::from_values(gains));
    let dt = cfg.period_s();
    let n = (plan.duration().min(PREDICT_MAX_S) / dt).ceil() as u64 + 1;
    let mut sim = Simulation::new(&cfg, controller, ByRef(plan.traj.as_ref()), q0);
    let mut acc = TrackingAccumulator::default();
    let kin = Kinematics::new(cfg.model.link_length_in);
    let qd_max = cfg.limits.qd_max_rad_s;
    for _ in 0..n {
        let s = sim.step().map_err(PlanError::Simulation)?;
        for (j, max) in qd_max.iter().enumerate() {
            let v = s.out.qd_est[j].abs();
            if v > *max {
                return Err(PlanError::OverSpeed(format!(
                    "{} the offline simulator predicts joint {} moving at {v:.2} rad/s with \
                     {controller}, over its limit of {max} rad/s: armd would fault (over-speed); \
                     use a smaller or slower motion",
                    when(s.t_s, plan.lead_s),
                    j + 1,
                )));
            }
        }
        if s.t_s >= plan.lead_s {
            acc.add(&kin, &s.q, &s.des.q);
        }
    }
    Ok(Prediction { path: acc.finish() })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::build::{plan, report_path, PathSpec, Source, SourceError};
    use armd_core::traj::ExciteParams;
    use std::f64::consts::{FRAC_PI_2, PI};

    const HANGING: [f64; 3] = [0.0, PI, FRAC_PI_2];
    /// arm-traj's default point spacing (100 points/s).
    const EVERY: u64 = 10_000_000;

    #[test]
    fn the_figure_eight_at_the_default_limits_is_refused_naming_joint_2() {
        let p = plan_of(path(true, None, None), HANGING).unwrap();
        match check(&p, &Config::default(), EVERY) {
            // Only while the shipped limits are this tight.
            Err(e) => assert!(e.to_string().contains("joint 2 would be at -0.500"), "{e}"),
            Ok(()) => assert!(Config::default().limits.q_min_rad[1] < -0.5005),
        }
    }

    /// The configured Kp, Kd, Ki per joint, as `get-status` reports them.
    fn default_gains(cfg: &Config) -> [f64; 9] {
        let c = &cfg.controller;
        let mut gains = [0.0; 9];
        gains[..3].copy_from_slice(&c.kp);
        gains[3..6].copy_from_slice(&c.kd);
        gains[6..].copy_from_slice(&c.ki);
        gains
    }

    fn plan_of(source: Source, from: [f64; 3]) -> Result<Plan, PlanError> {
        plan(&source, &Config::default(), Joints::from(from))
    }

    /// The report's circle (or figure-eight), arm-traj's defaults but for the changes.
    fn path(infinity: bool, center: Option<[f64; 3]>, radius: Option<f64>) -> Source {
        let spec = PathSpec {
            center,
            radius,
            period_s: 10.0,
            repetitions: 1.0,
        };
        let path = report_path(infinity, &spec, Kinematics::default()).unwrap();
        Source::Path { infinity, path }
    }

    /// `size` rad on joint `joint` (1..3), held to 2 s.
    fn step(joint: usize, size: f64) -> Source {
        Source::Step {
            joints: std::array::from_fn(|i| i + 1 == joint),
            size,
            duration: 2.0,
        }
    }

    fn excite(period_s: f64, periods: u32, amplitude: f64) -> Result<Source, SourceError> {
        Source::excite(ExciteParams::new(1, period_s, 5, periods, amplitude))
    }

    #[test]
    fn the_report_paths_from_the_hanging_pose_pass_the_checks() {
        let mut cfg = Config::default();
        // The report's figure-eight reaches θ2 = −0.6435 rad at its left end (4, 0, 8) in,
        // past the shipped soft limit of −0.5 rad: it is refused there (see below), so
        // widen the limit here.
        cfg.limits.q_min_rad[1] = -0.8;
        for (kind, infinity) in [("circle", false), ("infinity", true)] {
            let p = plan_of(path(infinity, None, None), HANGING).unwrap();
            assert!(p.lead_s > 1.0, "{kind}: lead-in {}", p.lead_s);
            check(&p, &cfg, EVERY).unwrap_or_else(|e| panic!("{kind}: {e}"));
            let s0 = p.traj.sample(0.0).unwrap();
            assert!((s0.q - Joints::from(HANGING)).norm() < 1e-12 && s0.qd.norm() < 1e-12);
        }
    }

    #[test]
    fn an_unreachable_circle_is_refused_with_time_and_point() {
        let p = plan_of(path(false, Some([14.0, 0.0, 8.0]), None), HANGING).unwrap();
        let e = check(&p, &Config::default(), EVERY).unwrap_err();
        assert!(matches!(e, PlanError::Sample { .. }), "{e:?}");
        let e = e.to_string();
        assert!(e.contains("at t = ") && e.contains("into the path"), "{e}");
        assert!(e.contains("beyond the reach"), "{e}");
    }

    #[test]
    fn a_circle_leaving_the_safe_volume_is_refused() {
        // Reachable (centre 8 in from the shoulder) but the bottom reaches z = -7 < -5.
        let p = plan_of(path(false, Some([8.0, 0.0, -1.0]), Some(6.0)), HANGING).unwrap();
        let e = check(&p, &Config::default(), EVERY)
            .unwrap_err()
            .to_string();
        assert!(e.contains("outside the safe volume"), "{e}");
    }

    #[test]
    fn steps_respect_the_speed_and_joint_limits() {
        let cfg = Config::default();
        let p = plan_of(step(2, 0.5), HANGING).unwrap();
        check(&p, &cfg, EVERY).unwrap();
        // Sampled every 0.1 ms: the peak speed is 80 % of the limit, reached mid-step.
        let peak = (0..=20_000)
            .map(|k| p.traj.sample(k as f64 * 1e-4).unwrap().qd[1])
            .fold(0.0, f64::max);
        assert!(
            (peak - 0.8 * cfg.limits.qd_max_rad_s[1]).abs() < 1e-3,
            "{peak}"
        );
        let end = p.traj.sample(p.duration()).unwrap().q;
        assert!((end - Joints::new(0.0, PI + 0.5, FRAC_PI_2)).norm() < 1e-12);
        // π + 1 is beyond q_max = 4 rad.
        let p = plan_of(step(2, 1.0), HANGING).unwrap();
        let e = check(&p, &cfg, EVERY).unwrap_err();
        assert!(matches!(e, PlanError::Limits { .. }), "{e:?}");
        let e = e.to_string();
        assert!(
            e.contains("joint 2 would be at") && e.contains("soft limits"),
            "{e}"
        );
    }

    /// A 1.5 rad step spread over 30 ms at rest, as the daemon's old servo stream allowed.
    struct SteepStep(Joints);

    impl Trajectory for SteepStep {
        fn sample(&self, t_s: f64) -> Result<Setpoint, TrajError> {
            let u = (t_s / 0.03).clamp(0.0, 1.0);
            Ok(Setpoint::rest(self.0 + Joints::new(1.5 * u, 0.0, 0.0)))
        }
        fn duration(&self) -> f64 {
            2.0
        }
    }

    #[test]
    fn a_plan_the_arm_would_follow_too_fast_is_predicted_to_fault_and_refused() {
        let cfg = Config::default();
        let gains = default_gains(&cfg);
        let from = Joints::new(0.0, 2.0, 0.5);
        // arm-traj's own step, limited to 80 % of the speed limit, is followed safely.
        let big = plan_of(step(1, 1.5), from.into()).unwrap();
        check(&big, &cfg, EVERY).unwrap();
        predict(&big, &cfg, ControllerKind::PidFf, &gains, from).unwrap();
        let steep = Plan {
            name: "steep",
            traj: Box::new(SteepStep(from)),
            lead_s: 0.0,
            cartesian: false,
            step: None,
            excitation: None,
            motion_limited: false,
        };
        // The simulator runs the daemon's cycle: the steep step is a setpoint jump that
        // armd rejects before the arm could overshoot its speed limit.
        let e = predict(&steep, &cfg, ControllerKind::PidFf, &gains, from).unwrap_err();
        assert!(matches!(e, PlanError::Simulation(_)), "{e:?}");
        let e = e.to_string();
        assert!(
            e.contains("armd rejects the setpoint: position jump"),
            "{e}"
        );
    }

    #[test]
    fn an_excitation_passes_the_checks_and_the_prediction_and_a_too_large_one_is_refused() {
        let cfg = Config::default();
        let gains = default_gains(&cfg);
        // The defaults (three 10 s periods) and one short period, from the hanging pose.
        // (period, periods) of `arm-traj excite` and `--period-s 4 --periods 1`.
        for args in [(10.0, 3), (4.0, 1)] {
            let p = plan_of(excite(args.0, args.1, 1.0).unwrap(), HANGING).unwrap();
            assert_eq!(p.lead_s, 0.0, "{args:?}");
            check(&p, &cfg, EVERY).unwrap_or_else(|e| panic!("{args:?}: {e}"));
            predict(
                &p,
                &cfg,
                ControllerKind::PidFf,
                &gains,
                Joints::from(HANGING),
            )
            .unwrap_or_else(|e| panic!("{args:?}: {e}"));
            let d = p.excitation.unwrap();
            assert!(d.condition < 4.0, "{d:?}");
            let end = p.traj.sample(p.duration()).unwrap();
            assert_eq!(end, Setpoint::rest(Joints::from(HANGING)));
        }
        let e = plan_of(excite(10.0, 3, 1.5).unwrap(), HANGING)
            .err()
            .unwrap();
        assert!(matches!(e, PlanError::Excite(_)), "{e:?}");
        let e = e.to_string();
        assert!(
            e.starts_with("at t = ") && e.contains("joint ") && e.contains("(limits."),
            "{e}"
        );
    }

    #[test]
    fn the_prediction_of_the_circle_matches_the_simulator() {
        // Started on the path, the prediction is `armctl sim --traj circle --duration 11`.
        let cfg = Config::default();
        let gains = default_gains(&cfg);
        let kin = Kinematics::default();
        let start = kin.ik(&Cartesian::new(10.0, 0.0, 12.0)).unwrap();
        let p = plan_of(path(false, None, None), start.into()).unwrap();
        assert_eq!(p.lead_s, 0.0);
        let m = predict(&p, &cfg, ControllerKind::PidFf, &gains, start)
            .unwrap()
            .path;
        assert!((m.rms_cartesian_in - 0.0446).abs() < 0.001, "{m:?}");
    }

    #[test]
    fn cartesian_files_are_followed_through_ik() {
        let dir = std::env::temp_dir().join(format!("armd-plan-unit-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("xz.csv");
        std::fs::write(&f, "t,x,y,z\n0,10,0,12\n2,12,0,8\n4,10,0,4\n").unwrap();

        let p = plan_of(Source::file(&f, false).unwrap(), HANGING).unwrap();
        assert!(p.cartesian);
        check(&p, &Config::default(), EVERY).unwrap();
        let kin = Kinematics::default();
        let end = kin.fk(&p.traj.sample(p.duration()).unwrap().q);
        assert!((end - Cartesian::new(10.0, 0.0, 4.0)).norm() < 1e-9);
        std::fs::write(&f, "t,x,y,z\n0,10,0,12\n2,25,0,8\n").unwrap();
        let e = check(
            &plan_of(Source::file(&f, false).unwrap(), HANGING).unwrap(),
            &Config::default(),
            EVERY,
        );
        let e = e.unwrap_err().to_string();
        // Near full stretch the joint speeds blow up before the reach runs out.
        assert!(e.contains("into the path") && e.contains("rad/s"), "{e}");
        std::fs::write(&f, "t,x,y,z\n0,10,0,12\n2,12,0\n").unwrap();
        let e = Source::file(&f, false).unwrap_err();
        assert!(matches!(e, SourceError::Parse { .. }), "{e:?}");
        let e = e.to_string();
        assert!(e.contains("xz.csv: line 3"), "{e}");
        let e = Source::file(&dir.join("none.csv"), false).unwrap_err();
        let read = std::error::Error::source(&e).and_then(|s| s.downcast_ref::<std::io::Error>());
        assert_eq!(
            read.map(std::io::Error::kind),
            Some(std::io::ErrorKind::NotFound)
        );
        assert!(e.to_string().starts_with("cannot read "), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
