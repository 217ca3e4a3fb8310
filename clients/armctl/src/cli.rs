//! The command-line interface. Names and flags here are armctl's public interface.

use armd_client::args;
use armd_config::ControllerKind;
use armd_plan::args::{ExciteArgs, PathArgs};
use clap::{CommandFactory, FromArgMatches, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

/// At least one example per subcommand (its name, the command line, what it does):
/// `armctl help` lists them all, `armctl help <subcommand>` shows its own, and the man page
/// has them in EXAMPLES. The tests below check that every subcommand has one and that each
/// parses.
pub const EXAMPLES: &[(&str, &str, &str)] = &[
    (
        "ik",
        "armctl ik 13.5 0 8",
        "joint angles (rad) for a tip position (in)",
    ),
    (
        "fk",
        "armctl fk 0 0.367124 0.133762",
        "tip position (in) for joint angles",
    ),
    (
        "sim",
        "armctl sim --controller pd --traj step --metrics",
        "step response offline, with metrics",
    ),
    (
        "sim",
        "armctl sim --controller ctc --traj excite --seed 3 --out excite.csv",
        "identification excitation offline, to CSV",
    ),
    (
        "status",
        "armctl status --json",
        "mode, faults, gains, timing, link",
    ),
    (
        "enable",
        "armctl enable",
        "disabled → hold at the current pose",
    ),
    ("disable", "armctl disable", "zero torque"),
    ("estop", "armctl estop", "emergency stop, latched"),
    ("reset", "armctl reset", "faulted or e-stopped → disabled"),
    ("hold", "armctl hold", "hold the current desired pose"),
    (
        "move",
        "armctl move --xyz 13.5,0,8 --wait",
        "move the tip, wait for the end",
    ),
    (
        "move",
        "armctl move --xyz 13.5,0,8 --linear",
        "move the tip along the straight line",
    ),
    (
        "controller",
        "armctl controller pid-ff",
        "select PID + feed-forward",
    ),
    (
        "gains",
        "armctl gains --kp 60 --kd 2",
        "set Kp and Kd of every joint",
    ),
    (
        "watch",
        "armctl watch --rate 5 --count 10",
        "ten state lines, five a second",
    ),
    (
        "step",
        "armctl step --joint 2 --size 0.3",
        "step response on the live arm",
    ),
    (
        "jog",
        "armctl jog --joint 1 --speed 0.3 --for 2",
        "turn joint 1 at 0.3 rad/s for 2 s",
    ),
    (
        "jog",
        "armctl jog --xyz 0,0,1",
        "raise the tip at 1 in/s until Ctrl-C",
    ),
    (
        "plot",
        "armctl plot run.csv --kind xz -o xz.png",
        "draw a recorded x–z path",
    ),
    (
        "record",
        "armctl record --out logs --duration 10",
        "record 10 s to CSV and MCAP",
    ),
    (
        "completions",
        "armctl completions bash > armctl.bash",
        "bash completions",
    ),
    ("man", "armctl man > armctl.1", "this manual page, in roff"),
    ("demo", "armctl demo --out demo", "the whole system at work"),
    (
        "identify",
        "armctl identify run.csv --validate check.csv --out arm.toml",
        "fit the model to logged motion",
    ),
    (
        "report",
        "armctl report --out report",
        "the lab report's experiments, offline, into report/report.md",
    ),
    (
        "report",
        "armctl report --config arm.toml --out arm-report",
        "the same on a model from armctl identify --out",
    ),
    ("help", "armctl help move", "the options of one subcommand"),
];

/// The command line with its examples (see [`EXAMPLES`]).
pub fn command() -> clap::Command {
    let width = EXAMPLES.iter().map(|(_, e, _)| e.len()).max().unwrap_or(0);
    let mut all = String::from("Examples:\n");
    let mut cmd = Cli::command();
    let mut own: Vec<(&str, Vec<String>)> = Vec::new();
    for (name, example, what) in EXAMPLES {
        all.push_str(&format!("  {example:<width$}  # {what}\n"));
        let line = format!("  {example}  # {what}");
        match own.iter_mut().find(|(n, _)| n == name) {
            Some((_, lines)) => lines.push(line),
            None => own.push((name, vec![line])),
        }
    }
    for (name, lines) in own {
        // `help` is clap's own, added when the command is built.
        if name != "help" {
            let heading = if lines.len() > 1 {
                "Examples"
            } else {
                "Example"
            };
            cmd = cmd.mut_subcommand(name, |sub| {
                sub.after_help(format!("{heading}:\n{}", lines.join("\n")))
            });
        }
    }
    cmd.mut_subcommand("sim", shared_flag_help).after_help(all)
}

/// Parses the process's arguments (exits on bad ones, or after printing help).
pub fn parse() -> Cli {
    let matches = command().get_matches();
    Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit())
}

