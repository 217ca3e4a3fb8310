//! Setpoint abuse against the real armd over real iceoryx2 services: non-finite values,
//! values beyond the soft limits, position jumps, stale and replayed sequence numbers and a
//! flood from several publishers. Each bad setpoint is rejected, counted by reason
//! (Diagnostics), reported (a `SetpointRejected` event), and no published state ever
//! commands the arm beyond the limits of the configuration the daemon runs.

use armd_client::{check, take_control, Connection, DiagnosticsSubscriber, SetpointPublisher};
use armd_config::Config;
use armd_ipc_types::{Diagnostics, EventKind, Mode, Setpoint, SetpointRejection as Why, State};
use armd_tests::daemon::{wait_state, Armd};
use std::collections::BTreeSet;
use std::time::{Duration, Instant};

const T: Duration = Duration::from_secs(3);

/// The configuration armd runs without `--config`: the shipped file.
fn shipped() -> Config {
    Config::from_file(std::path::Path::new("../config/armd.toml")).unwrap()
}

/// Every published state keeps the reference inside the soft limits, the arm inside the
/// limits plus the fault margin, the torque within saturation, and no fault.
fn assert_within_limits(cfg: &Config, states: &[State]) {
    let (l, m) = (&cfg.limits, cfg.daemon.joint_limit_margin_rad);
    for s in states {
        for i in 0..3 {
            let (lo, hi) = (l.q_min_rad[i], l.q_max_rad[i]);
            assert!(
                (lo..=hi).contains(&s.q_des[i]),
                "seq {}: q_des[{i}] = {} outside [{lo}, {hi}]",
                s.seq,
                s.q_des[i]
            );
            assert!(
                (lo - m..=hi + m).contains(&s.q[i]),
                "seq {}: q[{i}] = {} outside the limits",
                s.seq,
                s.q[i]
            );
            assert!(
                s.tau[i].abs() <= cfg.controller.tau_max_nm[i],
                "seq {}: tau[{i}] = {} beyond saturation",
                s.seq,
                s.tau[i]
            );
        }
        assert_eq!(s.faults, 0, "seq {}: faulted", s.seq);
    }
}

fn wait_diag(
    diag: &DiagnosticsSubscriber,
    what: &str,
    cond: impl Fn(&Diagnostics) -> bool,
) -> Diagnostics {
    let deadline = Instant::now() + T;
    let mut last = None;
    while Instant::now() < deadline {
        if let Some(d) = diag.next(Duration::from_millis(50)) {
            if cond(&d) {
                return d;
            }
            last = Some(d);
        }
    }
    panic!("{what}: not reached; last diagnostics {last:?}");
}

/// An enabled daemon and a client in control of it, recording every state it publishes.
struct Holder {
    _armd: Armd,
    conn: Connection,
    token: u64,
    publisher: SetpointPublisher,
    states: armd_client::StateSubscriber,
    seen: Vec<State>,
    /// The pose held after enable, which every valid setpoint below keeps.
    home: [f64; 3],
}

