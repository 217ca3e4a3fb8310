//! `arm-vdev`: a virtual motor board. It opens a pseudo-terminal, prints the path armd
//! should open (the first line of stdout), and runs the simulated arm behind the device
//! side of the serial protocol (docs/serial-protocol.md), with fault injection.
//!
//! ```sh
//! arm-vdev                                   # → /dev/pts/7
//! armd --plant serial --port /dev/pts/7      # in another terminal
//! arm-vdev --link /tmp/ttyARM                # a stable path: restart it to "replug"
//! ```
//!
//! Later stdout lines are JSON events (`usr1`, `faults_begin`, `faults_end`, `stall_begin`,
//! `stall_end`, `flood_begin`, `flood_end`, `late_begin`, `late_end`, `watchdog`, `closed`,
//! `enable_on` and `enable_off` when the torque frames' ENABLE flag changes)
//! and, at exit (SIGTERM, SIGINT, or after `--close-after-s`), one `stats` line. When the
//! reader of stdout goes away, the device stops as on SIGTERM and exits 0, quietly.

mod device;
mod inject;
mod link;
mod pty;
mod timeline;

use armd_config::Config;
use armd_core::model::ArmModel;
use armd_core::plant::SimPlant;
use armd_core::Joints;
use clap::Parser;
use device::{Device, Spec};
use inject::Injector;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use timeline::{event, Timeline};

/// A virtual motor board behind a pseudo-terminal, for armd's serial plant.
#[derive(Debug, Parser)]
// `--version` is the protocol version to announce (fault injection), not the program's.
#[command(name = "arm-vdev", about, disable_version_flag = true)]
struct Args {
    /// armd configuration file: the simulated arm ([plant.truth], else [model]; [plant]'s
    /// initial pose, actuation delay, torque and encoder quantisation, noise) and [serial]
    /// encoder and torque scales.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Device rate announced in Info and used for the arm's clock, Hz (default loop.rate_hz).
    #[arg(long, value_name = "HZ")]
    rate: Option<u16>,
    /// Device id announced in Info.
    #[arg(long, default_value_t = 1)]
    device_id: u32,
    /// The device's command watchdog: zero torque when torque frames stop for longer, ms.
    #[arg(long, value_name = "MS", default_value_t = 50)]
    watchdog_ms: u16,
    /// Announce this protocol version, MAJOR.MINOR (a bare N is N.0; default: this build's,
    /// 1.1). Another one makes armd refuse the device, as old firmware would be.
    #[arg(long, value_name = "V", value_parser = parse_version)]
    version: Option<u16>,
    /// Send Info with this many payload bytes, 29 to 59: this version's 29, then bytes
    /// appended as a newer version's longer Info would have them (with `--version 1.2`, say).
    #[arg(long, value_name = "BYTES", default_value_t = 29)]
    info_len: usize,
    /// The sample clock (`t_us` of sensor frames) starts at this many µs; near 4294967295
    /// it wraps soon, as a firmware's u32 timer does after 71.6 minutes.
    #[arg(long, value_name = "US", default_value_t = 0)]
    clock_start_us: u32,
    /// Also reach the pseudo-terminal at PATH (a symbolic link, replaced if it exists and
    /// removed at exit): a restarted arm-vdev reappears at the same path.
    #[arg(long, value_name = "PATH")]
    link: Option<PathBuf>,
    /// Fraction of frames (each direction) with one byte flipped on the wire.
    #[arg(long, value_name = "FRACTION", default_value_t = 0.0)]
    corrupt: f64,
    /// Fraction of frames (each direction) lost on the wire.
    #[arg(long, value_name = "FRACTION", default_value_t = 0.0)]
    drop: f64,
    /// Bursts of 1–64 random bytes (0x00 among them) sent between frames, per second.
    #[arg(long, value_name = "N", default_value_t = 0.0)]
    garbage_bursts: f64,
    /// Hold back every frame the device sends for this long, ms, then send them at once (a
    /// burst of late frames; each still carries its own sample time)...
    #[arg(long, value_name = "MS")]
    late_ms: Option<u64>,
    /// ...once every this many seconds (default 1).
    #[arg(long, value_name = "S", default_value_t = 1.0)]
    late_every_s: f64,
    /// --corrupt, --drop, --garbage-bursts and --late-ms start this many seconds after the
    /// start...
    #[arg(long, value_name = "S", default_value_t = 0.0)]
    faults_after_s: f64,
    /// ...and last this long (default: to the end), s.
    #[arg(long, value_name = "S")]
    faults_for_s: Option<f64>,
    /// Stall (read nothing, send nothing) for this long, once, ms...
    #[arg(long, value_name = "MS")]
    stall_ms: Option<u64>,
    /// ...this many seconds after the start (default 1).
    #[arg(long, value_name = "S", default_value_t = 1.0)]
    stall_after_s: f64,
    /// Babble for this long, once, ms: send only random bytes, answer nothing...
    #[arg(long, value_name = "MS")]
    flood_ms: Option<u64>,
    /// ...this many seconds after the start (default 1)...
    #[arg(long, value_name = "S", default_value_t = 1.0)]
    flood_after_s: f64,
    /// ...at this many bytes per second (921 600 baud carries 92 160)...
    #[arg(long, value_name = "BYTES", default_value_t = 200_000)]
    flood_rate: u64,
    /// ...with no 0x00 among them (one endless frame instead of many short ones).
    #[arg(long)]
    flood_nonzero: bool,
    /// Amplifiers that do not follow ENABLE for this long, once, ms: no torque applied and
    /// the ENABLED status bit clear while the host sends ENABLE...
    #[arg(long, value_name = "MS")]
    amps_off_ms: Option<u64>,
    /// ...this many seconds after the start (default 1).
    #[arg(long, value_name = "S", default_value_t = 1.0)]
    amps_off_after_s: f64,
    /// Close the port (as if unplugged) and exit after this many seconds.
    #[arg(long, value_name = "S")]
    close_after_s: Option<f64>,
    /// Count every `--…-after-s` from the first SIGUSR1 instead of from the start.
    #[arg(long)]
    after_usr1: bool,
    /// Seed of the fault injection (default: from the clock).
    #[arg(long)]
    seed: Option<u64>,
    /// SCHED_FIFO priority, 0 for normal scheduling: a motor board answers in time, so on a
    /// busy machine run it as armd runs (a warning where not permitted).
    #[arg(long, value_name = "P", default_value_t = 0)]
    priority: u8,
}

