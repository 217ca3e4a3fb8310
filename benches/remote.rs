//! armd over Zenoh, measured: `cargo bench -p armd-benches --bench remote` (release
//! binaries first: `cargo build --release -p armd -p arm-zenoh -p arm-traj`). Prints one
//! table; BENCHMARKS.md quotes it. Every endpoint is on loopback.
//!
//! - Zenoh's own one-way latency (ping-pong between two sessions of this process, halved),
//!   beside the latency of armd's state through arm-zenoh (receipt − the cycle's deadline)
//!   and through shared memory on the same daemon, in one run.
//! - 8 remote subscribers at 1 kHz for 60 s, every lost sample counted by `seq`.
//! - The daemon's cycle CPU time p99 (from `State.cycle_cpu_ns`) without the bridge and
//!   with the bridge and its 8 subscribers; the bridge's CPU share and RSS.
//! - The report's circle through arm-traj locally, remotely, and remotely behind a proxy
//!   that delays every byte by 10 ms and 50 ms: tracking RMS.

use armd_client::Connection;
use armd_ipc_types::State;
use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::Wait;

const CONFIG: &str = "[limits]\nqd_max_rad_s = [40.0, 40.0, 40.0]\n";

fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let dir = exe.parent().and_then(|d| d.parent()).unwrap().to_path_buf();
    let p = dir.join(name);
    if !p.exists() {
        eprintln!(
            "{} is missing: cargo build --release -p armd -p arm-zenoh -p arm-traj",
            p.display()
        );
        std::process::exit(1);
    }
    p
}