#[derive(Debug, Parser)]
#[command(
    name = "armctl",
    version,
    about = "Command line of armd, the robot-arm control daemon"
)]
#[command(propagate_version = true)]
pub struct Cli {
    /// The daemon over the network, through arm-zenoh (docs/remote.md): before or after
    /// the subcommand, for those that talk to a daemon.
    #[cfg(feature = "remote")]
    #[command(flatten)]
    pub remote: armd_remote::RemoteArgs,
    /// Which local daemon: before or after the subcommand.
    #[command(flatten)]
    pub daemon: DaemonFlags,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Inverse kinematics: joint angles (rad) for a tip position (inches).
    #[command(allow_negative_numbers = true)]
    Ik {
        #[arg(value_parser = args::finite, allow_hyphen_values = true)]
        x: f64,
        #[arg(value_parser = args::finite, allow_hyphen_values = true)]
        y: f64,
        #[arg(value_parser = args::finite, allow_hyphen_values = true)]
        z: f64,
        /// Print {"q":[θ1,θ2,θ3]}.
        #[arg(long)]
        json: bool,
    },
    /// Forward kinematics: tip position (inches) for joint angles (rad).
    #[command(allow_negative_numbers = true)]
    Fk {
        #[arg(value_parser = args::finite, allow_hyphen_values = true)]
        q1: f64,
        #[arg(value_parser = args::finite, allow_hyphen_values = true)]
        q2: f64,
        #[arg(value_parser = args::finite, allow_hyphen_values = true)]
        q3: f64,
        /// Print {"x":..,"y":..,"z":..}.
        #[arg(long)]
        json: bool,
    },
    /// Offline simulation: the daemon's control code against the simulated arm, in
    /// lockstep and faster than real time.
    Sim(Box<SimArgs>),
    /// The daemon's mode, controller, faults, control holder and gains, and one state
    /// sample.
    Status {
        #[arg(skip)]
        daemon: DaemonArgs,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Disabled → hold at the current pose.
    Enable {
        #[arg(skip)]
        daemon: DaemonArgs,
    },
    /// Zero torque (from any mode but faulted and e-stopped).
    Disable {
        #[arg(skip)]
        daemon: DaemonArgs,
    },
    /// Emergency stop: zero torque, latched until `reset`.
    Estop {
        #[arg(skip)]
        daemon: DaemonArgs,
    },
    /// Faulted or e-stopped → disabled.
    Reset {
        #[arg(skip)]
        daemon: DaemonArgs,
    },
    /// Hold the current desired pose.
    Hold {
        #[arg(skip)]
        daemon: DaemonArgs,
    },
    /// Move to a joint or Cartesian target along the daemon's interpolation.
    Move(MoveArgs),
    /// Select the control law.
    Controller {
        #[arg(skip)]
        daemon: DaemonArgs,
        /// off, pd, pid, pid-ff, model-ff or ctc.
        #[arg(value_name = "NAME", value_parser = parse_controller)]
        name: ControllerKind,
    },
    /// Set gains; the ones not given keep their current value.
    Gains(GainsArgs),
    /// Print the state at a fixed rate until Ctrl-C (any number of watchers at once).
    Watch(WatchArgs),
    /// Step response on the live daemon: rise time, overshoot, steady-state error.
    Step(StepArgs),
    /// Jog a joint at a speed, or the tip at a velocity, until Ctrl-C (or --for): the
    /// daemon ramps up and down jerk-limited and stops by itself if armctl stops sending.
    Jog(JogArgs),
    /// Plot a recorded or simulated CSV (arm-logger or `armctl sim --out`).
    Plot(PlotArgs),
    /// Record the state stream (shorthand for `arm-logger`; arguments pass through).
    #[command(disable_help_flag = true)]
    Record {
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// Print shell completions for bash, zsh, fish, elvish or powershell.
    Completions { shell: clap_complete::Shell },
    /// Print the man page (roff) on standard output.
    Man,
    /// The whole system at work: circle and figure-eight with pid-ff and ctc, recorded
    /// and plotted (starts armd on the simulated plant if none is running).
    Demo(DemoArgs),
    /// Identify the model's parameters ([model], controller.ff_inertia) from logged motion
    /// (arm-logger or `armctl sim --out` CSV files); see docs/identification.md.
    Identify(IdentifyArgs),
    /// Run every experiment of the lab report on the simulated arm (offline) and write
    /// DIR/report.md with its figures, CSVs and the `armctl sim` line of each; with --live,
    /// also through the running daemon, beside the model (docs/report.md).
    Report(ReportArgs),
}

#[derive(Debug, clap::Args)]
pub struct ReportArgs {
    /// Directory for report.md, its figures and CSVs (created if missing; default: the
    /// current directory).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Configuration every experiment runs on, e.g. the identified one of `armctl identify
    /// --out` (default: the shipped defaults); its gains are the tracking experiments'.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Also run the experiments through the running daemon (`--prefix`), its soft limits
    /// and e-stop in force, and set its rows beside the model's (docs/report.md).
    #[arg(long)]
    pub live: bool,
    /// With --live: do not ask before each motion (without it, stdin must be a terminal).
    #[arg(long, requires = "live")]
    pub yes: bool,
    #[arg(skip)]
    pub daemon: DaemonArgs,
}

#[derive(Debug, clap::Args)]
pub struct IdentifyArgs {
    /// Logs to fit (CSV from arm-logger or `armctl sim --out`, or arm-logger's MCAP).
    #[arg(required = true, value_name = "LOG")]
    pub logs: Vec<PathBuf>,
    /// Logs not used for the fit, to report the torque prediction error on.
    #[arg(long, value_name = "LOG", num_args = 1..)]
    pub validate: Vec<PathBuf>,
    /// Write the configuration with the identified [model] and controller.ff_inertia.
    #[arg(long, value_name = "FILE.toml")]
    pub out: Option<PathBuf>,
    /// Overwrite --out if it exists.
    #[arg(long, requires = "out")]
    pub force: bool,
    /// Configuration the written file is based on (default: the shipped defaults); its
    /// model.g is the gravity of the fit.
    #[arg(long, value_name = "BASE.toml")]
    pub config: Option<PathBuf>,
    /// Cut-off of the zero-phase Butterworth low-pass on q and τ, Hz.
    #[arg(long, value_name = "HZ", value_parser = args::positive, default_value_t = armd_core::ident::filter::DEFAULT_CUTOFF_HZ)]
    pub cutoff_hz: f64,
    /// Refuse when the condition number of the column-scaled regressor exceeds this.
    #[arg(long, value_name = "K", value_parser = args::positive, default_value_t = armd_core::ident::DEFAULT_MAX_CONDITION)]
    pub max_condition: f64,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Plot measured and predicted torque per joint (validation logs when given).
    #[arg(long, value_name = "FILE.png|svg")]
    pub plot: Option<PathBuf>,
}

#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    #[arg(skip)]
    pub daemon: DaemonArgs,
    /// Directory for the recordings and plots (default: the current directory).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

#[derive(Debug, clap::Args)]
pub struct StepArgs {
    #[arg(skip)]
    pub daemon: DaemonArgs,
    /// Joint to step, 1 to 3.
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=3), value_name = "N")]
    pub joint: u8,
    /// Step size, rad (at most daemon.max_step_rad).
    #[arg(long, value_name = "RAD", value_parser = args::finite, allow_hyphen_values = true)]
    pub size: f64,
    /// Move here first (joint angles, rad); default: step from the held pose.
    #[arg(long, value_name = "A,B,C", value_parser = args::triple, allow_hyphen_values = true)]
    pub from: Option<[f64; 3]>,
    /// Duration of the move to --from, s.
    #[arg(long = "move-duration", value_name = "S", value_parser = args::positive, default_value_t = 2.0)]
    pub move_s: f64,
    /// Gains for the step, restored afterwards.
    #[command(flatten)]
    pub gains: GainFlags,
    /// How long to record the response, s.
    #[arg(long, value_name = "S", value_parser = args::positive, default_value_t = 1.5)]
    pub duration: f64,
    #[arg(long)]
    pub json: bool,
}