fn now_ns() -> u64 {
    armd_rt::now_ns()
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("arm-vdev: {e}");
            ExitCode::from(2)
        }
    }
}

/// `MAJOR.MINOR`, or a bare `N` for `N.0` (the wire bytes of the single-number version N).
fn parse_version(s: &str) -> Result<u16, String> {
    let part = |p: &str| {
        p.parse::<u8>()
            .map_err(|_| format!("`{s}`: expected MAJOR.MINOR, each 0–255"))
    };
    match s.split_once('.') {
        Some((major, minor)) => Ok(armd_serial_proto::version(part(major)?, part(minor)?)),
        None => Ok(armd_serial_proto::version(part(s)?, 0)),
    }
}

fn fraction(name: &str, v: f64) -> Result<f64, String> {
    if (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("--{name} must be between 0 and 1, got {v}"))
    }
}

/// The configuration of `--config`, or the defaults.
fn config(args: &Args) -> Result<Config, String> {
    match &args.config {
        Some(p) => Config::from_file(p).map_err(|e| e.to_string()),
        None => Ok(Config::default()),
    }
}

/// The simulated arm behind the device, at rest at `plant.initial_q_rad`: `SimPlant`
/// integrates `[plant.truth]` where the file has one (the arm as it really is, which the
/// host's controllers do not know), else `[model]`.
fn arm(cfg: &Config, period_s: f64) -> SimPlant {
    let q0 = Joints::from(cfg.plant.initial_q_rad);
    SimPlant::new(ArmModel::from_config(&cfg.model), &cfg.plant, period_s, q0)
}

/// The configuration of `--config` (or the defaults) at the device's rate: `--rate`, else
/// `loop.rate_hz`. The device's clock is the simulated arm's loop, so the loop period's one
/// home (`Config::period_ns`, `period_s`) is then the device's period too: the arm
/// integrates `period_s` a tick as `Device` counts `period_ns` ones.
fn device_config(args: &Args) -> Result<Config, String> {
    let mut cfg = config(args)?;
    let rate = args
        .rate
        .unwrap_or_else(|| u16::try_from(cfg.loop_.rate_hz).unwrap_or(1000));
    cfg.loop_.rate_hz = u32::from(rate);
    Ok(cfg)
}

/// The rate [`device_config`] set (a u16, as Info announces it).
fn device_rate(cfg: &Config) -> u16 {
    u16::try_from(cfg.loop_.rate_hz).expect("device_config sets a u16 rate")
}

