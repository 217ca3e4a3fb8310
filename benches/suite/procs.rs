//! Child processes (killed when dropped) and what `/proc` says about them.

use std::path::Path;
use std::process::{Child, ChildStderr, ChildStdout, Command, Stdio};
use std::time::{Duration, Instant};

/// A child process that is killed (SIGKILL) and reaped when dropped, so a panicking bench
/// leaves no daemon or busy loop behind.
pub struct Proc {
    child: Option<Child>,
    what: String,
}

impl Proc {
    pub fn spawn(what: &str, cmd: &mut Command) -> Self {
        let child = cmd
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {what}: {e}"));
        Self {
            child: Some(child),
            what: what.to_string(),
        }
    }

    pub fn pid(&self) -> u32 {
        self.child.as_ref().map_or(0, Child::id)
    }

    /// The child's stdout, if it was piped (once).
    pub fn take_stdout(&mut self) -> Option<ChildStdout> {
        self.child.as_mut()?.stdout.take()
    }

    /// The child's stderr, if it was piped (once).
    pub fn take_stderr(&mut self) -> Option<ChildStderr> {
        self.child.as_mut()?.stderr.take()
    }

    /// Whether the process is still running.
    pub fn alive(&mut self) -> bool {
        self.child
            .as_mut()
            .is_some_and(|c| matches!(c.try_wait(), Ok(None)))
    }

    /// Sends `sig` to the process (by its pid; only processes this bench started).
    pub fn signal(&self, sig: libc::c_int) {
        if let Some(c) = &self.child {
            // SAFETY: plain kill(2) on our own child's pid, which is not reaped yet.
            unsafe { libc::kill(c.id() as libc::pid_t, sig) };
        }
    }

    /// SIGTERM, then [`Proc::wait_exit`].
    pub fn terminate(self, grace: Duration) -> Option<i32> {
        self.signal(libc::SIGTERM);
        self.wait_exit(grace)
    }