impl Holder {
    fn start(test: &str) -> Holder {
        let armd = Armd::start(test, &[]);
        let out = armd.armctl("enable", &[]);
        assert!(out.status.success(), "{}", armd_tests::stderr(&out));
        let conn = Connection::connect(&armd.prefix, test).unwrap();
        let token = check(&conn.request(take_control(), T).unwrap())
            .unwrap()
            .token;
        let publisher = conn.setpoint_publisher().unwrap();
        let deadline = Instant::now() + T;
        while !publisher.has_subscriber() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(1));
        }
        let states = conn.state_subscriber().unwrap();
        let home = states.fresh(T).unwrap().q_des;
        Holder {
            _armd: armd,
            conn,
            token,
            publisher,
            states,
            seen: Vec::new(),
            home,
        }
    }

    fn setpoint(&self, seq: u64, q: [f64; 3]) -> Setpoint {
        Setpoint {
            token: self.token,
            seq,
            q,
            ..Setpoint::default()
        }
    }

    /// Sends one setpoint and returns once the daemon has run the cycle after the next
    /// state, so it has been taken: the subscriber's buffer never overflows and every
    /// setpoint is counted once.
    fn send(&mut self, sp: Setpoint) {
        let sent_after = self.latest().seq;
        self.publisher.send(sp).unwrap();
        self.record_until(|s| s.seq >= sent_after + 2);
    }

    /// Records the states published so far (waiting for one if need be); returns the newest.
    fn latest(&mut self) -> State {
        self.record_until(|_| true);
        let mut newest = *self.seen.last().unwrap();
        self.states.drain(|s| {
            self.seen.push(*s);
            newest = *s;
        });
        newest
    }

    /// Records states until one satisfies `cond`; returns it.
    fn record_until(&mut self, cond: impl Fn(&State) -> bool) -> State {
        let deadline = Instant::now() + T;
        while Instant::now() < deadline {
            let mut hit = None;
            self.states.drain(|s| {
                self.seen.push(*s);
                if hit.is_none() && cond(s) {
                    hit = Some(*s);
                }
            });
            if let Some(s) = hit {
                return s;
            }
            std::thread::sleep(Duration::from_micros(300));
        }
        panic!("no such state; last {:?}", self.seen.last());
    }
}