fn run(args: &Args) -> Result<(), String> {
    let cfg = device_config(args)?;
    let spec = Spec {
        version: args.version.unwrap_or(device::VERSION),
        device_id: args.device_id,
        rate_hz: device_rate(&cfg),
        watchdog_ms: args.watchdog_ms,
        clock_start_us: args.clock_start_us,
        ..Spec::from_config(&cfg)
    };
    let plant = arm(&cfg, cfg.period_s());
    let mut inj = injector(args)?;
    realtime(args.priority)?;
    let signals = Signals::install()?;
    let pty = pty::Pty::open().map_err(|e| format!("cannot open a pseudo-terminal: {e}"))?;
    let link = match &args.link {
        Some(p) => Some(
            link::Link::create(p, &pty.path)
                .map_err(|e| format!("cannot make the link {}: {e}", p.display()))?,
        ),
        None => None,
    };
    timeline::line(format_args!("{}", pty.path));
    if timeline::stdout_closed() {
        // Nobody reads the path: nobody will open the device.
        return Ok(());
    }
    announce(args, &pty.path, &spec);
    let start = now_ns();
    let mut dev = Device::new(spec, plant, start);
    let mut timeline = Timeline::new(plan(args), start);
    let mut board = Board {
        pty: &pty,
        inj: &mut inj,
        dev: &mut dev,
    };
    if let Some(now) = board.serve_until_end(args, &mut timeline, &signals) {
        // Unplugged: the link goes first, as udev removes it.
        drop(link);
        drop(pty);
        event("closed", now);
    }
    stats(&dev, &inj);
    Ok(())
}

/// The fault injection of the command line, its options checked.
fn injector(args: &Args) -> Result<Injector, String> {
    let seed = args.seed.unwrap_or_else(now_ns);
    let mut inj = Injector::new(
        seed,
        fraction("corrupt", args.corrupt)?,
        fraction("drop", args.drop)?,
    );
    let max_info = armd_serial_proto::MAX_RECEIVE - 5;
    if !(armd_serial_proto::msg::len::INFO..=max_info).contains(&args.info_len) {
        return Err(format!(
            "--info-len must be between 29 and {max_info} bytes, got {}",
            args.info_len
        ));
    }
    inj.info_len = args.info_len;
    if !(args.garbage_bursts >= 0.0 && args.garbage_bursts <= 1e6) {
        return Err(format!(
            "--garbage-bursts must be between 0 and 1000000 per second, got {}",
            args.garbage_bursts
        ));
    }
    if args.late_ms.is_some() && !(args.late_every_s > 0.0 && args.late_every_s.is_finite()) {
        return Err(format!(
            "--late-every-s must be a positive number of seconds, got {}",
            args.late_every_s
        ));
    }
    Ok(inj)
}

/// The process's real-time setup (`--priority`), its warnings on stderr.
fn realtime(priority: u8) -> Result<(), String> {
    let rt = armd_rt::setup::apply(&armd_rt::RtSettings {
        priority,
        ..Default::default()
    })
    .map_err(|e| e.to_string())?;
    for w in rt.warnings() {
        eprintln!("arm-vdev: {w}");
    }
    Ok(())
}

/// The signals the device follows: SIGTERM and SIGINT end it, SIGUSR1 starts the
/// `--after-usr1` schedule.
struct Signals {
    term: Arc<AtomicBool>,
    usr1: Arc<AtomicBool>,
}

impl Signals {
    fn install() -> Result<Self, String> {
        let term = Arc::new(AtomicBool::new(false));
        for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
            signal_hook::flag::register(sig, Arc::clone(&term)).map_err(|e| e.to_string())?;
        }
        let usr1 = Arc::new(AtomicBool::new(false));
        signal_hook::flag::register(signal_hook::consts::SIGUSR1, Arc::clone(&usr1))
            .map_err(|e| e.to_string())?;
        Ok(Self { term, usr1 })
    }
}

/// Says on stderr where the device is and how armd reaches it.
fn announce(args: &Args, path: &str, spec: &Spec) {
    let port = args
        .link
        .as_ref()
        .map_or(path.to_string(), |p| p.display().to_string());
    eprintln!(
        "arm-vdev: virtual device on {path} (protocol v{}, {} Hz, watchdog {} ms); run: armd --plant serial --port {port}",
        armd_serial_proto::Version(spec.version), spec.rate_hz, spec.watchdog_ms
    );
}