    /// Waits up to `grace` for the process to exit, SIGKILL after that. Returns the exit
    /// code (None if killed by a signal).
    pub fn wait_exit(mut self, grace: Duration) -> Option<i32> {
        let mut child = self.child.take()?;
        let deadline = Instant::now() + grace;
        while Instant::now() < deadline {
            if let Ok(Some(status)) = child.try_wait() {
                return status.code();
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        eprintln!("{} did not exit within {grace:?}: killing it", self.what);
        let _ = child.kill();
        child.wait().ok().and_then(|s| s.code())
    }

    /// Waits for the process to exit by itself and returns its stdout.
    pub fn output(mut self) -> String {
        let child = self.child.take().expect("child already taken");
        let out = child
            .wait_with_output()
            .unwrap_or_else(|e| panic!("{}: {e}", self.what));
        if !out.status.success() {
            eprintln!("{} exited with {}", self.what, out.status);
            eprintln!("{}", String::from_utf8_lossy(&out.stderr));
        }
        String::from_utf8_lossy(&out.stdout).into_owned()
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// The daemon at FIFO 80 on CPU 1 (memory locked: the default), with `extra` arguments
/// (the plant).
pub fn spawn_armd(prefix: &str, extra: &[String]) -> Proc {
    let mut cmd = Command::new(crate::release_bin("armd"));
    cmd.args(["--prefix", prefix, "--priority", "80", "--cpu", "1"])
        .args(extra)
        .env("ARMD_LOG", "warn,iceoryx2=error")
        .stdin(Stdio::null())
        .stdout(Stdio::null());
    Proc::spawn("armd", &mut cmd)
}

/// Puts the bench's (single) thread at SCHED_FIFO `priority` so that its recorder drains in
/// time on a busy machine; its children (armd, cyclictest, monitors) start at normal
/// scheduling (`SCHED_RESET_ON_FORK`). Returns whether it worked.
pub fn recorder_priority(priority: i32) -> bool {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: pid 0 is the calling thread; `param` is a valid sched_param.
    let rc = unsafe {
        libc::sched_setscheduler(0, libc::SCHED_FIFO | libc::SCHED_RESET_ON_FORK, &param)
    };
    rc == 0
}

/// A shell busy loop pinned to CPU 0 at normal priority.
pub fn spawn_busy_loop() -> Proc {
    let mut cmd = Command::new("taskset");
    cmd.args(["-c", "0", "sh", "-c", "while :; do :; done"])
        .stdin(Stdio::null());
    Proc::spawn("busy loop", &mut cmd)
}

/// `armd` as shipped: only the service prefix and `extra` (the plant) on the command line,
/// so that scheduling, pinning and memory locking are config/armd.toml's defaults.
pub fn spawn_armd_shipped(prefix: &str, extra: &[String]) -> Proc {
    let mut cmd = Command::new(crate::release_bin("armd"));
    cmd.args(["--prefix", prefix])
        .args(extra)
        .env("ARMD_LOG", "warn,iceoryx2=error")
        .stdin(Stdio::null())
        .stdout(Stdio::null());
    Proc::spawn("armd", &mut cmd)
}

/// A CPU-bound shell loop at normal priority, not pinned (the scheduler puts it where it
/// likes, beside the daemon and its clients). Killed when dropped, and by the kernel if
/// the thread that started it dies first (`PR_SET_PDEATHSIG`), so that not even a bench
/// killed outright leaves it spinning.
pub fn spawn_cpu_hog() -> Proc {
    use std::os::unix::process::CommandExt;
    let mut cmd = Command::new("sh");
    cmd.args(["-c", "while :; do :; done"]).stdin(Stdio::null());
    // SAFETY: prctl(2) is async-signal-safe and touches no memory of the parent.
    unsafe {
        cmd.pre_exec(|| {
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
            Ok(())
        });
    }
    Proc::spawn("busy loop", &mut cmd)
}

/// `armctl watch` at 10 lines/s, output discarded.
pub fn spawn_watcher(armctl: &Path, prefix: &str) -> Proc {
    let mut cmd = Command::new(armctl);
    cmd.args(["watch", "--prefix", prefix, "--rate", "10"])
        .stdin(Stdio::null())
        .stdout(Stdio::null());
    Proc::spawn("armctl watch", &mut cmd)
}

/// The virtual device `arm-vdev` with its defaults but for `args`, at normal scheduling
/// unless `args` asks otherwise (the bench's children start at SCHED_OTHER) and not pinned;
/// stdout (the pty path, then JSON events) and stderr piped.
pub fn spawn_vdev(bin: &Path, args: &[&str]) -> Proc {
    let mut cmd = Command::new(bin);
    cmd.args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    Proc::spawn("arm-vdev", &mut cmd)
}

/// Whether `prog` runs (`prog --help` could be started at all).
pub fn have(prog: &str) -> bool {
    Command::new(prog)
        .arg("--help")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok()
}

/// Whether `prog args…` runs and exits with success.
pub fn succeeds(prog: &Path, args: &[&str]) -> bool {
    Command::new(prog)
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// The fields of `/proc/.../stat` after the command name: `rest[i]` is field `i + 3`.
fn stat_fields(path: &str) -> Option<Vec<String>> {
    let text = std::fs::read_to_string(path).ok()?;
    let after = &text[text.rfind(')')? + 1..];
    Some(after.split_whitespace().map(str::to_string).collect())
}

/// utime + stime of the whole process, clock ticks.
pub fn cpu_ticks(pid: u32) -> Option<u64> {
    let f = stat_fields(&format!("/proc/{pid}/stat"))?;
    Some(f.get(11)?.parse::<u64>().ok()? + f.get(12)?.parse::<u64>().ok()?)
}

/// CPU time (user + system) of all reaped children so far, ns (`getrusage`).
pub fn children_cpu_ns() -> u64 {
    // SAFETY: an all-zero rusage is a valid value to be overwritten.
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: `ru` is a valid, writable rusage.
    unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut ru) };
    let ns = |t: libc::timeval| t.tv_sec as u64 * 1_000_000_000 + t.tv_usec as u64 * 1_000;
    ns(ru.ru_utime) + ns(ru.ru_stime)
}

/// Each thread's share of the process's CPU time since it started, e.g.
/// `armd-rt 95 %, armd 5 %`.
pub fn thread_shares(pid: u32) -> String {
    let mut threads = Vec::new();
    if let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) {
        for task in tasks.flatten() {
            let dir = task.path().display().to_string();
            let comm = std::fs::read_to_string(format!("{dir}/comm")).unwrap_or_default();
            let f = stat_fields(&format!("{dir}/stat")).unwrap_or_default();
            let ticks = |i: usize| f.get(i).and_then(|v| v.parse::<u64>().ok()).unwrap_or(0);
            threads.push((comm.trim().to_string(), ticks(11), ticks(12)));
        }
    }
    let total = threads.iter().map(|t| t.1 + t.2).sum::<u64>().max(1) as f64;
    let parts: Vec<String> = threads
        .iter()
        .map(|(c, u, s)| {
            let pct = |v: u64| 100.0 * v as f64 / total;
            format!(
                "{c} {:.0} % (user {:.0} %, system {:.0} %)",
                pct(u + s),
                pct(*u),
                pct(*s)
            )
        })
        .collect();
    parts.join(", ")
}

/// Clock ticks per second (`sysconf(_SC_CLK_TCK)`).
pub fn clock_ticks_per_s() -> u64 {
    // SAFETY: sysconf has no preconditions.
    let t = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
    u64::try_from(t).unwrap_or(100)
}

/// A `kB` field of `/proc/<pid>/status` (e.g. `VmRSS`), in kB.
pub fn status_kb(path: &str, key: &str) -> Option<u64> {
    status_field(path, key)?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

fn status_field(path: &str, key: &str) -> Option<String> {
    let text = std::fs::read_to_string(path).ok()?;
    text.lines()
        .find_map(|l| l.strip_prefix(key)?.strip_prefix(':'))
        .map(|v| v.trim().to_string())
}

/// The `/proc/<pid>/task/<tid>` directory of the daemon's `armd-rt` thread.
pub fn rt_thread_dir(pid: u32) -> Option<String> {
    let tasks = std::fs::read_dir(format!("/proc/{pid}/task")).ok()?;
    tasks.flatten().find_map(|task| {
        let dir = task.path().display().to_string();
        let comm = std::fs::read_to_string(format!("{dir}/comm")).ok()?;
        (comm.trim() == "armd-rt").then_some(dir)
    })
}

/// The thread's involuntary context switches so far.
pub fn involuntary_switches(dir: &str) -> Option<u64> {
    status_field(&format!("{dir}/status"), "nonvoluntary_ctxt_switches")?
        .parse()
        .ok()
}

/// How the kernel schedules a thread: policy, priority, allowed and last CPU.
pub fn describe_task(dir: &str) -> String {
    let f = stat_fields(&format!("{dir}/stat")).unwrap_or_default();
    let field = |i: usize| f.get(i - 3).cloned().unwrap_or_else(|| "?".into());
    let policy = match field(41).as_str() {
        "0" => "SCHED_OTHER".to_string(),
        "1" => "SCHED_FIFO".to_string(),
        "2" => "SCHED_RR".to_string(),
        p => format!("policy {p}"),
    };
    let cpus = status_field(&format!("{dir}/status"), "Cpus_allowed_list").unwrap_or_default();
    format!(
        "{policy} priority {}, CPUs allowed {cpus}, last ran on CPU {}",
        field(40),
        field(39)
    )
}