/// What is wrong, q, qd, how far back the sequence number is, and the expected reason.
type BadCase = (&'static str, [f64; 3], [f64; 3], i64, Why);

#[test]
fn every_bad_setpoint_is_rejected_counted_by_reason_reported_and_never_followed() {
    let cfg = shipped();
    let mut h = Holder::start("sp_bad");
    let events = h.conn.event_subscriber().unwrap();
    let diag = h.conn.diagnostics_subscriber().unwrap();
    let home = h.home;
    let jump = cfg.daemon.max_setpoint_jump_rad;
    let (lo, hi) = (cfg.limits.q_min_rad, cfg.limits.q_max_rad);
    let with = |j: usize, v: f64| {
        let mut q = home;
        q[j] = v;
        q
    };
    // Each bad setpoint follows a good one with the next sequence number; `seq_back` is how
    // far behind that good one's number the bad one is (-1: the next number).
    let cases: Vec<BadCase> = vec![
        (
            "NaN position",
            with(0, f64::NAN),
            [0.0; 3],
            -1,
            Why::NonFinite,
        ),
        (
            "+inf position",
            with(1, f64::INFINITY),
            [0.0; 3],
            -1,
            Why::NonFinite,
        ),
        (
            "-inf position",
            with(2, f64::NEG_INFINITY),
            [0.0; 3],
            -1,
            Why::NonFinite,
        ),
        (
            "NaN velocity",
            home,
            [0.0, f64::NAN, 0.0],
            -1,
            Why::NonFinite,
        ),
        (
            "above q_max",
            with(1, hi[1] + 1e-3),
            [0.0; 3],
            -1,
            Why::OutsideJointLimits,
        ),
        (
            "below q_min",
            with(0, lo[0] - 1e-3),
            [0.0; 3],
            -1,
            Why::OutsideJointLimits,
        ),
        (
            "a jump",
            with(2, home[2] + jump + 1e-3),
            [0.0; 3],
            -1,
            Why::Jump,
        ),
        (
            "over speed",
            home,
            [0.0, 0.0, 1.0 + cfg.limits.qd_max_rad_s[2]],
            -1,
            Why::OverSpeed,
        ),
        ("a repeated number", home, [0.0; 3], 0, Why::OutOfOrder),
        ("a number going back", home, [0.0; 3], 5, Why::OutOfOrder),
    ];
    let mut expected = [0u64; 7];
    let mut reported = BTreeSet::new();
    let mut accepted = 0;
    let mut seq = 100u64;
    for (what, q, qd, back, why) in &cases {
        seq += 1;
        h.send(h.setpoint(seq, home));
        accepted += 1;
        let mut bad = h.setpoint((seq as i64 - back) as u64, *q);
        bad.qd = *qd;
        h.send(bad);
        expected[*why as usize] += 1;
        let d = wait_diag(&diag, what, |d| d.setpoints_rejected == expected);
        assert_eq!(d.setpoints_accepted, accepted, "{what}");
        collect_rejection_events(&events, Duration::ZERO, &mut reported);
    }
    // A setpoint from a sender without the token, and one while the daemon is e-stopped.
    let mut stranger = h.setpoint(seq + 1, home);
    stranger.token ^= 2;
    h.send(stranger);
    expected[Why::NotInControl as usize] += 1;
    check(
        &h.conn
            .request(armd_client::command(armd_ipc_types::CommandCode::EStop), T)
            .unwrap(),
    )
    .unwrap();
    h.send(h.setpoint(seq + 1, home));
    expected[Why::WrongMode as usize] += 1;
    let d = wait_diag(&diag, "stranger and e-stopped", |d| {
        d.setpoints_rejected == expected
    });
    assert_eq!(d.setpoints_accepted, accepted);
    let last = h.record_until(|s| s.setpoints_rejected == expected.iter().sum::<u64>());
    assert_eq!(last.mode, Mode::EStopped.code());
    // Nothing bad was ever followed: the reference stayed at the home pose throughout.
    for s in h.seen.iter().filter(|s| s.mode != Mode::EStopped.code()) {
        assert_eq!(s.q_des, home, "seq {}", s.seq);
    }
    let estopped = h.seen.iter().position(|s| s.mode == Mode::EStopped.code());
    assert_within_limits(&cfg, &h.seen[..estopped.unwrap()]);
    // Each reason was reported by an event naming it.
    collect_rejection_events(&events, Duration::from_millis(200), &mut reported);
    let all: BTreeSet<u32> = Why::ALL.iter().map(|w| w.code()).collect();
    assert_eq!(reported, all, "every rejection reason reported");
}

/// Adds the reasons of the `SetpointRejected` events received so far to `reported`.
fn collect_rejection_events(
    events: &armd_client::EventSubscriber,
    timeout: Duration,
    reported: &mut BTreeSet<u32>,
) {
    for e in events.wait(timeout) {
        if e.kind == EventKind::SetpointRejected.code() {
            reported.insert(e.detail);
        }
    }
}

#[test]
fn a_replayed_setpoint_after_the_stream_timed_out_is_rejected_not_followed() {
    let mut h = Holder::start("sp_replay");
    let diag = h.conn.diagnostics_subscriber().unwrap();
    let home = h.home;
    h.send(h.setpoint(10, home));
    let moved = [home[0], home[1], home[2] + 0.02];
    h.send(h.setpoint(11, moved));
    h.record_until(|s| s.mode == Mode::Tracking.code() && s.q_des == moved);
    // Silence: the watchdog holds the last setpoint.
    h.record_until(|s| s.mode == Mode::Hold.code());
    // A late copy of setpoint 10 (say from a second publisher of the same client).
    h.send(h.setpoint(10, home));
    let d = wait_diag(&diag, "replay rejected", |d| {
        d.setpoints_rejected[Why::OutOfOrder as usize] == 1
    });
    assert_eq!(d.setpoints_accepted, 2);
    let s = h.latest();
    assert_eq!(
        s.mode,
        Mode::Hold.code(),
        "the replay did not restart tracking"
    );
    assert_eq!(s.q_des, moved, "still holding the newest setpoint");
    // The stream resumes with a newer number.
    h.send(h.setpoint(12, moved));
    h.record_until(|s| s.mode == Mode::Tracking.code());
    assert_within_limits(&shipped(), &h.seen);
}

#[test]
fn a_stream_walked_past_a_soft_limit_stops_at_the_limit_and_the_arm_stays_inside() {
    let cfg = shipped();
    let mut h = Holder::start("sp_walk");
    let diag = h.conn.diagnostics_subscriber().unwrap();
    let home = h.home;
    let hi = cfg.limits.q_max_rad[2];
    let step = 1e-3;
    let target = |k: u64| home[2] + step * k as f64;
    // Joint 3 walks from home to 0.1 rad beyond its upper soft limit.
    let n = ((hi + 0.1 - home[2]) / step) as u64;
    let beyond = (1..=n).filter(|&k| target(k) > hi).count() as u64;
    assert!(beyond > 50, "the walk goes past the limit");
    for k in 1..=n {
        h.send(h.setpoint(k, [home[0], home[1], target(k)]));
    }
    let d = wait_diag(&diag, "beyond-limit rejections", |d| {
        d.setpoints_accepted + d.setpoints_rejected.iter().sum::<u64>() == n
    });
    if let Some(i) = h.seen.iter().position(|s| s.faults != 0) {
        panic!("faulted: {:#?}", &h.seen[i.saturating_sub(3)..=i]);
    }
    let mut expected = [0; 7];
    expected[Why::OutsideJointLimits as usize] = beyond;
    assert_eq!(d.setpoints_rejected, expected);
    assert_eq!(d.setpoints_accepted, n - beyond);
    // Keep sending the last accepted pose while the arm settles against the limit.
    let last = target(n - beyond);
    for k in n + 1..n + 300 {
        h.send(h.setpoint(k, [home[0], home[1], last]));
    }
    let top = h.seen.iter().map(|s| s.q_des[2]).fold(f64::MIN, f64::max);
    assert_eq!(top, last, "the reference stops at the last setpoint inside");
    let settled = h.seen.last().unwrap();
    assert!((settled.q[2] - last).abs() < 0.01, "{settled:?}");
    assert_within_limits(&cfg, &h.seen);
}

/// A publisher thread's work: `bursts` of `per_burst` setpoints about every millisecond.
fn flood(
    prefix: &str,
    name: &str,
    bursts: u32,
    per_burst: u32,
    make: impl Fn(u64) -> Setpoint,
) -> u64 {
    let conn = Connection::connect(prefix, name).unwrap();
    let publisher = conn.setpoint_publisher().unwrap();
    let mut sent = 0;
    for _ in 0..bursts {
        for _ in 0..per_burst {
            publisher.send(make(sent)).unwrap();
            sent += 1;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    sent
}

#[test]
fn a_setpoint_flood_from_several_publishers_is_bounded_and_only_the_holder_is_followed() {
    let cfg = shipped();
    let mut h = Holder::start("sp_flood");
    let diag = h.conn.diagnostics_subscriber().unwrap();
    let events = h.conn.event_subscriber().unwrap();
    let (home, token) = (h.home, h.token);
    const FIRST: u64 = 1_000_000;
    h.send(h.setpoint(FIRST, home));
    h.record_until(|s| s.mode == Mode::Tracking.code());
    let prefix = h.conn.prefix().to_string();
    let started = Instant::now();
    // 30 per burst, three publishers: far beyond the 1 kHz loop and the daemon's 16-sample
    // setpoint queue.
    let (bursts, per) = (1500, 30);
    let threads = [0u8, 1, 2].map(|who| {
        let prefix = prefix.clone();
        std::thread::spawn(move || match who {
            // The holder: a slow wobble of joint 3 with ever newer numbers.
            0 => flood(&prefix, "flood-holder", bursts, per, |i| Setpoint {
                token,
                seq: FIRST + 1 + i,
                q: [home[0], home[1], home[2] + 0.02 * (i as f64 * 1e-4).sin()],
                ..Setpoint::default()
            }),
            // The holder's token with old numbers: a replay.
            1 => flood(&prefix, "flood-replay", bursts, per, |i| Setpoint {
                token,
                seq: 1 + i % 1000,
                q: [home[0] + 0.03, home[1], home[2]],
                ..Setpoint::default()
            }),
            // Another client without control, guessing tokens.
            _ => flood(&prefix, "flood-stranger", bursts, per, |i| Setpoint {
                token: token.wrapping_add(2 * (i % 5 + 1)),
                seq: FIRST * 2 + i,
                q: [home[0], home[1] + 0.03, home[2]],
                ..Setpoint::default()
            }),
        })
    });
    let mut running = true;
    while running {
        h.record_until(|_| true);
        running = threads.iter().any(|t| !t.is_finished());
    }
    let secs = started.elapsed().as_secs_f64();
    let sent: Vec<u64> = threads.map(|t| t.join().unwrap()).into();
    let total: u64 = sent.iter().sum();
    println!(
        "flood: {total} setpoints in {secs:.2} s = {:.0} per second ({:.0}x the loop rate)",
        total as f64 / secs,
        total as f64 / secs / 1000.0
    );
    // The holder's stream stops: the watchdog holds its last setpoint.
    h.record_until(|s| s.mode == Mode::Hold.code());
    let d = wait_diag(&diag, "counters settle", |d| d.setpoint_timeouts >= 1);
    let received = d.setpoints_accepted + d.setpoints_rejected.iter().sum::<u64>();
    println!("daemon took {received} of {total}: {d:?}");
    assert!(received <= total + 1, "never counts more than was sent");
    assert!(d.setpoints_accepted <= sent[0] + 1);
    assert!(d.setpoints_accepted > 1, "the holder was followed");
    assert!(d.setpoints_rejected[Why::OutOfOrder as usize] > 0);
    assert!(d.setpoints_rejected[Why::NotInControl as usize] > 0);
    let others = [
        Why::NonFinite,
        Why::OutsideJointLimits,
        Why::OverSpeed,
        Why::Jump,
    ];
    assert!(others
        .iter()
        .all(|w| d.setpoints_rejected[*w as usize] == 0));
    // Only the holder's setpoints were followed: joints 1 and 2 never left home.
    for s in &h.seen {
        assert_eq!(
            [s.q_des[0], s.q_des[1]],
            [home[0], home[1]],
            "seq {}",
            s.seq
        );
        assert!((s.q_des[2] - home[2]).abs() <= 0.02 + 1e-12);
    }
    assert_within_limits(&cfg, &h.seen);
    // The loop kept its grid: one state per cycle, deadlines skipped only as counted. This
    // test's own subscriber may lose samples under load (a gap in seq is its loss, not the
    // daemon's), so the grid is checked across gaps: n cycles later and k more skipped
    // deadlines is exactly n + k periods later.
    for w in h.seen.windows(2) {
        assert!(w[1].seq > w[0].seq, "the state stream went back");
        let cycles = w[1].seq - w[0].seq;
        let skipped = w[1].overruns - w[0].overruns;
        assert_eq!(w[1].t_ns - w[0].t_ns, 1_000_000 * (cycles + skipped));
    }
    // The daemon's own work per cycle stays bounded (its setpoint queue holds 16 samples):
    // the median CPU time of the control thread per cycle is well inside the period, a
    // tenth of it (a cycle's own work is 10-30 µs here; validating 16 setpoints adds a few
    // µs). CPU time leaves out preemption and host stalls, so the bound holds on a busy
    // machine; the wall-clock cycle time and the skipped deadlines (the shared machine's
    // wake-up latency) are only printed.
    let mut cpu: Vec<u64> = h.seen.iter().map(|s| u64::from(s.cycle_cpu_ns)).collect();
    cpu.sort_unstable();
    let median = cpu[cpu.len() / 2];
    let mut wall: Vec<u64> = h.seen.iter().map(|s| s.cycle_ns).collect();
    wall.sort_unstable();
    let (first, last) = (h.seen[0], *h.seen.last().unwrap());
    println!(
        "{} cycles, {} deadlines skipped, cycle CPU median {} us, max {} us; wall-clock \
         median {} us, max {} us",
        last.seq - first.seq,
        last.overruns - first.overruns,
        median / 1000,
        cpu.last().unwrap() / 1000,
        wall[wall.len() / 2] / 1000,
        wall.last().unwrap() / 1000
    );
    assert!(median < 100_000, "median cycle CPU time {median} ns");
    // Reported, but not flooded: at most one event per reason per second.
    let rejected_events = events
        .wait(Duration::from_millis(100))
        .iter()
        .filter(|e| e.kind == EventKind::SetpointRejected.code())
        .count();
    assert!(rejected_events >= 2, "the rejections were reported");
    assert!(
        rejected_events as f64 <= 2.0 * (secs + 2.0),
        "{rejected_events} events"
    );
    let _ = wait_state(&h.conn, T, "still serving", |s| s.mode == Mode::Hold.code());
}
