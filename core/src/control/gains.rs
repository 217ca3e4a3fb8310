//! Each law's gain layout: which configured gains it uses, whether it has an integral term,
//! and the range `set-gains` accepts. The one home of computed torque's special case (its
//! outer loop has its own gains, in other units, and no integral), asked by the control
//! core, the command dispatch, the plan's prediction and `armctl sim`.

use super::PidGains;
use crate::Joints;
use armd_config::{ControllerConfig, ControllerKind};
use armd_ipc_types::Gains;

/// Where a law's Kp, Kd, Ki live in the configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GainLayout {
    /// `controller.kp`, `kd`, `ki` in N·m/rad, N·m·s/rad, N·m/(rad·s): the PID laws (off,
    /// pd, pid, pid-ff, model-ff; pd and off leave some unused).
    Pid,
    /// `controller.ctc_kp`, `ctc_kd` in 1/s² and 1/s: computed torque's outer loop, no
    /// integral term.
    OuterLoop,
}

impl GainLayout {
    /// The layout of law `kind`.
    pub fn of(kind: ControllerKind) -> Self {
        match kind {
            ControllerKind::Ctc => GainLayout::OuterLoop,
            ControllerKind::Off
            | ControllerKind::Pd
            | ControllerKind::Pid
            | ControllerKind::PidFf
            | ControllerKind::ModelFf => GainLayout::Pid,
        }
    }

    /// Whether the layout has an integral gain (a Ki other than 0 is refused otherwise).
    pub fn has_integral(self) -> bool {
        self == GainLayout::Pid
    }

    /// The gains `cfg` configures for this layout (Ki zero without an integral).
    pub fn read(self, cfg: &ControllerConfig) -> PidGains {
        match self {
            GainLayout::Pid => PidGains {
                kp: cfg.kp.into(),
                kd: cfg.kd.into(),
                ki: cfg.ki.into(),
            },
            GainLayout::OuterLoop => PidGains {
                kp: cfg.ctc_kp.into(),
                kd: cfg.ctc_kd.into(),
                ki: Joints::zeros(),
            },
        }
    }

    /// Puts `gains` where this layout configures them (Ki dropped without an integral).
    pub fn write(self, cfg: &mut ControllerConfig, gains: &PidGains) {
        match self {
            GainLayout::Pid => {
                cfg.kp = gains.kp.into();
                cfg.kd = gains.kd.into();
                cfg.ki = gains.ki.into();
            }
            GainLayout::OuterLoop => {
                cfg.ctc_kp = gains.kp.into();
                cfg.ctc_kd = gains.kd.into();
            }
        }
    }

    /// The largest Kp, Kd, Ki `set-gains` accepts: well beyond any stable tuning of this
    /// arm, small enough that a typo (an extra zero or three) is caught. The outer loop's
    /// are larger for its units; its Ki bound is the PID's (any Ki other than 0 is refused
    /// there anyway, after the range).
    pub fn max(self) -> (f64, f64, f64) {
        match self {
            GainLayout::Pid => (1e4, 1e3, 1e4),
            GainLayout::OuterLoop => (1e6, 1e4, 1e4),
        }
    }
}

impl PidGains {
    /// The gains in the order `SetGains` and `Reply::gains` carry them: Kp, Kd, Ki of
    /// joints 1 to 3.
    pub fn to_values(&self) -> [f64; 9] {
        Gains {
            kp: self.kp.into(),
            kd: self.kd.into(),
            ki: self.ki.into(),
        }
        .to_values()
    }

    /// `to_values`' inverse.
    pub fn from_values(v: &[f64; 9]) -> Self {
        let g = Gains::from_values(v);
        Self {
            kp: g.kp.into(),
            kd: g.kd.into(),
            ki: g.ki.into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_computed_torque_has_its_own_gains_and_no_integral() {
        for kind in ControllerKind::ALL {
            let layout = GainLayout::of(kind);
            assert_eq!(layout.has_integral(), kind != ControllerKind::Ctc, "{kind}");
        }
        let cfg = ControllerConfig::default();
        let ctc = GainLayout::OuterLoop.read(&cfg);
        assert_eq!((ctc.kp, ctc.kd), (cfg.ctc_kp.into(), cfg.ctc_kd.into()));
        assert_eq!(ctc.ki, Joints::zeros());
    }

    #[test]
    fn written_gains_read_back_and_leave_the_other_layout_alone() {
        let g = PidGains::from_values(&[1., 2., 3., 4., 5., 6., 7., 8., 9.]);
        assert_eq!(g.to_values(), [1., 2., 3., 4., 5., 6., 7., 8., 9.]);
        for layout in [GainLayout::Pid, GainLayout::OuterLoop] {
            let mut cfg = ControllerConfig::default();
            layout.write(&mut cfg, &g);
            let back = layout.read(&cfg);
            assert_eq!((back.kp, back.kd), (g.kp, g.kd));
            let other = match layout {
                GainLayout::Pid => GainLayout::OuterLoop,
                GainLayout::OuterLoop => GainLayout::Pid,
            };
            let d = ControllerConfig::default();
            assert_eq!(other.read(&cfg), other.read(&d), "{layout:?}");
        }
    }
}
