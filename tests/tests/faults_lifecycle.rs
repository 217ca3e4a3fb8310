//! Fault matrix, process lifecycle: clients SIGKILLed at every point of their life (while
//! streaming, while holding control, while their reply waits unread, as monitors), fifty
//! clients churning through a trajectory, `armd` itself SIGKILLed and restarted, and SIGTERM
//! in the middle of a trajectory. After each: the loop kept its rate, nothing stale blocks
//! the next client, and control can be taken again.

use armd_client::{command, take_control, Connection};
use armd_ipc_types::{flag, service, CommandCode, EventKind, Mode, ReplyStatus, State};
use armd_tests::daemon::{wait_state, Armd};
use armd_tests::need::{require, Need};
use armd_tests::{bin, finish, scratch_dir, stderr, stdout, traj};
use iceoryx2::prelude::*;
use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, ChildStderr, ChildStdout, Command, Output, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

const T: Duration = Duration::from_secs(5);
const PERIOD_NS: u64 = 1_000_000;
/// The state service's subscriber ports (daemon/src/services.rs MAX_STATE_SUBSCRIBERS).
const STATE_SUBSCRIBER_PORTS: usize = 64;

/// The arm-traj tests' daemon configuration (see arm_traj_e2e.rs): a speed limit of 40 rad/s,
/// because after tens of skipped deadlines on this shared machine the velocity estimate of
/// the simulated arm spikes and would latch an over-speed fault mid-circle.
const TRAJ_CONFIG: &str = "[limits]\nqd_max_rad_s = [40.0, 40.0, 40.0]\n";

fn ok(out: &Output) {
    assert!(
        out.status.success(),
        "{}\nstdout: {}\nstderr: {}",
        out.status,
        stdout(out),
        stderr(out)
    );
}

fn traj_daemon(test: &str, extra_config: &str) -> (Armd, PathBuf) {
    let config = scratch_dir(test).join("armd.toml");
    std::fs::write(&config, format!("{TRAJ_CONFIG}{extra_config}")).unwrap();
    let armd = Armd::start(test, &["--config", config.to_str().unwrap()]);
    (armd, config)
}

fn spawn_traj(armd: &Armd, config: &std::path::Path) -> Child {
    traj::spawn(&mut traj::command(
        &["--prefix", &armd.prefix],
        Some(config),
        &["--json", "circle"],
    ))
}

fn sigkill(child: &mut Child) {
    child.kill().unwrap();
    // Reaped, so the pid is really gone (a zombie still answers kill(pid, 0)).
    child.wait().unwrap();
}

/// Reads lines from `out` until one contains `what`; panics when the stream ends first or
/// after `timeout`. The reading thread drains the rest, so the child never sees a closed
/// pipe.
fn wait_line(out: ChildStdout, what: &'static str, timeout: Duration) {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(out).lines().map_while(Result::ok) {
            if line.contains(what) {
                let _ = tx.send(());
            }
        }
    });
    rx.recv_timeout(timeout)
        .unwrap_or_else(|_| panic!("no `{what}` line within {timeout:?}"));
}

/// A child's stderr, collected line by line.
struct Lines(Arc<Mutex<Vec<String>>>);

impl Lines {
    fn collect(err: ChildStderr) -> Lines {
        let lines = Arc::new(Mutex::new(Vec::new()));
        let sink = Arc::clone(&lines);
        std::thread::spawn(move || {
            for line in BufReader::new(err).lines().map_while(Result::ok) {
                sink.lock().unwrap().push(line);
            }
        });
        Lines(lines)
    }