/// What `armctl plot` draws.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PlotKind {
    /// One panel per joint: q and q_des against time.
    Step,
    /// The tip's desired and actual path in the x–z plane.
    Xz,
    /// All joints in one chart.
    Joints,
}

#[derive(Debug, clap::Args)]
pub struct PlotArgs {
    /// A CSV with a header naming t, q1..q3, q_des1..q_des3 (and x, z, x_des, z_des for xz),
    /// or an MCAP file written by arm-logger.
    pub csv: PathBuf,
    #[arg(long, value_enum, default_value_t = PlotKind::Joints)]
    pub kind: PlotKind,
    /// Output file, .png or .svg.
    #[arg(short = 'o', long = "out", value_name = "FILE")]
    pub out: PathBuf,
}

/// The flags that select the daemon, global like `--remote`: `armctl --prefix P status`
/// and `armctl status --prefix P` are the same. Offline subcommands refuse them by name.
#[derive(Debug, Clone, clap::Args)]
pub struct DaemonFlags {
    /// Service prefix of the daemon ($ARMD_PREFIX sets the default).
    #[arg(long, value_name = "P", global = true)]
    pub prefix: Option<String>,
    /// How long to wait for the daemon's reply (and for a state sample), ms [default: 1000].
    #[arg(
        long,
        value_name = "MS",
        global = true,
        value_parser = clap::value_parser!(u64).range(1..)
    )]
    pub timeout_ms: Option<u64>,
}