/// The timed faults of the command line.
fn plan(args: &Args) -> timeline::Plan {
    timeline::Plan {
        after_usr1: args.after_usr1,
        stall: args.stall_ms.map(|ms| (args.stall_after_s, ms)),
        flood: args.flood_ms.map(|ms| (args.flood_after_s, ms)),
        amps_off: args.amps_off_ms.map(|ms| (args.amps_off_after_s, ms)),
        close_after_s: args.close_after_s,
        faults_after_s: args.faults_after_s,
        faults_for_s: args.faults_for_s,
        garbage_bursts: args.garbage_bursts,
        late: args.late_ms.map(|ms| (ms, args.late_every_s)),
    }
}

/// The running device: its port, its wire (with the faults injected there) and the
/// board behind it.
struct Board<'a> {
    pty: &'a pty::Pty,
    inj: &'a mut Injector,
    dev: &'a mut Device,
}

impl Board<'_> {
    /// Serves until SIGTERM or SIGINT (after draining what the host still sent), a closed
    /// stdout, or the scheduled close: then the time of the close, for the caller to
    /// unplug the port.
    fn serve_until_end(
        &mut self,
        args: &Args,
        timeline: &mut Timeline,
        signals: &Signals,
    ) -> Option<u64> {
        while !timeline::stdout_closed() {
            if signals.term.load(Ordering::Relaxed) {
                drain(self.pty, self.inj, self.dev);
                break;
            }
            let now = now_ns();
            if signals.usr1.load(Ordering::Relaxed) {
                timeline.usr1(now);
            }
            self.dev.amps_off = timeline.amps_off(now);
            if timeline.close_due(now) {
                return Some(now);
            }
            if let Some(ms) = timeline.stall_due(now) {
                self.stall(now, ms);
                continue;
            }
            if let Some(ms) = timeline.flood_due(now) {
                flood(args, self.pty, self.inj, self.dev, ms, &signals.term);
                continue;
            }
            self.faults(now, timeline);
            serve(self.pty, self.inj, self.dev);
        }
        None
    }

    /// Reads nothing and sends nothing for `ms`.
    fn stall(&mut self, now: u64, ms: u64) {
        timeline::event_n(
            "stall_begin",
            now,
            "last_sensor_ns",
            self.inj.last_sensor_ns(),
        );
        std::thread::sleep(std::time::Duration::from_millis(ms));
        event("stall_end", now_ns());
        // The stalled device heard nothing: its watchdog sees the silence before it reads
        // what waited meanwhile.
        if self.dev.on_clock(now_ns()) {
            event("watchdog", now_ns());
        }
    }

    /// The fault window's state at `now`: corruption and loss on or off, garbage bursts,
    /// late frames held back or released.
    fn faults(&mut self, now: u64, timeline: &mut Timeline) {
        let was_active = self.inj.active;
        timeline.faults(now, self.inj);
        // The simulated arm's peak speed is recorded while the window is open: the truth a
        // test holds the host's velocity estimate to.
        match (was_active, self.inj.active) {
            (false, true) => self.dev.reset_peak(),
            (true, false) => self.dev.freeze_peak(),
            _ => {}
        }
        if timeline.burst_due(now) {
            self.inj.garbage_burst(self.pty);
        }
        match (self.inj.holding(), timeline.holding(now)) {
            (false, true) => {
                self.inj.hold();
                event("late_begin", now);
            }
            (true, false) => {
                let frames = self.inj.release(self.pty);
                timeline::event_n("late_end", now, "frames", frames);
            }
            _ => {}
        }
    }
}

/// One turn of the normal service: answers what arrived (waiting up to the next period),
/// and runs the device's clock and watchdog.
fn serve(pty: &pty::Pty, inj: &mut Injector, dev: &mut Device) {
    let mut buf = [0u8; 4096];
    let wait = dev.next_tick_ns().saturating_sub(now_ns()).min(1_000_000);
    if pty.wait(wait) {
        let n = pty.read(&mut buf);
        for &b in &buf[..n] {
            inj.receive(b, |m, rx_errors| dev.on_frame(m, now_ns(), rx_errors))
                .into_iter()
                .for_each(|reply| inj.send(pty, &reply));
        }
        for c in dev.take_changes() {
            // The ENABLE flag of the torque frames changed, with the counts before it.
            timeline::line(format_args!(
                "{{\"event\":\"{}\",\"t_ns\":{},\"torque_frames\":{},\"torque_enabled\":{},\
                 \"torque_disabled\":{}}}",
                if c.on { "enable_on" } else { "enable_off" },
                now_ns(),
                c.counts.torque_frames,
                c.counts.torque_enabled,
                c.counts.torque_disabled
            ));
        }
    }
    if dev.on_clock(now_ns()) {
        event("watchdog", now_ns());
    }
}