    /// The first line containing `what`, waiting up to `timeout`.
    fn wait(&self, what: &str, timeout: Duration) -> String {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(l) = self.0.lock().unwrap().iter().find(|l| l.contains(what)) {
                return l.clone();
            }
            assert!(
                Instant::now() < deadline,
                "no `{what}` within {timeout:?}:\n{}",
                self.0.lock().unwrap().join("\n")
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}

/// Every state sample, recorded by a thread of its own (subscriber buffer 256 ms, drained
/// every 2 ms) until stopped or until the daemon has gone.
struct Recorder {
    stop: Arc<AtomicBool>,
    handle: JoinHandle<Vec<State>>,
}

impl Recorder {
    fn start(prefix: &str) -> Recorder {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let prefix = prefix.to_string();
        let (ready_tx, ready_rx) = mpsc::channel();
        let handle = std::thread::spawn(move || {
            let conn = Connection::connect(&prefix, "lc-recorder").unwrap();
            let sub = conn.state_subscriber().unwrap();
            let mut got = Vec::with_capacity(60_000);
            while got.is_empty() {
                got.extend(sub.next(T));
            }
            ready_tx.send(()).unwrap();
            while !flag.load(Ordering::Relaxed) {
                if sub.drain(|s| got.push(*s)) == 0 && !sub.has_publisher() {
                    break;
                }
                std::thread::sleep(Duration::from_millis(2));
            }
            sub.drain(|s| got.push(*s));
            got
        });
        ready_rx.recv_timeout(T).expect("recorder got no state");
        Recorder { stop, handle }
    }

    fn stop(self) -> Vec<State> {
        self.stop.store(true, Ordering::Relaxed);
        self.handle.join().unwrap()
    }
}

/// What the recorded states say about the loop's rate; printed whole, so most fields are
/// read only through `Debug`.
#[derive(Debug)]
#[allow(dead_code)]
struct Rate {
    cycles: u64,
    /// Grid deadlines the loop skipped (the machine did not run it in time).
    skipped: u64,
    /// The most deadlines skipped in one go.
    longest_skip: u64,
    /// Samples the recorder missed (its thread starved for longer than its buffer).
    lost: u64,
    /// The control thread's CPU time per cycle (`cycle_cpu_ns`), µs: median, 99th
    /// percentile, max. The daemon's own work, what the tests judge.
    cycle_cpu_us: [u64; 3],
    /// The same cycles' wall-clock time (`cycle_ns`, preemption and host stalls
    /// included), µs: context only.
    cycle_us: [u64; 3],
    /// Wake-up latency after the deadline, µs: median, 99th percentile, max.
    wake_us: [u64; 3],
}

/// Median, 99th percentile and max of `v`, ns → µs.
/// The tests that start dozens of client processes (72 killed clients, 72 killed monitors,
/// fifty churners) take turns: each judges the daemon beside its own crowd on a two-CPU
/// machine, and three crowds at once only measure the machine. The others run beside them.
static CROWD: Mutex<()> = Mutex::new(());

fn crowd_turn() -> std::sync::MutexGuard<'static, ()> {
    // A test that failed holding it leaves it poisoned; the next one still gets its turn.
    CROWD.lock().unwrap_or_else(|e| e.into_inner())
}

fn spread(mut v: Vec<u64>) -> [u64; 3] {
    v.sort_unstable();
    let at = |q: f64| v[((v.len() - 1) as f64 * q) as usize] / 1000;
    [at(0.5), at(0.99), at(1.0)]
}

/// The 99th percentile of the control thread's CPU time per cycle that a test accepts as
/// "the loop left alone", µs: half the 1 ms period, so that 99 % of the cycles leave at
/// least half the period for the wake-up. Measured here (SCHED_FIFO, 2 vCPUs, builds
/// running beside): p99 10-30 µs on a quiet daemon; about 300 µs with fifty clients
/// churning, since the cycles that connect or drop a client's ports do that work inside
/// iceoryx2's send and receive calls (with or without locked memory: the same). A loop that
/// did work per client per cycle, or waited on a dead client's resource, would exceed the
/// period. The bound is on CPU time, which leaves out the time the thread was preempted or
/// its vCPU taken away by the host (the wall-clock p99 of the same cycles was the same at
/// SCHED_FIFO, and its maximum 125 ms): it holds whatever else the machine runs. The
/// wall-clock figures are printed beside it.
const CYCLE_CPU_P99_US: u64 = 500;

/// How the daemon's control thread is scheduled, for the reports (read while it runs).
fn sched(armd: &Armd) -> String {
    match armd.control_thread_policy() {
        Some(p) => format!("SCHED_FIFO {p}"),
        None => "at normal priority (real-time not permitted)".into(),
    }
}

/// The loop ran on its grid and accounted for every deadline: each sample's time is the
/// previous one's plus one period per cycle run and per deadline counted as skipped; and
/// the daemon's own work (`cycle_cpu_ns`, the control thread's CPU time from plant read to
/// publish) stayed within [`CYCLE_CPU_P99_US`] in 99 % of cycles. Skipped deadlines are
/// wake-up latency (`wake_latency_ns`): this shared 2-core machine stalls a vCPU for about
/// 100 ms when the guest uses more than one CPU, and the recorder's thread (at normal
/// priority) misses samples. Those are the machine's: printed, not asserted. A daemon stuck
/// on a dead client's resource would publish nothing more, and the callers wait for later
/// states with deadlines.
fn assert_kept_rate(sched: &str, states: &[State], what: &str) -> Rate {
    assert!(states.len() > 100, "{what}: only {} states", states.len());
    let (mut longest_skip, mut lost) = (0, 0);
    for w in states.windows(2) {
        assert!(w[1].seq > w[0].seq, "{what}: seq out of order");
        lost += w[1].seq - w[0].seq - 1;
        let skipped = w[1].overruns - w[0].overruns;
        assert_eq!(
            w[1].t_ns - w[0].t_ns,
            PERIOD_NS * (w[1].seq - w[0].seq + skipped),
            "{what}: seq {} off the grid",
            w[1].seq
        );
        longest_skip = longest_skip.max(skipped);
    }
    let (first, last) = (states[0], states[states.len() - 1]);
    let rate = Rate {
        cycles: last.seq - first.seq,
        skipped: last.overruns - first.overruns,
        longest_skip,
        lost,
        cycle_cpu_us: spread(states.iter().map(|s| u64::from(s.cycle_cpu_ns)).collect()),
        cycle_us: spread(states.iter().map(|s| s.cycle_ns).collect()),
        wake_us: spread(states.iter().map(|s| s.wake_latency_ns).collect()),
    };
    eprintln!("{what}: {rate:?}; control thread {sched}");
    assert!(rate.cycle_cpu_us[1] < CYCLE_CPU_P99_US, "{what}: {rate:?}");
    rate
}

/// A new client takes control and its setpoint stream is followed: the daemon tracks, the
/// holder is the new client, and the desired pose moves with its setpoints.
fn assert_next_client_takes_control_and_streams(armd: &Armd) {
    let conn = Connection::connect(&armd.prefix, "lc-next").unwrap();
    let mut streamer = Command::new(bin("setpoint-stream"))
        .arg(&armd.prefix)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    wait_line(streamer.stdout.take().unwrap(), "streaming", T);
    let first = wait_state(&conn, T, "tracking the new client", |s| {
        s.mode == Mode::Tracking.code() && s.flags & flag::CONTROL_HELD != 0
    });
    let status = conn.request(command(CommandCode::GetStatus), T).unwrap();
    assert_eq!(
        status.holder_pid,
        streamer.id(),
        "the new client holds control"
    );
    let moved = wait_state(&conn, T, "q_des following the stream", |s| {
        s.mode == Mode::Tracking.code() && s.q_des != first.q_des
    });
    sigkill(&mut streamer);
    // And the loop runs on after this kill too: 200 cycles more, counted by the daemon
    // (which also gives `assert_kept_rate` a window of that many cycles at least, however
    // fast the steps before went: they took under 100 cycles in one run).
    wait_state(&conn, T, "200 cycles after the kill", |s| {
        s.seq > moved.seq + 200
    });
}

fn is_stopped(pid: u32) -> bool {
    // /proc/PID/stat: "pid (comm) S …"; the state follows the last ')'.
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .ok()
        .and_then(|s| {
            s.rsplit_once(')')
                .map(|(_, rest)| rest.trim_start().starts_with('T'))
        })
        .unwrap_or(false)
}

fn poll_until(timeout: Duration, what: &str, mut cond: impl FnMut() -> bool) {
    let deadline = Instant::now() + timeout;
    while !cond() {
        assert!(Instant::now() < deadline, "{what}: not within {timeout:?}");
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// Ports on the daemon's services as iceoryx2 counts them (a dead process's ports count
/// until its node is cleaned up): (state publishers, state subscribers, command servers,
/// command clients).
///
/// Creating the node cleans up dead nodes, and iceoryx2 0.9.3's cleanup waits forever on a
/// zero-size shared-memory file (`posix_shared_memory::open_impl`, the `MappingSizeIsZero`
/// case has no timeout): one that a client SIGKILLed between creating a connection's file
/// and sizing it leaves behind. Seen once in the churn test. So this gives up after a while
/// and names the files, instead of hanging the test run.
fn ports(prefix: &str) -> (usize, usize, usize, usize) {
    let (tx, rx) = mpsc::channel();
    let p = prefix.to_string();
    std::thread::spawn(move || {
        let _ = tx.send(count_ports(&p));
    });
    rx.recv_timeout(T * 6).unwrap_or_else(|_| {
        let empty: Vec<String> = std::fs::read_dir("/dev/shm")
            .map(|d| {
                d.filter_map(Result::ok)
                    .filter(|e| e.file_name().to_string_lossy().starts_with("iox2_"))
                    .filter(|e| e.metadata().is_ok_and(|m| m.len() == 0))
                    .map(|e| e.path().display().to_string())
                    .collect()
            })
            .unwrap_or_default();
        panic!(
            "creating an iceoryx2 node did not return within {:?}: its dead-node cleanup \
             waits on a zero-size shared-memory file left by a SIGKILLed client (iceoryx2 \
             0.9.3), not on the daemon; zero-size iox2 files: {empty:?}",
            T * 6
        )
    })
}

/// [`ports`] once `settled` holds, or as they are after a while. Each count creates a node,
/// which cleans up dead nodes, but skips one that another process is cleaning up at that
/// moment (iceoryx2's `try_cleanup_dead_nodes`): so a single count can still see a dead
/// node's ports that the next one will not. Stale ports are the ones that stay.
fn settled_ports(
    prefix: &str,
    settled: impl Fn((usize, usize, usize, usize)) -> bool,
) -> (usize, usize, usize, usize) {
    let deadline = Instant::now() + T * 2;
    loop {
        let counts = ports(prefix);
        if settled(counts) || Instant::now() > deadline {
            return counts;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn count_ports(prefix: &str) -> (usize, usize, usize, usize) {
    let node = NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .unwrap();
    let state = node
        .service_builder(&ServiceName::new(&service::name(prefix, service::STATE)).unwrap())
        .publish_subscribe::<State>()
        .open()
        .unwrap();
    let cmd = node
        .service_builder(&ServiceName::new(&service::name(prefix, service::COMMAND)).unwrap())
        .request_response::<armd_ipc_types::Command, armd_ipc_types::Reply>()
        .open()
        .unwrap();
    let (s, c) = (state.dynamic_config(), cmd.dynamic_config());
    (
        s.number_of_publishers(),
        s.number_of_subscribers(),
        c.number_of_servers(),
        c.number_of_clients(),
    )
}

#[test]
fn a_killed_setpoint_streamer_costs_the_loop_nothing_and_the_next_client_streams() {
    // daemon_e2e.rs `a_killed_setpoint_client_leads_to_hold_and_control_can_be_taken_again`
    // proves the hold and its timing; this adds the loop's rate and a next stream.
    let armd = Armd::start("lc_stream", &[]);
    ok(&armd.armctl("enable", &[]));
    let rec = Recorder::start(&armd.prefix);
    let conn = Connection::connect(&armd.prefix, "lc-stream-test").unwrap();
    let mut first = Command::new(bin("setpoint-stream"))
        .arg(&armd.prefix)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    wait_line(first.stdout.take().unwrap(), "streaming", T);
    wait_state(&conn, T, "tracking", |s| s.mode == Mode::Tracking.code());
    sigkill(&mut first);
    wait_state(&conn, T, "hold after the stream died", |s| {
        s.mode == Mode::Hold.code()
    });
    assert_next_client_takes_control_and_streams(&armd);
    assert_kept_rate(&sched(&armd), &rec.stop(), "streamer killed");
}

#[test]
fn a_client_killed_while_holding_control_leaves_the_arm_holding_and_control_free() {
    let armd = Armd::start("lc_hold", &[]);
    ok(&armd.armctl("enable", &[]));
    let rec = Recorder::start(&armd.prefix);
    let conn = Connection::connect(&armd.prefix, "lc-hold-test").unwrap();
    let mut holder = Command::new(bin("lifecycle-client"))
        .args(["hold", &armd.prefix])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    wait_line(holder.stdout.take().unwrap(), "holding", T);
    let refused = conn.request(take_control(), T).unwrap();
    assert_eq!(refused.status, ReplyStatus::ControlHeld.code());
    assert_eq!(refused.holder_pid, holder.id());
    let before = wait_state(&conn, T, "state", |_| true);
    sigkill(&mut holder);
    // The holder never streamed, so nothing times out: the arm keeps holding its pose, and the dead holder's control goes to the next client that asks.
    let after = wait_state(&conn, T, "a state after the kill", |s| {
        s.seq > before.seq + 50
    });
    assert_eq!(after.mode, Mode::Hold.code());
    assert_eq!(after.q_des, before.q_des);
    assert_next_client_takes_control_and_streams(&armd);
    assert_kept_rate(&sched(&armd), &rec.stop(), "holder killed");
}

#[test]
fn clients_killed_before_reading_their_reply_leave_no_stale_ports() {
    let _turn = crowd_turn();
    let armd = Armd::start("lc_reply", &[]);
    ok(&armd.armctl("enable", &[]));
    let rec = Recorder::start(&armd.prefix);
    let conn = Connection::connect(&armd.prefix, "lc-reply-test").unwrap();
    // More than the command service's 64 client ports: stale ones would run out.
    for i in 0..72 {
        let mut c = Command::new(bin("lifecycle-client"))
            .args(["request-then-stop", &armd.prefix])
            .spawn()
            .unwrap();
        // Generous: the client runs at normal priority, below the daemon, on a machine that
        // may be at load 30 from other builds (5 s was not always enough there).
        poll_until(T * 4, "the client stopped itself after its request", || {
            is_stopped(c.id())
        });
        // The daemon handled the take-control and sent its reply: the stopped client holds
        // control, its reply unread.
        poll_until(T, "control granted to the stopped client", || {
            let s = conn.request(command(CommandCode::GetStatus), T).unwrap();
            s.holder_pid == c.id()
        });
        sigkill(&mut c);
        if i == 0 {
            let (_, _, servers, clients) = ports(&armd.prefix);
            assert_eq!(servers, 1);
            eprintln!("command clients right after the first kill: {clients}");
        }
    }
    // Creating a node cleans up the dead ones: only this test's client is left.
    let (pubs, _, servers, clients) =
        settled_ports(&armd.prefix, |(p, _, s, c)| (p, s, c) == (1, 1, 1));
    assert_eq!((pubs, servers, clients), (1, 1, 1));
    assert_next_client_takes_control_and_streams(&armd);
    assert_kept_rate(
        &sched(&armd),
        &rec.stop(),
        "clients killed before their reply",
    );
}

#[test]
fn killed_monitors_give_their_subscriber_ports_back() {
    let _turn = crowd_turn();
    let armd = Armd::start("lc_monitor", &[]);
    ok(&armd.armctl("enable", &[]));
    let rec = Recorder::start(&armd.prefix);
    // Three waves of 24: 72 monitors SIGKILLed, more than the state service's ports.
    let mut killed = 0;
    while killed <= STATE_SUBSCRIBER_PORTS {
        let mut wave: Vec<Child> = (0..24)
            .map(|_| {
                Command::new(bin("armctl"))
                    .args(["watch", "--prefix", &armd.prefix, "--rate", "50"])
                    .stdout(Stdio::piped())
                    .stderr(Stdio::piped())
                    .spawn()
                    .unwrap()
            })
            .collect();
        for m in &mut wave {
            wait_line(m.stdout.take().unwrap(), "seq", T * 2);
        }
        for m in &mut wave {
            sigkill(m);
        }
        killed += wave.len();
    }
    let (pubs, subs, _, _) = settled_ports(&armd.prefix, |(p, s, _, _)| (p, s) == (1, 1));
    assert_eq!((pubs, subs), (1, 1), "only the recorder is subscribed");
    let watch = armd.armctl("watch", &["--count", "3"]);
    ok(&watch);
    assert_eq!(stdout(&watch).lines().count(), 3);
    assert_next_client_takes_control_and_streams(&armd);
    assert_kept_rate(&sched(&armd), &rec.stop(), "monitors killed");
}

/// Sets the nice value of every thread of process `pid` (on Linux, nice is per thread).
/// Negative values need root, which the caller asks for first (`armd_tests::need`).
fn renice(pid: u32, nice: i32) {
    for task in std::fs::read_dir(format!("/proc/{pid}/task")).unwrap() {
        let tid: u32 = task.unwrap().file_name().to_string_lossy().parse().unwrap();
        // SAFETY: setpriority on a thread of our own child.
        let r = unsafe { libc::setpriority(libc::PRIO_PROCESS, tid, nice) };
        assert_eq!(
            r,
            0,
            "renice {tid} to {nice}: {}",
            std::io::Error::last_os_error()
        );
    }
}

fn spawn_churner(prefix: &str) -> Child {
    // 100 ms between rounds: each of the fifty reconnects up to 10 times a second.
    Command::new(bin("lifecycle-client"))
        .args(["churn", prefix, "100"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

#[test]
fn fifty_clients_churning_during_a_setpoint_stream_leave_the_loop_and_tracking_alone() {
    // Root: the daemon and the streamer are reniced below 0 (see below).
    if !require(Need::Root) {
        return;
    }
    let _turn = crowd_turn();
    // A slow ±0.01 rad wobble (setpoint-stream), not arm-traj's circle: after a stall of
    // the daemon longer than 50 ms (this machine, at load 30-60 from other builds, gives
    // the normal-priority test daemon stalls of up to 0.6 s) the circle's next setpoints
    // are a "position jump" from the last accepted one and the daemon rejects the rest of
    // the stream; the wobble stays within the jump limit however long the stall. The
    // setpoint timeout is raised to 10 s: it counts cycles the daemon ran, and the daemon
    // runs SCHED_FIFO while the streamer runs at normal priority beside fifty churners (and
    // whatever else the machine runs): at load 20 it was starved for over a second once.
    // This test is about the loop and the stream surviving the churn, not the timeout.
    let (armd, _) = traj_daemon("lc_churn", "[daemon]\nsetpoint_timeout_ms = 10000.0\n");
    ok(&armd.armctl("enable", &[]));
    // Priorities as on a controller: the harness runs armd's control thread SCHED_FIFO as
    // shipped (where permitted); its other threads get nice -10, the streamer -5, and the
    // churners renice themselves to 10.
    renice(armd.child.id(), -10);
    let rec = Recorder::start(&armd.prefix);
    let mut churners: Vec<Child> = (0..50).map(|_| spawn_churner(&armd.prefix)).collect();
    let mut streamer = Command::new(bin("setpoint-stream"))
        .arg(&armd.prefix)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    wait_line(streamer.stdout.take().unwrap(), "streaming", T * 2);
    renice(streamer.id(), -5);
    let conn = Connection::connect(&armd.prefix, "lc-churn-test").unwrap();
    let start = wait_state(&conn, T * 4, "tracking the stream", |s| {
        s.mode == Mode::Tracking.code()
    });
    // Ten churners SIGKILLed at arbitrary points of their rounds, spread over 8 s, and
    // replaced: fifty keep churning.
    for i in 0..10 {
        std::thread::sleep(Duration::from_millis(800));
        sigkill(&mut churners[i]);
        churners.push(spawn_churner(&armd.prefix));
    }
    let end = wait_state(&conn, T, "still tracking", |_| true);
    sigkill(&mut streamer);
    let states = rec.stop();
    // The daemon's own work per cycle, connecting and dropping the churners' ports
    // included, stays well inside the period (judged on its CPU time: the wall-clock
    // cycle time of a daemon beside fifty client processes on two CPUs measures the
    // scheduler); skipped deadlines are wake-up latency.
    assert_kept_rate(&sched(&armd), &states, "fifty clients churning");
    let streamed: Vec<&State> = states
        .iter()
        .filter(|s| s.seq >= start.seq && s.seq <= end.seq)
        .collect();
    let left = streamed.iter().find(|s| s.mode != Mode::Tracking.code());
    assert!(
        left.is_none(),
        "the stream was followed throughout, but not at {left:?}"
    );
    // Tracking error, but for the recovery from the loop's own long stalls: the simulated
    // plant moves on through skipped deadlines with the torque held, and a stall of tens
    // of periods or more is the machine's (at SCHED_FIFO, pinned: the host taking the vCPU
    // away, or this kernel, which runs without kernel preemption, finishing another task's
    // system call on the loop's CPU; seen: 0.57 s at load 38), counted in `skipped` above.
    // The controller is given RECOVERY cycles after each such stall.
    const LONG_STALL: u64 = 20;
    const RECOVERY: u64 = 300;
    let err = |s: &State| {
        (0..3)
            .map(|i| (s.q[i] - s.q_des[i]).abs())
            .fold(0.0, f64::max)
    };
    let mut recovering_until = 0;
    let (mut err_all, mut err_kept, mut excluded) = (0.0f64, 0.0f64, 0);
    for w in streamed.windows(2) {
        if w[1].overruns - w[0].overruns >= LONG_STALL {
            recovering_until = w[1].seq + RECOVERY;
        }
        let e = err(w[1]);
        err_all = err_all.max(e);
        if w[1].seq <= recovering_until {
            excluded += 1;
        } else {
            err_kept = err_kept.max(e);
        }
    }
    eprintln!(
        "churn: max joint tracking error {err_kept:.5} rad ({err_all:.5} rad with the \
         {excluded} samples that recover from stalls of {LONG_STALL}+ periods)"
    );
    // Every sample tracks, or else every sample but the recoveries, and those must be
    // the minority, so that the check is not left with nothing to judge.
    if err_all >= 0.05 {
        assert!(err_kept < 0.05, "max joint tracking error {err_kept} rad");
        assert!(
            excluded * 2 < streamed.len(),
            "{excluded} of {} samples recovering from stalls: the machine was not running \
             the loop, and with them the error is {err_all} rad",
            streamed.len()
        );
    }
    let mut rounds = 0;
    for c in &mut churners[10..] {
        drop(c.stdin.take());
    }
    // Generous: the churners run at nice 10 on a loaded machine, mid-round.
    for c in churners.drain(10..) {
        let out = finish(c, T * 12, "a churner");
        ok(&out);
        let line = stdout(&out);
        let (n, failures) = line
            .trim()
            .strip_prefix("churn rounds=")
            .and_then(|r| r.split_once(" failures="))
            .unwrap_or_else(|| panic!("churner said {line}"));
        assert_eq!(failures, "0", "{line}\n{}", stderr(&out));
        rounds += n.parse::<u64>().unwrap();
    }
    eprintln!("churn: {rounds} connect/subscribe/status rounds by 60 clients");
    // The churners run at nice 10: at load 40 they manage about two rounds each, at rest
    // tens; at least one each on average, so the churn did happen.
    assert!(rounds >= 50, "{rounds} rounds");
    // Every churner's port is back, the killed ones' included.
    let (pubs, subs, servers, _) =
        settled_ports(&armd.prefix, |(p, s, v, _)| (p, s, v) == (1, 0, 1));
    assert_eq!((pubs, subs, servers), (1, 0, 1));
    assert_next_client_takes_control_and_streams(&armd);
}

#[test]
fn armd_sigkilled_and_restarted_comes_up_clean_and_clients_reconnect() {
    let mut armd = Armd::start("lc_restart", &[]);
    let prefix = armd.prefix.clone();
    ok(&armd.armctl("enable", &[]));
    let dir = scratch_dir("lc_restart");
    let mut logger = Command::new(bin("arm-logger"))
        .args(["--prefix", &prefix, "--name", "r", "--json", "--out"])
        .arg(&dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let log = Lines::collect(logger.stderr.take().unwrap());
    log.wait("segment 1: recording", T);
    let mut watch = Command::new(bin("armctl"))
        .args(["watch", "--prefix", &prefix])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_line(watch.stdout.take().unwrap(), "seq", T);
    // A client in control and one subscribed keep the dead daemon's services open.
    let mut holder = Command::new(bin("lifecycle-client"))
        .args(["hold", &prefix])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    wait_line(holder.stdout.take().unwrap(), "holding", T);
    let old_conn = Connection::connect(&prefix, "lc-restart-old").unwrap();
    // Five seconds of cycles: more than the new daemon will have run when first read, on
    // a slow machine too.
    let old = wait_state(&old_conn, T * 2, "five seconds of state", |s| s.seq > 5000);
    let _old_sub = old_conn.state_subscriber().unwrap();

    armd.kill();
    let dead = armd.armctl("status", &[]);
    assert_eq!(dead.status.code(), Some(1), "{}", stderr(&dead));
    assert!(
        stderr(&dead).contains("no armd is running"),
        "{}",
        stderr(&dead)
    );
    let watched = finish(watch, T * 2, "armctl watch");
    assert!(!watched.status.success());
    assert!(
        stderr(&watched).contains("stopped publishing state"),
        "{}",
        stderr(&watched)
    );
    log.wait("is gone: segment 1 closed", T * 2);

    let restarted = Instant::now();
    let armd = Armd::start_on(&prefix, "lc_restart2", &[]);
    // The dead daemon's publisher and server are gone (each service allows one), though
    // live clients still hold the services open.
    let (pubs, _, servers, _) = ports(&prefix);
    assert_eq!((pubs, servers), (1, 1));
    let status = armd.armctl("status", &["--json"]);
    ok(&status);
    let status: serde_json::Value = serde_json::from_str(stdout(&status).trim()).unwrap();
    assert_eq!(
        status["mode"], "disabled",
        "a new daemon starts without torque"
    );
    assert!(
        status["control"].is_null(),
        "control did not survive: {status}"
    );
    let conn = Connection::connect(&prefix, "lc-restart-new").unwrap();
    let fresh = wait_state(&conn, T, "state from the new daemon", |_| true);
    // The new daemon counts from 0 at its start: no more cycles than milliseconds since,
    // where a count carried over would be more than the old one's 5000 on top. (Its loop
    // runs SCHED_FIFO, this test does not: on a loaded machine the steps above may take
    // longer than the old daemon's five seconds, so comparing with its count would not do.)
    let since_ms = restarted.elapsed().as_millis() as u64;
    assert!(
        fresh.seq <= since_ms + 10,
        "seq restarts: {} after {}, {since_ms} ms after the restart",
        fresh.seq,
        old.seq
    );
    let restarted = log.wait("daemon restarted: segment 2 from seq ", T * 3);
    let from: u64 = restarted.rsplit(' ').next().unwrap().parse().unwrap();
    assert!(from < old.seq, "{restarted}");
    ok(&armd.armctl("watch", &["--count", "2"]));
    ok(&armd.armctl("enable", &[]));
    assert_next_client_takes_control_and_streams(&armd);

    armd_tests::signal(logger.id(), libc::SIGINT);
    let out = finish(logger, T * 2, "arm-logger");
    ok(&out);
    let summary: serde_json::Value = serde_json::from_str(stdout(&out).trim()).unwrap();
    assert_eq!(summary["restarts"], 1, "{summary}");
    let segs = summary["segments"].as_array().unwrap();
    assert!(
        segs[0]["last_seq"].as_u64().unwrap() >= old.seq,
        "{summary}"
    );
    assert_eq!(segs[1]["first_seq"].as_u64(), Some(from), "{summary}");
    sigkill(&mut holder);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn sigterm_during_a_trajectory_publishes_zero_torque_last_then_exits_0_with_stopping() {
    let (mut armd, config) = traj_daemon("lc_sigterm", "");
    ok(&armd.armctl("enable", &[]));
    ok(&armd.armctl("controller", &["pid-ff"]));
    let rec = Recorder::start(&armd.prefix);
    let conn = Connection::connect(&armd.prefix, "lc-sigterm-test").unwrap();
    let events = conn.event_subscriber().unwrap();
    let traj = spawn_traj(&armd, &config);
    wait_state(&conn, T * 4, "tracking the circle under torque", |s| {
        s.mode == Mode::Tracking.code() && s.tau.iter().any(|t| t.abs() > 0.05)
    });
    let scheduled = sched(&armd);
    let status = armd.terminate();
    assert_eq!(status.code(), Some(0), "exit after SIGTERM");
    armd.wait_notice("STOPPING=1", T);
    let states = rec.stop();
    assert_kept_rate(&scheduled, &states, "to the SIGTERM");
    // Tracking under torque up to the SIGTERM, then one last state: zero torque, Disabled.
    let (before, last) = states.split_at(states.len() - 1);
    let last = last[0];
    let recent = &before[before.len().saturating_sub(50)..];
    // Enabled to the end (tracking; or holding, if a stall of this loaded machine made the
    // circle's next setpoint a rejected jump and the stream timed out).
    let enabled = [Mode::Tracking.code(), Mode::Hold.code()];
    assert!(recent.iter().all(|s| enabled.contains(&s.mode)));
    assert!(
        recent.iter().any(|s| s.tau.iter().any(|t| t.abs() > 0.05)),
        "torque while tracking"
    );
    assert_eq!(last.tau, [0.0; 3], "the last state has zero torque");
    assert_eq!(last.mode, Mode::Disabled.code());
    let kinds: Vec<(u32, u32)> = events.wait(T).iter().map(|e| (e.kind, e.mode)).collect();
    let disabled = (EventKind::ModeChanged.code(), Mode::Disabled.code());
    let shutting = (EventKind::ShuttingDown.code(), Mode::Disabled.code());
    let at = |k| kinds.iter().position(|e| *e == k);
    assert!(
        at(disabled) < at(shutting) && at(disabled).is_some(),
        "{kinds:?}"
    );
    // The streaming client is told and stops with its runtime-failure code.
    let out = finish(traj, T * 2, "arm-traj");
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    eprintln!("arm-traj after the SIGTERM: {}", stderr(&out).trim());
}