impl DaemonFlags {
    /// Whether either flag was given.
    pub fn given(&self) -> bool {
        self.prefix.is_some() || self.timeout_ms.is_some()
    }
}

/// Where to find the daemon, shared by every subcommand that talks to it: the global
/// [`DaemonFlags`] with their defaults filled in ([`Command::daemon_mut`]).
#[derive(Debug, Clone)]
pub struct DaemonArgs {
    pub prefix: String,
    pub timeout_ms: u64,
}

impl Default for DaemonArgs {
    fn default() -> Self {
        Self {
            prefix: armd_client::default_prefix(),
            timeout_ms: 1000,
        }
    }
}

impl DaemonArgs {
    pub fn from_flags(f: &DaemonFlags) -> Self {
        let d = Self::default();
        Self {
            prefix: f.prefix.clone().unwrap_or(d.prefix),
            timeout_ms: f.timeout_ms.unwrap_or(d.timeout_ms),
        }
    }
}

impl Command {
    /// The subcommand's name, as typed.
    pub fn name(&self) -> &'static str {
        match self {
            Command::Ik { .. } => "ik",
            Command::Fk { .. } => "fk",
            Command::Sim(_) => "sim",
            Command::Status { .. } => "status",
            Command::Enable { .. } => "enable",
            Command::Disable { .. } => "disable",
            Command::Estop { .. } => "estop",
            Command::Reset { .. } => "reset",
            Command::Hold { .. } => "hold",
            Command::Move(_) => "move",
            Command::Controller { .. } => "controller",
            Command::Gains(_) => "gains",
            Command::Watch(_) => "watch",
            Command::Step(_) => "step",
            Command::Jog(_) => "jog",
            Command::Plot(_) => "plot",
            Command::Record { .. } => "record",
            Command::Completions { .. } => "completions",
            Command::Man => "man",
            Command::Demo(_) => "demo",
            Command::Identify(_) => "identify",
            Command::Report(_) => "report",
        }
    }

    /// Whether the subcommand needs no running daemon (`record` runs arm-logger, which
    /// does).
    pub fn is_offline(&self) -> bool {
        matches!(
            self,
            Command::Ik { .. }
                | Command::Fk { .. }
                | Command::Sim(_)
                | Command::Plot(_)
                | Command::Record { .. }
                | Command::Completions { .. }
                | Command::Man
                | Command::Identify(_)
        ) || matches!(self, Command::Report(a) if !a.live)
    }

    /// The daemon this subcommand talks to; `None` for the offline ones.
    pub fn daemon_mut(&mut self) -> Option<&mut DaemonArgs> {
        match self {
            Command::Status { daemon, .. }
            | Command::Enable { daemon }
            | Command::Disable { daemon }
            | Command::Estop { daemon }
            | Command::Reset { daemon }
            | Command::Hold { daemon }
            | Command::Controller { daemon, .. } => Some(daemon),
            Command::Move(a) => Some(&mut a.daemon),
            Command::Gains(a) => Some(&mut a.daemon),
            Command::Watch(a) => Some(&mut a.daemon),
            Command::Step(a) => Some(&mut a.daemon),
            Command::Jog(a) => Some(&mut a.daemon),
            Command::Demo(a) => Some(&mut a.daemon),
            Command::Report(a) if a.live => Some(&mut a.daemon),
            _ => None,
        }
    }
}

