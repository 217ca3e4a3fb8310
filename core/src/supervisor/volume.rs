//! The Cartesian safe volume's one rule: once the tip is inside the volume it stays
//! inside. A path may start outside (the arm hanging at rest does) and enter; it may not
//! leave after that. The daemon applies it to a Cartesian move's path and to the buffered
//! points, and clients (armd-plan) to a whole plan before they send it, all through
//! [`SafeVolumeWatch`].

use super::Limits;
use crate::Cartesian;

/// Where a tip stands by the rule, given the tips before it on the same path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TipInVolume {
    /// Inside the volume (its boundary included).
    Inside,
    /// Outside, and no earlier tip was inside: the path has not entered yet.
    NotEntered,
    /// Outside after an earlier tip was inside: the path leaves the volume.
    Left,
}

/// The rule, fed the tips of one path in order ([`Limits::safe_volume_watch`]). Real-time
/// safe: it only remembers whether the path has entered.
#[derive(Debug, Clone, Copy)]
pub struct SafeVolumeWatch<'a> {
    limits: &'a Limits,
    entered: bool,
}

impl SafeVolumeWatch<'_> {
    /// The next tip of the path: where it stands by the rule.
    pub fn next(&mut self, tip: &Cartesian) -> TipInVolume {
        if self.limits.within_safe_volume(tip) {
            self.entered = true;
            TipInVolume::Inside
        } else if self.entered {
            TipInVolume::Left
        } else {
            TipInVolume::NotEntered
        }
    }
}

/// Whether `p` lies in the box `min` .. `max`, its boundary included (false for NaN): the
/// safe volume's shape, for [`Limits`] and the excitation's envelope.
pub(crate) fn in_box(min: &Cartesian, max: &Cartesian, p: &Cartesian) -> bool {
    (0..3).all(|i| p[i] >= min[i] && p[i] <= max[i])
}

impl Limits {
    /// A watch of the safe-volume rule over one path, nothing seen yet.
    pub fn safe_volume_watch(&self) -> SafeVolumeWatch<'_> {
        SafeVolumeWatch {
            limits: self,
            entered: false,
        }
    }

    /// A watch that goes on from a path's earlier tips: `entered` when one was inside (a
    /// jog keeps only that between cycles).
    pub fn safe_volume_watch_after(&self, entered: bool) -> SafeVolumeWatch<'_> {
        SafeVolumeWatch {
            limits: self,
            entered,
        }
    }

    /// The index of the first of `tips` (a path's, in order) that leaves the safe volume
    /// after an earlier one was inside; `None` when the path keeps the rule.
    pub fn first_exit_from_safe_volume(
        &self,
        tips: impl IntoIterator<Item = Cartesian>,
    ) -> Option<usize> {
        let mut watch = self.safe_volume_watch();
        tips.into_iter()
            .position(|tip| watch.next(&tip) == TipInVolume::Left)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use armd_config::Config;

    fn limits() -> Limits {
        let mut cfg = Config::default();
        cfg.limits.safe_min_in = [0.0, -1.0, 0.0];
        cfg.limits.safe_max_in = [10.0, 1.0, 10.0];
        Limits::from_config(&cfg)
    }

    fn x(x: f64) -> Cartesian {
        Cartesian::new(x, 0.0, 5.0)
    }

    #[test]
    fn a_path_may_start_outside_and_enter_but_never_leave_once_inside() {
        let l = limits();
        let mut w = l.safe_volume_watch();
        assert_eq!(w.next(&x(-2.0)), TipInVolume::NotEntered);
        assert_eq!(w.next(&x(-1.0)), TipInVolume::NotEntered);
        // The boundary is inside.
        assert_eq!(w.next(&x(0.0)), TipInVolume::Inside);
        assert_eq!(w.next(&x(5.0)), TipInVolume::Inside);
        assert_eq!(w.next(&x(11.0)), TipInVolume::Left);
        // Coming back does not undo the exit: the watch still remembers the entry.
        assert_eq!(w.next(&x(12.0)), TipInVolume::Left);
    }

    #[test]
    fn the_first_exit_is_the_first_tip_outside_after_one_inside() {
        let l = limits();
        let path = |xs: &[f64]| l.first_exit_from_safe_volume(xs.iter().map(|&v| x(v)));
        assert_eq!(path(&[-3.0, -2.0, -1.0]), None);
        assert_eq!(path(&[-3.0, 1.0, 9.0]), None);
        assert_eq!(path(&[1.0, 9.0, 10.5, 9.0]), Some(2));
        assert_eq!(path(&[-3.0, 1.0, -0.5]), Some(2));
        assert_eq!(path(&[]), None);
        // NaN is outside (a tip that cannot be placed is not inside).
        assert_eq!(path(&[1.0, f64::NAN]), Some(1));
    }
}