/// At exit (SIGTERM, SIGINT): what the host wrote before it stopped still counts, so the
/// frames still on the way are handled (until 50 ms pass without any, at most 0.5 s).
fn drain(pty: &pty::Pty, inj: &mut Injector, dev: &mut Device) {
    let until = now_ns() + 500_000_000;
    let handled = |d: &Device| d.counts.torque_frames + d.counts.torque_ignored + d.counts.hellos;
    while now_ns() < until && pty.wait(50_000_000) {
        let before = handled(dev);
        serve(pty, inj, dev);
        if handled(dev) == before {
            // Readable but nothing new: the host hung up.
            break;
        }
    }
}

/// A babbling device: for `ms`, random bytes at `--flood-rate`, read input thrown away,
/// nothing answered. The arm keeps its clock (and the device its watchdog).
fn flood(
    args: &Args,
    pty: &pty::Pty,
    inj: &mut Injector,
    dev: &mut Device,
    ms: u64,
    term: &AtomicBool,
) {
    let begin = now_ns();
    timeline::event_n("flood_begin", begin, "last_sensor_ns", inj.last_sensor_ns());
    let end = begin + ms * 1_000_000;
    let mut buf = [0u8; 4096];
    let mut sent_ns = begin;
    while now_ns() < end && !term.load(Ordering::Relaxed) {
        while pty.read(&mut buf) > 0 {}
        // Bytes due since the last write, at the rate (at most one buffer at a time).
        let now = now_ns();
        let due = (now - sent_ns) * args.flood_rate / 1_000_000_000;
        if due > 0 {
            inj.garbage(pty, due as usize, args.flood_nonzero);
            sent_ns = now;
        }
        if dev.on_clock(now) {
            event("watchdog", now);
        }
        std::thread::sleep(std::time::Duration::from_micros(500));
    }
    event("flood_end", now_ns());
}

fn stats(dev: &Device, inj: &Injector) {
    let c = dev.counts;
    let r = inj.counts();
    let w = inj.wire();
    timeline::line(format_args!(
        "{{\"event\":\"stats\",\"torque_frames\":{},\"torque_ignored\":{},\"hellos\":{},\
         \"watchdog_trips\":{},\"rx_rejected\":{},\"rx_crc_errors\":{},\"rx_corrupted\":{},\
         \"rx_dropped\":{},\"corrupt_accepted\":{},\"sensor_sent\":{},\"tx_corrupted\":{},\
         \"tx_dropped\":{},\"tx_full\":{},\"garbage_bursts\":{},\"garbage_bytes\":{},\
         \"wire_frames\":{},\"wire_crc_errors\":{},\"wire_framing_errors\":{},\
         \"wire_seq_gaps\":{},\"late_holds\":{},\"late_frames\":{},\
         \"torque_enabled\":{},\"torque_disabled\":{},\"torque_disabled_nonzero\":{},\
         \"peak_speed_rad_s\":[{},{},{}]}}",
        c.torque_frames,
        c.torque_ignored,
        c.hellos,
        c.watchdog_trips,
        r.rx_rejected,
        r.rx_crc_errors,
        r.rx_corrupted,
        r.rx_dropped,
        r.corrupt_accepted,
        r.sent,
        r.tx_corrupted,
        r.tx_dropped,
        r.tx_full,
        r.garbage_bursts,
        r.garbage_bytes,
        w.frames,
        w.crc_errors,
        w.framing_errors,
        w.seq_gaps,
        r.late_holds,
        r.late_frames,
        c.torque_enabled,
        c.torque_disabled,
        c.torque_disabled_nonzero,
        dev.peak_speed()[0],
        dev.peak_speed()[1],
        dev.peak_speed()[2]
    ));
}

#[cfg(test)]
mod tests {
    use super::{arm, config, parse_version, Args, Config};
    use armd_config::PlantConfig;
    use armd_core::model::ArmModel;
    use armd_core::plant::SimPlant;
    use armd_core::Joints;
    use armd_serial_proto::{torque_flags, version, Hello, Message, Torque, PROTOCOL_VERSION};
    use clap::Parser;
    use std::f64::consts::TAU;

