//! `armctl watch`: one line per tick with the newest state. Lines are a rate-reduced view,
//! so the sequence numbers between two lines are skipped on purpose, not lost. With the
//! serial plant a line ends with the link's counters from the newest diagnostics (`link rx
//! N`, then only the error counters that are not 0); on the simulated plant, which has no
//! link, they are all 0 and left out of the text. JSON lines always have `link`: null
//! until the first diagnostics sample (they come at `daemon.diagnostics_hz`), or without a
//! diagnostics port.

use super::live::{connect, timeout};
use super::timing::{link_compact, link_json};
use crate::cli::WatchArgs;
use anyhow::{bail, Context};
use armd_client::{mode_text, out};
use armd_ipc_types::{LinkCounters, LinkDetail, State};
use serde_json::json;
use signal_hook::consts::{SIGINT, SIGTERM};
use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Longest sleep between checks of the stop flag, so Ctrl-C ends a slow watch promptly.
const SLICE: Duration = Duration::from_millis(50);

pub fn run(args: &WatchArgs) -> anyhow::Result<()> {
    let stop = Arc::new(AtomicBool::new(false));
    // The first signal asks the loop to stop, so the ports are released and the daemon
    // sees this subscriber leave; a second one kills a watch that is stuck.
    for sig in [SIGINT, SIGTERM] {
        signal_hook::flag::register_conditional_shutdown(sig, 130, stop.clone())
            .and_then(|_| signal_hook::flag::register(sig, stop.clone()))
            .context("cannot install the signal handlers")?;
    }
    let conn = connect(&args.daemon)?;
    // Only the newest sample matters to a watcher: a buffer of one costs the daemon least.
    let states = conn.states(1)?;
    // The link's counters are extra: without a diagnostics port (the service allows fewer
    // subscribers than the state's) the lines go without them.
    let diagnostics = conn.diagnostics().ok();
    let mut link: Option<(LinkCounters, LinkDetail)> = None;
    let silence_limit = timeout(&args.daemon);
    let period = Duration::from_secs_f64(1.0 / args.rate);
    let mut out = out::stdout();
    let mut printed = 0u64;
    let mut last_seq = None;
    let mut next_tick = Instant::now();
    let mut silent_since = Instant::now();
    let mut warned = false;
    while !stop.load(Ordering::Relaxed) {
        match states.latest().or_else(|| states.next(SLICE)) {
            Some(s) if Some(s.seq) != last_seq => {
                last_seq = Some(s.seq);
                silent_since = Instant::now();
                warned = false;
                if let Some(d) = diagnostics.as_ref().and_then(|d| d.latest()) {
                    link = Some((d.link, d.link_detail));
                }
                let written = if args.json {
                    writeln!(out, "{}", json_line(&s, link.as_ref()))
                } else {
                    writeln!(out, "{}", text_line(&s, link.as_ref().map(|(l, _)| l)))
                };
                // `armctl watch | head` is a normal way to stop: main ends quietly, after
                // the ports are dropped.
                written.context("cannot write to stdout")?;
                printed += 1;
                if args.count.is_some_and(|n| printed >= n) {
                    return Ok(());
                }
            }
            _ => {
                if silent_since.elapsed() >= silence_limit {
                    if !states.has_publisher() {
                        bail!(
                            "armd on {} stopped publishing state (it has exited?)",
                            conn.place()
                        );
                    }
                    if !warned {
                        eprintln!(
                            "armctl: no state from armd for {} ms (stalled?)",
                            silence_limit.as_millis()
                        );
                        warned = true;
                    }
                }
                continue;
            }
        }
        next_tick += period;
        let now = Instant::now();
        if next_tick < now {
            // Behind (a stalled terminal): resume the rate from now instead of bursting.
            next_tick = now;
        }
        while !stop.load(Ordering::Relaxed) {
            let left = next_tick.saturating_duration_since(Instant::now());
            if left.is_zero() {
                break;
            }
            std::thread::sleep(left.min(SLICE));
        }
    }
    Ok(())
}

fn text_line(s: &State, link: Option<&LinkCounters>) -> String {
    let v = |a: [f64; 3], p: usize| format!("{:+.p$} {:+.p$} {:+.p$}", a[0], a[1], a[2]);
    let mut line = format!(
        "seq {:>10}  {:<9}  q {}  q_des {}  tau {}  tip {}  cycle {:>6.1}/{:>6.1} µs wall/CPU  buffer {:>4}/{}",
        s.seq,
        mode_text(s.mode),
        v(s.q, 4),
        v(s.q_des, 4),
        v(s.tau, 3),
        v(s.tip_in, 3),
        s.cycle_ns as f64 / 1e3,
        f64::from(s.cycle_cpu_ns) / 1e3,
        s.traj_buffered,
        s.traj_capacity
    );
    if let Some(l) = link.and_then(link_compact) {
        line.push_str("  ");
        line.push_str(&l);
    }
    line
}

/// `link` is null until the first diagnostics sample (or without a diagnostics port).
fn json_line(s: &State, link: Option<&(LinkCounters, LinkDetail)>) -> serde_json::Value {
    json!({
        "seq": s.seq,
        "t_ns": s.t_ns,
        "mode": mode_text(s.mode),
        "q": s.q,
        "q_des": s.q_des,
        "tau": s.tau,
        "tip_in": s.tip_in,
        "cycle_ns": s.cycle_ns,
        "cycle_cpu_ns": s.cycle_cpu_ns,
        "traj_buffered": s.traj_buffered,
        "traj_capacity": s.traj_capacity,
        "link": link.map(|(l, d)| link_json(l, d)),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_shows_the_cycle_times_and_the_buffer_fill() {
        let s = State {
            seq: 7,
            cycle_ns: 25_300,
            cycle_cpu_ns: 11_040,
            traj_buffered: 42,
            traj_capacity: 4096,
            ..State::default()
        };
        let line = text_line(&s, None);
        assert!(
            line.ends_with("cycle   25.3/  11.0 µs wall/CPU  buffer   42/4096"),
            "{line}"
        );
        // The simulated plant's link counters are all 0: no link in the text.
        assert_eq!(text_line(&s, Some(&LinkCounters::default())), line);
        let j = json_line(&s, None);
        assert_eq!(
            (j["cycle_cpu_ns"].as_u64(), j["traj_buffered"].as_u64()),
            (Some(11_040), Some(42))
        );
        assert!(j["link"].is_null());
        let serial = LinkCounters {
            sensor_frames: 1234,
            seq_gaps: 3,
            ..LinkCounters::default()
        };
        let line = text_line(&s, Some(&serial));
        assert!(
            line.ends_with("buffer   42/4096  link rx 1234 gaps 3"),
            "{line}"
        );
        let both = (serial, LinkDetail::default());
        assert_eq!(json_line(&s, Some(&both))["link"]["seq_gaps"], 3);
    }
}
