//! systemd service notification (`sd_notify(3)`): readiness, status, stopping and the
//! watchdog, for a `Type=notify` unit.
//!
//! Every method is a no-op when `NOTIFY_SOCKET` was unset at [`Notifier::from_env`] (the
//! daemon started by hand, or in tests), so callers need no "under systemd?" branches.
//!
//! Not real-time safe: each notification formats a message (allocates), reads the
//! environment and opens a socket. Call it from the main or supervisor thread, never from the
//! control loop. For the watchdog that means: ping from a non-real-time thread *only while
//! the loop shows progress* (e.g. its cycle counter advanced since the last ping), so that a
//! stuck loop gets the daemon restarted instead of being kept alive by a healthy helper.

use std::time::Duration;

use sd_notify::NotifyState;
use std::os::unix::net::UnixDatagram;

/// Sends systemd notifications, if there is a service manager to send them to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Notifier {
    /// Half of `WATCHDOG_USEC`: how often to ping so one lost or late ping is survivable.
    watchdog_interval: Option<Duration>,
    /// `NOTIFY_SOCKET` was set.
    enabled: bool,
}

impl Notifier {
    /// Reads `NOTIFY_SOCKET`, and `WATCHDOG_USEC`/`WATCHDOG_PID` through
    /// `sd_notify::watchdog_enabled`. The environment is left as it is (unsetting variables
    /// is unsound once threads run); a child process would inherit them, which `WATCHDOG_PID`
    /// makes harmless for the watchdog.
    pub fn from_env() -> Self {
        let enabled = std::env::var_os("NOTIFY_SOCKET").is_some_and(|s| !s.is_empty());
        let watchdog_interval = if enabled {
            sd_notify::watchdog_enabled()
                .filter(|d| !d.is_zero())
                .map(|d| d / 2)
        } else {
            None
        };
        Self {
            watchdog_interval,
            enabled,
        }
    }

    /// A notifier that never sends anything (for tests and embedded use).
    pub fn disabled() -> Self {
        Self {
            watchdog_interval: None,
            enabled: false,
        }
    }

    /// Whether there is a service manager to notify.
    pub fn is_enabled(&self) -> bool {
        self.enabled
    }

    /// `READY=1` with `STATUS=running`: startup is complete (the loop runs and the services
    /// are up). systemd's start job completes only now, so units ordered after armd start
    /// once it can actually serve them.
    pub fn ready(&self) {
        self.send_or_report(
            &[NotifyState::Ready, NotifyState::Status("running")],
            "READY=1",
        );
    }

    /// `STOPPING=1`: shutdown has begun (torque off, services closing).
    pub fn stopping(&self) {
        self.send_or_report(&[NotifyState::Stopping], "STOPPING=1");
    }

    /// `STATUS=<text>`: a one-line status shown by `systemctl status` (no newlines).
    pub fn status(&self, text: &str) {
        self.send_or_report(&[NotifyState::Status(text)], "STATUS");
    }

    /// How often to call [`watchdog`](Notifier::watchdog): half of `WATCHDOG_USEC`, or `None`
    /// when systemd set no watchdog for this process (or there is no service manager).
    pub fn watchdog_interval(&self) -> Option<Duration> {
        self.watchdog_interval
    }

    /// `WATCHDOG=1`: the daemon is alive. Silent on failure: it repeats every interval, and
    /// a persistent failure shows up as systemd's watchdog timeout in the journal.
    pub fn watchdog(&self) {
        if self.watchdog_interval.is_some() {
            let _ = self.send(&[NotifyState::Watchdog]);
        }
    }

    /// Sends arbitrary states; `Ok(())` without sending when disabled. The methods above are
    /// built on this; use it when the result matters.
    pub fn send(&self, states: &[NotifyState<'_>]) -> std::io::Result<()> {
        if !self.enabled {
            return Ok(());
        }
        match std::env::var_os("NOTIFY_SOCKET") {
            // sd-notify sends with a blocking socket: when the manager's queue is full (a
            // manager that stopped reading), the daemon's main thread would hang there and
            // miss SIGTERM. A path socket is sent to without blocking here; a full queue
            // drops the message, which for the watchdog means one missed ping.
            Some(path) if !path.as_encoded_bytes().starts_with(b"@") => {
                let msg: String = states.iter().map(|s| format!("{s}\n")).collect();
                let sock = UnixDatagram::unbound()?;
                sock.set_nonblocking(true)?;
                sock.send_to(msg.as_bytes(), path).map(|_| ())
            }
            // Abstract-namespace sockets need the crate's address handling.
            _ => sd_notify::notify(states),
        }
    }

    /// Notification is best effort: a daemon must not fail because the service manager's
    /// socket went away. The rare, one-off messages say so on stderr (the journal, under
    /// systemd), since a lost `READY=1` otherwise shows up only as a start timeout.
    fn send_or_report(&self, states: &[NotifyState<'_>], what: &str) {
        if let Err(e) = self.send(states) {
            eprintln!("armd: sd_notify {what} failed: {e}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn recv(sock: &UnixDatagram) -> String {
        let mut buf = [0u8; 4096];
        let n = sock.recv(&mut buf).expect("no notification arrived");
        String::from_utf8_lossy(&buf[..n]).into_owned()
    }

    #[test]
    fn disabled_sends_nothing() {
        let n = Notifier::disabled();
        assert!(!n.is_enabled());
        assert_eq!(n.watchdog_interval(), None);
        n.ready();
        n.watchdog();
        n.stopping();
        assert!(n.send(&[NotifyState::Ready]).is_ok());
    }

    /// The environment is process-global: every assertion that touches it lives in this one
    /// test, and no other test in the crate sets these variables.
    #[test]
    fn talks_to_a_real_notify_socket() {
        let dir = std::env::temp_dir().join(format!("armd-notify-test-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("notify.sock");
        let sock = UnixDatagram::bind(&path).unwrap();
        // A bound on a broken test, not a timing assertion.
        sock.set_read_timeout(Some(Duration::from_secs(10)))
            .unwrap();

        // No socket: a no-op, even with a watchdog configured.
        std::env::remove_var("NOTIFY_SOCKET");
        std::env::set_var("WATCHDOG_USEC", "2000000");
        std::env::remove_var("WATCHDOG_PID");
        let off = Notifier::from_env();
        assert!(!off.is_enabled());
        assert_eq!(off.watchdog_interval(), None);
        off.ready();

        std::env::set_var("NOTIFY_SOCKET", &path);
        std::env::set_var("WATCHDOG_PID", std::process::id().to_string());
        let n = Notifier::from_env();
        assert!(n.is_enabled());
        assert_eq!(n.watchdog_interval(), Some(Duration::from_secs(1)));

        n.ready();
        let msg = recv(&sock);
        assert!(msg.lines().any(|l| l == "READY=1"), "{msg:?}");
        assert!(msg.lines().any(|l| l == "STATUS=running"), "{msg:?}");
        n.watchdog();
        assert_eq!(recv(&sock), "WATCHDOG=1\n");
        n.status("homing");
        assert_eq!(recv(&sock), "STATUS=homing\n");
        n.stopping();
        assert_eq!(recv(&sock), "STOPPING=1\n");

        // A watchdog meant for another process is not ours to ping.
        let other_pid = std::process::id().wrapping_add(1);
        std::env::set_var("WATCHDOG_PID", other_pid.to_string());
        assert_eq!(Notifier::from_env().watchdog_interval(), None);

        std::env::remove_var("NOTIFY_SOCKET");
        std::env::remove_var("WATCHDOG_USEC");
        std::env::remove_var("WATCHDOG_PID");
        drop(sock);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