#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("what").required(true).args(["joint", "xyz"])))]
pub struct JogArgs {
    #[arg(skip)]
    pub daemon: DaemonArgs,
    /// Joint to jog, 1 to 3 (with --speed).
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=3), value_name = "N", requires = "speed")]
    pub joint: Option<u8>,
    /// The joint's speed, rad/s (negative: the other way); at most the motion speed limit.
    #[arg(long, value_name = "RAD_S", value_parser = args::finite, allow_hyphen_values = true, requires = "joint")]
    pub speed: Option<f64>,
    /// The tip's velocity, inches/s, in the base frame (turned into joint speeds with the
    /// arm's Jacobian at the commanded pose, refreshed with every keep-alive).
    #[arg(long, value_name = "DX,DY,DZ", value_parser = args::triple, allow_hyphen_values = true)]
    pub xyz: Option<[f64; 3]>,
    /// Stop after this many seconds (default: at Ctrl-C).
    #[arg(long = "for", value_name = "S", value_parser = args::positive)]
    pub for_s: Option<f64>,
    /// Scales the ramps' limits (speed × s, acceleration × s², jerk × s³), in (0, 1].
    #[arg(long, value_name = "S", value_parser = args::positive, default_value_t = 1.0)]
    pub speed_scale: f64,
    /// Print where the arm stopped as one JSON object.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("target").required(true).args(["joint", "xyz"])))]
pub struct MoveArgs {
    #[arg(skip)]
    pub daemon: DaemonArgs,
    /// Target joint angles, rad.
    #[arg(long, value_name = "A,B,C", value_parser = args::triple, allow_hyphen_values = true)]
    pub joint: Option<[f64; 3]>,
    /// Target tip position, inches.
    #[arg(long, value_name = "X,Y,Z", value_parser = args::triple, allow_hyphen_values = true)]
    pub xyz: Option<[f64; 3]>,
    /// Duration of the move, s: the time-optimal move (with --linear, the time-optimal
    /// line) stretched to it; refused, naming the optimum, when shorter. Default: the
    /// time-optimal move within the motion limits.
    #[arg(long, value_name = "S", value_parser = args::positive)]
    pub duration: Option<f64>,
    /// Return only when the move has finished (or failed); times out after the move's
    /// duration plus 2 s. A --linear move always waits.
    #[arg(long)]
    pub wait: bool,
    /// Move the tip along the straight line to --xyz, jerk-limited along it, every point
    /// checked against the daemon's limits before anything moves; planned here and
    /// streamed through the daemon's trajectory buffer.
    #[arg(long, requires = "xyz", conflicts_with = "joint")]
    pub linear: bool,
    /// Scale of the motion limits, (0, 1]: speed × S, acceleration × S², jerk × S³, the
    /// same path in 1/S the time (with --linear, of the path limits 10 in/s, 50 in/s²,
    /// 500 in/s³).
    #[arg(long, value_name = "S", value_parser = args::speed_scale, default_value_t = 1.0)]
    pub speed_scale: f64,
}

