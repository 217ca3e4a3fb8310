//! `armctl report --live`: the report's experiments through the running daemon, beside the
//! model's. The session holds control for the whole report, sets each experiment's
//! controller and gains through the daemon's commands, never a safety setting, and gives
//! everything back (controller, gains, control) however it ends: [`Session`]'s drop.

mod motion;
mod prompt;
mod track;

use super::experiments::Kind;
use super::Outcome;
use crate::cli::DaemonArgs;
use crate::cmd::input_error;
use crate::cmd::live::{connect, timeout};
use anyhow::{anyhow, Context};
use armd_client::{
    check, command, control, controller_text, select_controller, set_gains, Gains, Link,
};
use armd_core::sim::Sample;
use armd_ipc_types::{Command, CommandCode, ControllerCode, Limits, Reply};
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

pub(super) use prompt::refuse_unattended;

/// What the live run of one experiment gave.
pub(super) enum LiveRow {
    Ran(Vec<Sample>),
    /// Not run, and why (for the report).
    Skipped(String),
}

/// Control of the daemon for the report, and what to give back.
pub(super) struct Session {
    conn: Box<dyn Link>,
    d: DaemonArgs,
    token: u64,
    /// The daemon's controller and gains before the report.
    before: Reply,
    limits: Option<Limits>,
    ask: bool,
    stop: Arc<AtomicBool>,
    /// The newest trajectory point sent under this control: each stream numbers on.
    point_seq: Cell<u64>,
}

impl Session {
    /// Connects and takes control; refuses (naming the holder) where another client has it.
    pub fn open(d: &DaemonArgs, yes: bool) -> anyhow::Result<Self> {
        let conn = connect(d)?;
        let before = conn.request(command(CommandCode::GetStatus), timeout(d))?;
        check(&before).map_err(|r| input_error(format!("status refused: {r}")))?;
        let limits = conn.limits(timeout(d))?;
        let (token, _) = control::take(&*conn, timeout(d)).map_err(|e| match e.is_refusal() {
            true => input_error(e),
            false => e.into(),
        })?;
        let stop = Arc::new(AtomicBool::new(false));
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            // A second Ctrl-C ends a session stuck in a request at once (exit 130).
            signal_hook::flag::register_conditional_shutdown(sig, 130, stop.clone())
                .and_then(|_| signal_hook::flag::register(sig, stop.clone()))
                .context("cannot install the Ctrl-C handler")?;
        }
        Ok(Self {
            conn,
            d: d.clone(),
            token,
            before,
            limits,
            ask: !yes,
            stop,
            point_seq: Cell::new(0),
        })
    }

    /// Runs `o`'s experiment live, or says why not.
    pub fn run(&self, dir: &std::path::Path, o: &Outcome) -> anyhow::Result<LiveRow> {
        if matches!(o.exp.kind, Kind::Cubic | Kind::Path) {
            return self.track(dir, o);
        }
        if let Some(why) = self.skip(o) {
            return Ok(LiveRow::Skipped(why));
        }
        let plan = motion::Plan::of(o)?;
        if self.ask && !prompt::confirm(&plan.describe(&o.exp.title), &self.stop)? {
            return Ok(LiveRow::Skipped("declined at the prompt".into()));
        }
        let samples = motion::run(self, &plan)?;
        super::write_live(dir, o, &samples)?;
        Ok(LiveRow::Ran(samples))
    }

    /// A tracking experiment streamed through the daemon's trajectory buffer, or why not.
    fn track(&self, dir: &std::path::Path, o: &Outcome) -> anyhow::Result<LiveRow> {
        let t = match track::Tracking::of(o, self.limits.as_ref())? {
            Ok(t) => t,
            Err(why) => return Ok(LiveRow::Skipped(why)),
        };
        let what = t.describe(&o.exp.title, o.args.controller);
        if self.ask && !prompt::confirm(&what, &self.stop)? {
            return Ok(LiveRow::Skipped("declined at the prompt".into()));
        }
        let row = track::run(self, o, &t)?;
        if let LiveRow::Ran(samples) = &row {
            super::write_live(dir, o, samples)?;
        }
        Ok(row)
    }

    /// Why a step row is not run live: it needed raised speed limits offline, which the
    /// daemon's own do not allow (they are never changed).
    fn skip(&self, o: &Outcome) -> Option<String> {
        let raised = o.raised.as_ref()?;
        let Some(l) = &self.limits else {
            return Some(format!(
                "needs limits.qd_max_rad_s {:?} rad/s, and the link does not carry the \
                 daemon's limits to check",
                raised.raised
            ));
        };
        let short = (0..3).any(|j| l.qd_max_rad_s[j] < raised.raised[j]);
        short.then(|| {
            format!(
                "needs limits.qd_max_rad_s {:?} rad/s (on {:?} the model faults: {}); the \
                 daemon runs with {:?}, and the report never raises a safety setting",
                raised.raised, raised.configured, raised.fault, l.qd_max_rad_s
            )
        })
    }

    /// Sends `cmd` as the control holder; a refusal names the command.
    fn send(&self, what: &str, mut cmd: Command) -> anyhow::Result<Reply> {
        cmd.token = self.token;
        let reply = self.conn.request(cmd, timeout(&self.d))?;
        check(&reply).map_err(|r| input_error(format!("{what} refused: {r}")))?;
        Ok(reply)
    }

    fn interrupted(&self) -> anyhow::Result<()> {
        match self.stop.load(Ordering::Relaxed) {
            true => Err(anyhow!("interrupted: the arm holds where it is")),
            false => Ok(()),
        }
    }

    /// The daemon's controller and gains as before the report, then control released.
    fn restore(&self) -> anyhow::Result<()> {
        let code = ControllerCode::from_code(self.before.controller)
            .ok_or_else(|| anyhow!("unknown controller {}", self.before.controller))?;
        self.send("controller", select_controller(code))?;
        self.send("gains", set_gains(&Gains::from_values(&self.before.gains)))?;
        Ok(())
    }
}

impl Drop for Session {
    /// Gives everything back on every way out: done, an error, Ctrl-C.
    fn drop(&mut self) {
        let restored = self.restore();
        let released = control::release(&*self.conn, self.token, timeout(&self.d));
        if let Err(e) = restored {
            eprintln!(
                "armctl report: could not restore the controller ({}) and gains: {}",
                controller_text(self.before.controller),
                armd_client::exit::describe(&e)
            );
        }
        if let Err(e) = released {
            eprintln!("armctl report: could not release control: {e}");
        }
    }
}
