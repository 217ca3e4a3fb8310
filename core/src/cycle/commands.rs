//! Command dispatch: each request gets a reply that says ok or names the reason; a refused
//! command changes nothing.

use super::{ControlLoop, Host};
use crate::control::{GainLayout, PidGains};
use crate::plant::Plant;
use crate::supervisor::{Pace, Refusal};
use crate::traj::Setpoint;
use crate::{Cartesian, Joints};
use armd_config::ControllerKind;
use armd_ipc_types::{
    text, Command, CommandCode, ControllerCode, Reply, ReplyStatus, PROTOCOL_VERSION,
};

/// The commands that change the motion, the controller, the gains or the mode: while a
/// client holds control, only it may send them (libfranka and UR allow one controlling
/// client). E-stop is accepted from anyone; status and control ownership never change the
/// arm. Exhaustive, so a new command must be placed on one side.
pub(super) fn changes_the_arm(code: CommandCode) -> bool {
    match code {
        CommandCode::Enable
        | CommandCode::Disable
        | CommandCode::Reset
        | CommandCode::Hold
        | CommandCode::MoveJoint
        | CommandCode::MoveCartesian
        | CommandCode::SelectController
        | CommandCode::SetGains
        | CommandCode::Step
        | CommandCode::Jog => true,
        CommandCode::EStop
        | CommandCode::GetStatus
        | CommandCode::TakeControl
        | CommandCode::ReleaseControl => false,
    }
}

fn nanos(s: f64) -> u64 {
    (s * 1e9).round() as u64
}

fn triple(v: &[f64]) -> Joints {
    Joints::new(v[0], v[1], v[2])
}

impl<P: Plant> ControlLoop<P> {
    /// Handles one command at cycle time `t` (ns).
    pub(super) fn dispatch(&mut self, cmd: &Command, t: u64, host: &impl Host) -> Reply {
        let result = if cmd.protocol_version != PROTOCOL_VERSION {
            Err(Refusal::ProtocolMismatch)
        } else {
            match CommandCode::from_code(cmd.code) {
                None => Err(Refusal::UnknownCommand),
                Some(code) => self.execute(code, cmd, t, host),
            }
        };
        match result {
            Ok(_) => self.commands.ok += 1,
            Err(_) => self.commands.refused += 1,
        }
        self.reply(cmd, result)
    }

    fn execute(
        &mut self,
        code: CommandCode,
        cmd: &Command,
        t: u64,
        host: &impl Host,
    ) -> Result<u64, Refusal> {
        let alive = |pid| host.peer_alive(pid);
        let v = &cmd.values;
        if changes_the_arm(code) {
            self.sup.authorize(t, cmd.token, cmd.pid, alive)?;
        }
        let from = self.motion_start();
        match code {
            CommandCode::GetStatus => Ok(0),
            CommandCode::Enable => self.sup.enable(t, &self.q).map(|_| 0),
            CommandCode::Disable => self.sup.disable(t).map(|_| 0),
            CommandCode::EStop => {
                self.sup.estop(t);
                Ok(0)
            }
            CommandCode::Reset => self.sup.reset(t).map(|_| 0),
            CommandCode::Hold => self.sup.hold(t, &from).map(|_| 0),
            // The reply's `token` carries the move's duration (ns).
            CommandCode::MoveJoint => self
                .sup
                .move_joint(t, &from, &triple(&v[0..3]), Pace::from_wire(v[3], v[4]))
                .map(nanos),
            CommandCode::MoveCartesian => {
                let target = Cartesian::new(v[0], v[1], v[2]);
                let pace = Pace::from_wire(v[3], v[4]);
                self.sup.move_cartesian(t, &from, &target, pace).map(nanos)
            }
            CommandCode::SelectController => {
                self.sup.refuse_if_latched()?;
                let kind = ControllerKind::from_code(cmd.arg).ok_or(Refusal::UnknownController)?;
                self.core.select(kind);
                Ok(0)
            }
            CommandCode::SetGains => {
                self.sup.refuse_if_latched()?;
                self.set_gains(v).map(|_| 0)
            }
            CommandCode::TakeControl => self.sup.take_control(t, cmd.name, cmd.pid, alive),
            CommandCode::ReleaseControl => self.sup.release_control(t, cmd.token).map(|_| 0),
            CommandCode::Step => self.sup.step(v[0], v[1]).map(|_| 0),
            CommandCode::Jog => self.sup.jog(t, &from, &triple(&v[0..3]), v[3]).map(|_| 0),
        }
    }

    /// Where a move or hold starts: the state being commanded, so there is no jump.
    fn motion_start(&self) -> Setpoint {
        if self.sup.enabled() {
            self.des
        } else {
            Setpoint::rest(self.q)
        }
    }

    fn set_gains(&mut self, v: &[f64; 9]) -> Result<(), Refusal> {
        if !v.iter().all(|g| g.is_finite() && *g >= 0.0) {
            return Err(Refusal::GainsNotFinite);
        }
        let PidGains { kp, kd, ki } = PidGains::from_values(v);
        let layout = GainLayout::of(self.core.kind());
        let (max_kp, max_kd, max_ki) = layout.max();
        if kp.amax() > max_kp || kd.amax() > max_kd || ki.amax() > max_ki {
            return Err(Refusal::GainOutOfRange);
        }
        if !layout.has_integral() && ki.amax() > 0.0 {
            return Err(Refusal::CtcHasNoIntegral);
        }
        self.core.set_gains(kp, kd, ki);
        Ok(())
    }

    fn reply(&self, cmd: &Command, result: Result<u64, Refusal>) -> Reply {
        let (kp, kd, ki) = self.core.gains();
        let gains = PidGains { kp, kd, ki }.to_values();
        let holder = self.sup.holder();
        let (status, message, token) = match result {
            Ok(token) => (ReplyStatus::Ok, "", token),
            // A duration below the optimum: the optimum (ns), for the client to name it.
            Err(why @ Refusal::ShorterThanOptimum) => {
                (why.status(), why.reason(), nanos(self.sup.optimum_s()))
            }
            Err(why) => (why.status(), why.reason(), 0),
        };
        Reply {
            token,
            seq: self.seq,
            gains,
            status: status.code(),
            code: cmd.code,
            mode: self.sup.mode().code(),
            controller: ControllerCode::from(self.core.kind()).code(),
            faults: self.sup.faults(),
            holder_pid: holder.map_or(0, |h| h.pid),
            message: text(message),
            holder_name: holder.map_or([0; 32], |h| h.name),
            ..Reply::default()
        }
    }
}
