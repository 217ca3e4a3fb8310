//! Whether the amplifiers follow ENABLE (docs/serial-protocol.md §5): a sensor frame
//! answering a torque frame that carried ENABLE must report `ENABLED`. Amplifiers that stay
//! off while the host commands torque are a device fault: the loop would otherwise wind up
//! its integrators against an arm that does not move, and drive it at once when they come
//! on. A few frames of grace cover the amplifier's own switch-on time.

use armd_serial_proto::status;

/// Consecutive answers to ENABLE without `ENABLED` that are tolerated (10 ms at 1 kHz).
pub const GRACE_FRAMES: u32 = 10;

/// ENABLE of the last 64 torque frames sent, and the answers that did not follow it.
#[derive(Debug, Default, Clone, Copy)]
pub struct EnableWatch {
    /// Bit `seq % 64`: the torque frame `seq` carried ENABLE.
    sent: u64,
    unfollowed: u32,
}

impl EnableWatch {
    /// Torque frame `seq` went out with `enable`.
    pub fn sent(&mut self, seq: u16, enable: bool) {
        let bit = 1u64 << (seq % 64);
        if enable {
            self.sent |= bit;
        } else {
            self.sent &= !bit;
        }
    }

    /// A sensor frame answering torque frame `ack` with `status`: whether the amplifiers
    /// have now failed to follow ENABLE for more than [`GRACE_FRAMES`] answers in a row.
    pub fn answered(&mut self, ack: u16, bits: u8) -> bool {
        let asked = self.sent & (1u64 << (ack % 64)) != 0;
        if asked && bits & status::ENABLED == 0 {
            self.unfollowed = self.unfollowed.saturating_add(1);
        } else {
            self.unfollowed = 0;
        }
        self.unfollowed > GRACE_FRAMES
    }

    /// A new session: nothing sent yet.
    pub fn reset(&mut self) {
        *self = Self::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn amplifiers_that_stay_off_under_enable_fault_after_the_grace() {
        let mut w = EnableWatch::default();
        for seq in 1..=GRACE_FRAMES as u16 {
            w.sent(seq, true);
            assert!(!w.answered(seq, 0), "frame {seq} is within the grace");
        }
        w.sent(11, true);
        assert!(w.answered(11, 0));
    }

    #[test]
    fn enabled_answers_and_disabled_requests_never_fault() {
        let mut w = EnableWatch::default();
        for seq in 1..200u16 {
            w.sent(seq, seq % 2 == 0);
            let bits = if seq % 2 == 0 { status::ENABLED } else { 0 };
            assert!(!w.answered(seq, bits));
        }
        // Off while not asked: fine however long; one ENABLED answer clears the count.
        for seq in 200..260u16 {
            w.sent(seq, false);
            assert!(!w.answered(seq, 0));
        }
        for seq in 260..265u16 {
            w.sent(seq, true);
            assert!(!w.answered(seq, 0));
        }
        w.sent(265, true);
        assert!(!w.answered(265, status::ENABLED));
        for seq in 266..=(266 + GRACE_FRAMES as u16 - 1) {
            w.sent(seq, true);
            assert!(!w.answered(seq, 0));
        }
    }
}