#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("gain").required(true).multiple(true).args(["kp", "kd", "ki"])))]
pub struct GainsArgs {
    #[arg(skip)]
    pub daemon: DaemonArgs,
    #[command(flatten)]
    pub gains: GainFlags,
}

/// `--kp --kd --ki`, shared by `sim`, `gains` and `step`.
#[derive(Debug, Clone, Copy, clap::Args)]
pub struct GainFlags {
    /// Proportional gain: one value for all joints or three separated by commas
    /// (ctc: outer-loop gain in 1/s²).
    #[arg(long, value_name = "K", value_parser = args::gains)]
    pub kp: Option<[f64; 3]>,
    /// Derivative gain (ctc: outer-loop gain in 1/s).
    #[arg(long, value_name = "K", value_parser = args::gains)]
    pub kd: Option<[f64; 3]>,
    /// Integral gain (not used by ctc: must be 0 or absent).
    #[arg(long, value_name = "K", value_parser = args::gains)]
    pub ki: Option<[f64; 3]>,
}

impl GainFlags {
    /// `current` with the given flags replacing their values.
    pub fn over(&self, current: armd_client::Gains) -> armd_client::Gains {
        armd_client::Gains {
            kp: self.kp.unwrap_or(current.kp),
            kd: self.kd.unwrap_or(current.kd),
            ki: self.ki.unwrap_or(current.ki),
        }
    }
}

#[derive(Debug, clap::Args)]
pub struct WatchArgs {
    #[arg(skip)]
    pub daemon: DaemonArgs,
    /// Lines per second.
    #[arg(long, value_name = "HZ", value_parser = args::positive, default_value_t = 10.0)]
    pub rate: f64,
    /// Exit after this many lines.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub count: Option<u64>,
    /// Print one JSON object per line.
    #[arg(long)]
    pub json: bool,
}

/// Trajectory kinds of `armctl sim`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TrajKind {
    /// Hold the initial pose.
    Hold,
    /// Step every joint by --step rad at t = 0.
    Step,
    /// The report's cubic: +--step rad at 1 s, back at 2 s.
    Cubic,
    /// The report's circle in the x–z plane.
    Circle,
    /// The report's figure-eight in the x–z plane.
    Infinity,
    /// An excitation for identifying the dynamics from --q0: a Fourier series per joint
    /// optimised for the regressor's condition number, at rest at both ends (--seed,
    /// --period-s, --harmonics, --periods, --amplitude).
    Excite,
}

/// `armctl sim`'s words for the flags it shares with arm-traj (the flags themselves are
/// armd-plan's): here one command takes them all, so each names the trajectories it is for.
const SHARED_FLAG_HELP: [(&str, &str); 9] = [
    ("center", "Centre of circle or infinity, inches"),
    (
        "radius",
        "Radius of circle or infinity, inches (default 4 for the circle, 6 for infinity)",
    ),
    ("period", "Period of circle or infinity, s"),
    (
        "repetitions",
        "Laps of circle or infinity (as arm-traj's --repetitions)",
    ),
    (
        "seed",
        "Excitation: seed of the coefficient search (the same seed, the same trajectory)",
    ),
    ("period_s", "Excitation: period of the Fourier series, s"),
    ("harmonics", "Excitation: harmonics per joint"),
    ("periods", "Excitation: periods run"),
    (
        "amplitude",
        "Excitation: scale of the optimised motion, 0 < A ≤ 1 (1: as large as the limits \
         allow; e.g. 0.3 for a first run on a real arm; above 1 is refused by the limits)",
    ),
];

fn shared_flag_help(mut cmd: clap::Command) -> clap::Command {
    for (id, help) in SHARED_FLAG_HELP {
        cmd = cmd.mut_arg(id, |a| a.help(help));
    }
    cmd
}