fn pct(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    v[((v.len() - 1) as f64 * p).round() as usize]
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn session(mode: &str, listen: &[String], connect: &[String]) -> zenoh::Session {
    let mut c = zenoh::Config::default();
    let list = |v: &[String]| serde_json::to_string(v).unwrap();
    c.insert_json5("mode", &format!("{mode:?}")).unwrap();
    c.insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    c.insert_json5("listen/endpoints", &list(listen)).unwrap();
    c.insert_json5("connect/endpoints", &list(connect)).unwrap();
    zenoh::open(c).wait().unwrap()
}

/// One-way latencies (µs): `n` pings of a State-sized payload at 1 kHz, RTT / 2.
fn zenoh_one_way(n: usize) -> Vec<f64> {
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let a = session("peer", std::slice::from_ref(&ep), &[]);
    let b = session("client", &[], std::slice::from_ref(&ep));
    let pong = b.declare_publisher("bench/pong").wait().unwrap();
    let _echo = b
        .declare_subscriber("bench/ping")
        .callback(move |s| {
            let _ = pong.put(s.payload().clone()).wait();
        })
        .wait()
        .unwrap();
    let (tx, rx) = mpsc::channel();
    let _back = a
        .declare_subscriber("bench/pong")
        .callback(move |_| {
            let _ = tx.send(Instant::now());
        })
        .wait()
        .unwrap();
    let ping = a.declare_publisher("bench/ping").wait().unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let mut out = Vec::new();
    for _ in 0..n {
        let t0 = Instant::now();
        ping.put(vec![0u8; 288]).wait().unwrap();
        if let Ok(t1) = rx.recv_timeout(Duration::from_secs(1)) {
            out.push((t1 - t0).as_secs_f64() * 1e6 / 2.0);
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    out
}

struct Proc(Child);
impl Drop for Proc {
    fn drop(&mut self) {
        // SAFETY: a signal to our own child.
        unsafe { libc::kill(self.0.id() as libc::pid_t, libc::SIGTERM) };
        let _ = self.0.wait();
    }
}

fn start_armd(prefix: &str, config: &PathBuf) -> Proc {
    let child = Command::new(bin("armd"))
        .args(["--prefix", prefix, "--config"])
        .arg(config)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while Connection::connect(prefix, "bench-wait").is_err() {
        assert!(t0.elapsed() < Duration::from_secs(15), "armd did not start");
        std::thread::sleep(Duration::from_millis(50));
    }
    Proc(child)
}

fn start_bridge(prefix: &str, endpoint: &str) -> Proc {
    let child = Command::new(bin("arm-zenoh"))
        .args(["--prefix", prefix, "--robot", "bench", "--listen", endpoint])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_secs(1));
    Proc(child)
}

/// Local states for `secs`: (latency µs, cycle CPU µs), polled every 20 µs.
fn local_states(prefix: &str, secs: u64) -> (Vec<f64>, Vec<f64>) {
    let conn = Connection::connect(prefix, "bench-local").unwrap();
    let sub = conn.state_subscriber().unwrap();
    let (mut lat, mut cpu) = (Vec::new(), Vec::new());
    let end = Instant::now() + Duration::from_secs(secs);
    while Instant::now() < end {
        sub.drain(|s: &State| {
            lat.push((armd_rt::now_ns().saturating_sub(s.t_ns)) as f64 / 1e3);
            cpu.push(f64::from(s.cycle_cpu_ns) / 1e3);
        });
        std::thread::sleep(Duration::from_micros(20));
    }
    (lat, cpu)
}

/// CPU seconds (user + system) and RSS (kB) of a process.
fn cpu_rss(pid: u32) -> (f64, u64) {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    let after = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = after.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    // SAFETY: sysconf has no preconditions.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    let cpu = (ticks(11) + ticks(12)) / hz;
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    let rss = status
        .lines()
        .find(|l| l.starts_with("VmRSS:"))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(0);
    (cpu, rss)
}

struct Remote {
    received: u64,
    lost: u64,
    lat: Vec<f64>,
}

/// 8 client sessions subscribed to the bridge's state for `secs`, each counting gaps.
fn remote_subscribers(endpoint: &str, secs: u64) -> Vec<Remote> {
    let mut subs = Vec::new();
    let mut keep = Vec::new();
    for i in 0..8 {
        let s = session("client", &[], &[endpoint.to_string()]);
        let acc = Arc::new(Mutex::new((
            None::<u64>,
            Remote {
                received: 0,
                lost: 0,
                lat: Vec::new(),
            },
        )));
        let a = acc.clone();
        let sub = s
            .declare_subscriber("armd/bench/state")
            .callback(move |sample| {
                let now = armd_rt::now_ns();
                let b = sample.payload().to_bytes();
                let seq = u64::from_le_bytes(b[0..8].try_into().unwrap());
                let t_ns = u64::from_le_bytes(b[8..16].try_into().unwrap());
                let mut g = a.lock().unwrap();
                if let Some(prev) = g.0 {
                    g.1.lost += seq.saturating_sub(prev + 1);
                }
                g.0 = Some(seq);
                g.1.received += 1;
                if i == 0 {
                    g.1.lat.push(now.saturating_sub(t_ns) as f64 / 1e3);
                }
            })
            .wait()
            .unwrap();
        keep.push((s, sub));
        subs.push(acc);
    }
    std::thread::sleep(Duration::from_secs(secs));
    drop(keep);
    subs.into_iter()
        .map(|a| {
            let g = Arc::try_unwrap(a).ok().unwrap().into_inner().unwrap();
            g.1
        })
        .collect()
}

/// A TCP proxy on loopback that delays every byte by `delay` each way; its port.
fn delaying_proxy(upstream: u16, delay: Duration, stop: Arc<AtomicBool>) -> u16 {
    let l = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = l.local_addr().unwrap().port();
    l.set_nonblocking(true).unwrap();
    std::thread::spawn(move || {
        while !stop.load(Ordering::Relaxed) {
            match l.accept() {
                Ok((down, _)) => {
                    down.set_nonblocking(false).unwrap();
                    let up = TcpStream::connect(("127.0.0.1", upstream)).unwrap();
                    let _ = (down.set_nodelay(true), up.set_nodelay(true));
                    pipe(down.try_clone().unwrap(), up.try_clone().unwrap(), delay);
                    pipe(up, down, delay);
                }
                Err(_) => std::thread::sleep(Duration::from_millis(5)),
            }
        }
    });
    port
}

fn pipe(mut from: TcpStream, mut to: TcpStream, delay: Duration) {
    let (tx, rx) = mpsc::channel::<(Instant, Vec<u8>)>();
    std::thread::spawn(move || {
        let mut buf = vec![0u8; 65536];
        while let Ok(n) = from.read(&mut buf) {
            if n == 0
                || tx
                    .send((Instant::now() + delay, buf[..n].to_vec()))
                    .is_err()
            {
                break;
            }
        }
    });
    std::thread::spawn(move || {
        for (due, bytes) in rx {
            let now = Instant::now();
            if due > now {
                std::thread::sleep(due - now);
            }
            if to.write_all(&bytes).is_err() {
                break;
            }
        }
        let _ = to.shutdown(std::net::Shutdown::Both);
    });
}

/// arm-traj's circle report (Cartesian RMS in, underruns), locally or via `remote`.
fn circle(prefix: &str, config: &PathBuf, remote: Option<&str>) -> (f64, u64) {
    let mut c = Command::new(bin("arm-traj"));
    match remote {
        Some(ep) => c.args(["--remote", ep, "--robot", "bench"]),
        None => c.args(["--prefix", prefix]),
    };
    let o = c
        .args(["--no-progress", "--json", "--config"])
        .arg(config)
        .arg("circle")
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap_or_else(|e| {
        panic!("arm-traj: {e}: {}", String::from_utf8_lossy(&o.stderr));
    });
    (
        v["rms_cartesian_in"].as_f64().unwrap_or(f64::NAN),
        v["underruns"].as_u64().unwrap_or(u64::MAX),
    )
}

/// Keeps this process, its threads and its children on CPU 0, off the control loop's CPU
/// (armd pins its loop to CPU 1, `rt.cpu`): as arm-zenoh.service does with
/// `CPUAffinity=0`. Loopback traffic is processed on the CPU that sends it, so the bridge
/// and its subscribers on CPU 1 would lengthen the loop's measured CPU time.
fn stay_on_cpu0() {
    // SAFETY: a zeroed cpu_set_t is valid; CPU_SET and sched_setaffinity get valid pointers.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(0, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set);
    }
}

fn main() {
    stay_on_cpu0();
    let dir = std::env::temp_dir().join(format!("armd-bench-remote-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("armd.toml");
    std::fs::write(&config, CONFIG).unwrap();
    let mut rows: Vec<(String, String)> = Vec::new();

    eprintln!("zenoh ping-pong, 3000 pings");
    let mut one_way = zenoh_one_way(3000);

    eprintln!("daemon alone, 20 s");
    let prefix = format!("benchr_{}/", std::process::id());
    let (mut local_lat, mut cpu_alone) = {
        let _armd = start_armd(&prefix, &config);
        local_states(&prefix, 20)
    };

    // The same daemon beside a busy loop on the other CPU: on this VM any load on the
    // second vCPU lengthens the daemon's measured CPU time (the host's stalls count as the
    // thread's time), so the bridge's own cost is its ratio to this, not to the idle run.
    eprintln!("daemon beside a busy loop on CPU 0, 20 s");
    let mut cpu_busy = {
        let _armd = start_armd(&prefix, &config);
        let busy = Proc(
            Command::new("taskset")
                .args(["-c", "0", "sh", "-c", "while :; do :; done"])
                .spawn()
                .unwrap(),
        );
        let cpu = local_states(&prefix, 20).1;
        // SAFETY: a signal to our own child.
        unsafe { libc::kill(busy.0.id() as libc::pid_t, libc::SIGKILL) };
        cpu
    };

    eprintln!("daemon + arm-zenoh + 8 remote subscribers, 60 s");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let armd = start_armd(&prefix, &config);
    let bridge = start_bridge(&prefix, &endpoint);
    let (cpu0, _) = cpu_rss(bridge.0.id());
    let t0 = Instant::now();
    let cpu_with = std::thread::scope(|s| {
        let local = s.spawn(|| local_states(&prefix, 60).1);
        let remote = remote_subscribers(&endpoint, 60);
        (local.join().unwrap(), remote)
    });
    let (cpu1, rss) = cpu_rss(bridge.0.id());
    let wall = t0.elapsed().as_secs_f64();
    let (mut cpu_bridge, subs) = cpu_with;
    let received: u64 = subs.iter().map(|r| r.received).sum();
    let lost: u64 = subs.iter().map(|r| r.lost).sum();
    let mut remote_lat = subs[0].lat.clone();

    eprintln!("circles: local, remote, remote +10 ms, remote +50 ms");
    let conn = Connection::connect(&prefix, "bench-enable").unwrap();
    let reply = conn
        .request(
            armd_client::command(armd_ipc_types::CommandCode::Enable),
            Duration::from_secs(1),
        )
        .unwrap();
    armd_client::check(&reply).expect("enable");
    drop(conn);
    // A first run brings the arm from its hanging pose to the circle's top, so that the
    // measured runs all start there, with the same integrator state.
    let _ = circle(&prefix, &config, None);
    let local_c = circle(&prefix, &config, None);
    let remote_c = circle(&prefix, &config, Some(&endpoint));
    let port: u16 = endpoint.rsplit(':').next().unwrap().parse().unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let mut delayed = Vec::new();
    for ms in [10, 50] {
        let p = delaying_proxy(port, Duration::from_millis(ms), stop.clone());
        delayed.push((
            ms,
            circle(&prefix, &config, Some(&format!("tcp/127.0.0.1:{p}"))),
        ));
    }
    stop.store(true, Ordering::Relaxed);
    drop(bridge);
    drop(armd);

    let (z50, z99) = (pct(&mut one_way, 0.5), pct(&mut one_way, 0.99));
    let (l50, l99) = (pct(&mut local_lat, 0.5), pct(&mut local_lat, 0.99));
    let (r50, r99) = (pct(&mut remote_lat, 0.5), pct(&mut remote_lat, 0.99));
    let added = r50 - l50;
    rows.push((
        "Zenoh one-way (ping-pong / 2), loopback".into(),
        format!("p50 {z50:.1} µs, p99 {z99:.1} µs"),
    ));
    rows.push((
        "state latency, shared memory (receipt − deadline)".into(),
        format!("p50 {l50:.1} µs, p99 {l99:.1} µs"),
    ));
    rows.push((
        "state latency, through arm-zenoh".into(),
        format!("p50 {r50:.1} µs, p99 {r99:.1} µs"),
    ));
    rows.push((
        "added by the bridge and the network, p50 (goal ≤ 1.5× Zenoh one-way)".into(),
        format!("{added:.1} µs = {:.2}× Zenoh one-way", added / z50),
    ));
    rows.push((
        "8 remote subscribers, 60 s: samples received, lost (goal 0)".into(),
        format!("{received}, {lost}"),
    ));
    let (a99, b99) = (pct(&mut cpu_alone, 0.99), pct(&mut cpu_bridge, 0.99));
    let busy99 = pct(&mut cpu_busy, 0.99);
    rows.push((
        "daemon cycle CPU p99: alone / beside a busy loop / with bridge + 8 subscribers".into(),
        format!("{a99:.1} / {busy99:.1} / {b99:.1} µs"),
    ));
    rows.push((
        "with bridge ÷ alone; with bridge ÷ beside a busy loop (goal ≤ 1.1×)".into(),
        format!("{:.2}×; {:.2}×", b99 / a99, b99 / busy99),
    ));
    rows.push((
        "arm-zenoh at 1 kHz with 8 subscribers: CPU, RSS".into(),
        format!(
            "{:.1} % of a core, {:.1} MiB",
            100.0 * (cpu1 - cpu0) / wall,
            rss as f64 / 1024.0
        ),
    ));
    rows.push((
        "circle, Cartesian RMS: local".into(),
        format!("{:.4} in, {} underruns", local_c.0, local_c.1),
    ));
    let rel = |x: f64| 100.0 * (x - local_c.0) / local_c.0;
    rows.push((
        "circle, remote (goal within 5 % of local)".into(),
        format!(
            "{:.4} in ({:+.1} %), {} underruns",
            remote_c.0,
            rel(remote_c.0),
            remote_c.1
        ),
    ));
    for (ms, (rms, under)) in delayed {
        rows.push((
            format!("circle, remote +{ms} ms each way (delaying proxy)"),
            format!("{rms:.4} in ({:+.1} %), {under} underruns", rel(rms)),
        ));
    }
    println!("\n| measurement | result |\n|---|---|");
    for (k, v) in rows {
        println!("| {k} | {v} |");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