    /// Released from horizontal with zero torque, the device's arm of a `--config` with a
    /// `[plant.truth]` swings as the truth does (its encoder counts, over the protocol),
    /// not as `[model]` does.
    #[test]
    fn the_device_simulates_the_configured_truth() {
        let path = std::env::temp_dir().join(format!("arm-vdev-truth-{}.toml", std::process::id()));
        std::fs::write(
            &path,
            "[plant]\ninitial_q_rad = [0.0, 1.5707963267948966, 0.0]\n\
             [plant.truth]\np = [0.033, 0.01152, 0.00836, 0.08283, 0.02682]\n\
             viscous_friction = [0.05, 0.05, 0.05]\n",
        )
        .unwrap();
        let args = Args::try_parse_from(["arm-vdev", "--config", path.to_str().unwrap()]).unwrap();
        let cfg = config(&args);
        std::fs::remove_file(&path).unwrap();
        let cfg = cfg.unwrap();
        let spec = super::Spec::from_config(&cfg);
        let mut dev = super::Device::new(spec, arm(&cfg, 0.001), 0);
        let hello = Message::Hello(Hello {
            protocol_version: PROTOCOL_VERSION,
            nonce: 1,
        });
        assert!(matches!(dev.on_frame(hello, 0, 0), Some(Message::Info(_))));
        // References: the truth's and the model's arm, each as a plain plant.
        let q0 = Joints::from(cfg.plant.initial_q_rad);
        let truth = ArmModel::from_config(&cfg.plant.truth_of(&cfg.model));
        assert_eq!(truth.p, [0.033, 0.01152, 0.00836, 0.08283, 0.02682]);
        assert_eq!(truth.viscous, Joints::repeat(0.05));
        let plain = PlantConfig::default();
        let mut want = SimPlant::new(truth, &plain, 0.001, q0);
        let mut as_model = SimPlant::new(ArmModel::from_config(&cfg.model), &plain, 0.001, q0);
        let counts = |q: Joints| -> [i32; 3] {
            std::array::from_fn(|i| {
                let per_count = TAU / f64::from(cfg.serial.encoder_counts_per_rev[i]);
                ((q[i] - cfg.serial.encoder_offset_rad[i]) / per_count).round() as i32
            })
        };
        let mut last = [0; 3];
        for k in 1..=500u16 {
            let frame = Message::Torque(Torque {
                seq: k,
                tau: [0; 3],
                flags: torque_flags::ENABLE,
            });
            let Some(Message::Sensor(s)) = dev.on_frame(frame, u64::from(k) * 1_000_000, 0) else {
                panic!("no sensor frame for torque frame {k}");
            };
            use armd_core::plant::Plant;
            want.write(&Joints::zeros(), true).unwrap();
            as_model.write(&Joints::zeros(), true).unwrap();
            assert_eq!(s.counts, counts(want.q()), "period {k}");
            last = s.counts;
        }
        let model_counts = counts(as_model.q());
        let apart = (last[1] - model_counts[1])
            .abs()
            .max((last[2] - model_counts[2]).abs());
        // 2²⁰ counts per revolution: thousands of counts are tens of mrad.
        assert!(apart > 1000, "device {last:?}, model {model_counts:?}");
    }

    /// The device's period is the loop period's one home at the device's rate, in ns (the
    /// device's clock) and in s (the simulated arm): at 1500 Hz 666 666 ns, not 1/1500 s.
    #[test]
    fn the_period_is_the_loops_at_the_devices_rate() {
        let args = Args::try_parse_from(["arm-vdev", "--rate", "1500"]).unwrap();
        let cfg = super::device_config(&args).unwrap();
        assert_eq!(super::device_rate(&cfg), 1500);
        assert_eq!(cfg.period_ns(), armd_config::period_ns_at(1500));
        assert_eq!(cfg.period_s(), 666_666e-9);
        let args = Args::try_parse_from(["arm-vdev"]).unwrap();
        let cfg = super::device_config(&args).unwrap();
        assert_eq!(
            u32::from(super::device_rate(&cfg)),
            Config::default().loop_.rate_hz
        );
    }

    #[test]
    fn versions_parse_as_major_minor_and_a_bare_number_is_its_dot_zero() {
        assert_eq!(parse_version("1.1"), Ok(PROTOCOL_VERSION));
        assert_eq!(parse_version("1.0"), Ok(1));
        assert_eq!(parse_version("2"), Ok(version(2, 0)));
        assert!(parse_version("1.x").is_err());
        assert!(parse_version("256.0").is_err());
    }
}