#[derive(Debug, Clone, clap::Args)]
#[command(allow_negative_numbers = true)]
pub struct SimArgs {
    /// Configuration file (TOML); the shipped defaults when absent.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Control law.
    #[arg(long, value_name = "NAME", value_parser = parse_controller)]
    pub controller: ControllerKind,
    #[command(flatten)]
    pub gains: GainFlags,
    /// Trajectory.
    #[arg(long, value_enum)]
    pub traj: TrajKind,
    /// Step size (step) or amplitude (cubic), rad.
    #[arg(long, value_name = "RAD", value_parser = args::finite, default_value_t = 0.5)]
    pub step: f64,
    /// Initial joint angles, rad (default: the trajectory's start pose, or the config's
    /// plant.initial_q_rad for hold, step and cubic). The arm starts at rest.
    #[arg(long, value_name = "A,B,C", value_parser = args::triple)]
    pub q0: Option<[f64; 3]>,
    #[command(flatten)]
    pub path: PathArgs,
    #[command(flatten)]
    pub excite: ExciteArgs,
    /// Simulated time, s (default: the trajectory's length plus 1 s; 2 s for a step).
    #[arg(long, value_name = "S", value_parser = args::positive)]
    pub duration: Option<f64>,
    /// Control rate, Hz (overrides loop.rate_hz).
    #[arg(long, value_name = "HZ")]
    pub rate: Option<u32>,
    /// Write one CSV row per control period.
    #[arg(long, value_name = "FILE.csv")]
    pub out: Option<PathBuf>,
    /// Print step metrics (step) or tracking metrics (other trajectories).
    #[arg(long)]
    pub metrics: bool,
    /// Print metrics as JSON.
    #[arg(long)]
    pub json: bool,
    /// Plot the step response or the x–z path.
    #[arg(long, value_name = "FILE.png|svg")]
    pub plot: Option<PathBuf>,
}

fn parse_controller(s: &str) -> Result<ControllerKind, String> {
    s.parse()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_interface_is_consistent() {
        command().debug_assert();
    }

    #[test]
    fn sim_takes_arm_trajs_path_and_excitation_flags_in_its_own_words() {
        let words = "armctl sim --controller pid --traj circle --center -2,0,8 --repetitions 3 \
                     --seed 4";
        let m = command()
            .try_get_matches_from(words.split_whitespace())
            .unwrap();
        let Command::Sim(args) = Cli::from_arg_matches(&m).unwrap().command else {
            panic!("not sim");
        };
        assert_eq!(args.path.center, Some([-2.0, 0.0, 8.0]));
        assert_eq!(args.path.spec().repetitions, 3.0);
        assert_eq!(args.excite.params().seed, 4);
        let help = command()
            .find_subcommand_mut("sim")
            .unwrap()
            .render_help()
            .to_string();
        for (_, words) in SHARED_FLAG_HELP {
            assert!(help.contains(&words[..40.min(words.len())]), "{words}");
        }
    }

    /// Every subcommand clap knows (its own `help` too) has an example, each example names
    /// a subcommand and parses, and `armctl help` and the man page show them all.
    #[test]
    fn every_subcommand_has_an_example_that_parses() {
        let mut cmd = command();
        cmd.build();
        let mut names: Vec<&str> = cmd.get_subcommands().map(|s| s.get_name()).collect();
        let mut with_example: Vec<&str> = EXAMPLES.iter().map(|(n, _, _)| *n).collect();
        names.sort_unstable();
        with_example.sort_unstable();
        with_example.dedup();
        assert_eq!(names, with_example);
        let help = command().render_long_help().to_string();
        for (name, example, _) in EXAMPLES {
            let words: Vec<&str> = example
                .split_whitespace()
                .take_while(|w| *w != ">")
                .collect();
            assert_eq!(&words[..2], &["armctl", *name], "{example}");
            match command().try_get_matches_from(&words) {
                Ok(m) => {
                    Cli::from_arg_matches(&m).unwrap();
                }
                Err(e) => assert_eq!(
                    e.kind(),
                    clap::error::ErrorKind::DisplayHelp,
                    "{example}: {e}"
                ),
            }
            assert!(
                help.contains(&format!("  {example}  ")),
                "{example} not in:\n{help}"
            );
            if *name != "help" {
                let own = command()
                    .find_subcommand_mut(name)
                    .unwrap()
                    .render_long_help()
                    .to_string();
                assert!(own.contains(example), "{own}");
            }
        }
    }
}
