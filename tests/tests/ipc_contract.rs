//! ipc-types/README.md is what a client author reads instead of the Rust source; every fact
//! in it that a machine can check is checked here against the code or the running daemon:
//! the code tables against the enums, the payload tables against the types' sizes, the
//! service settings against what a live armd created, the order of a fault's events, and
//! the exit code docs/faults.md promises for a failed real-time setup.

use armd_client::{check, command, Connection};
use armd_ipc_types::{
    fault, service, Command, CommandCode, ControllerCode, Diagnostics, Event, EventKind, Limits,
    Mode, PointRejection, Reply, ReplyStatus, Setpoint, SetpointRejection, State, TrajectoryPoint,
};
use armd_tests::daemon::Armd;
use armd_tests::{bin, scratch_dir, stderr};
use iceoryx2::prelude::*;
use std::time::{Duration, Instant};

const T: Duration = Duration::from_secs(3);

fn readme() -> String {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../ipc-types/README.md");
    std::fs::read_to_string(path).expect("read ipc-types/README.md")
}

/// The text under the heading that starts with `heading`, up to the next heading.
fn section<'a>(text: &'a str, heading: &str) -> &'a str {
    let start = text
        .find(&format!("\n{heading}"))
        .unwrap_or_else(|| panic!("README has no heading `{heading}`"));
    let body = &text[start + 1..];
    let body = &body[body.find('\n').unwrap() + 1..];
    let end = body.find("\n#").unwrap_or(body.len());
    &body[..end]
}

/// The cells of each table row whose first cell is a number.
fn rows(section: &str) -> Vec<Vec<String>> {
    section
        .lines()
        .filter(|l| l.starts_with('|'))
        .map(|l| {
            l.trim_matches('|')
                .split(" | ")
                .map(|c| c.trim().to_string())
                .collect::<Vec<_>>()
        })
        .filter(|cells| cells[0].parse::<u64>().is_ok())
        .collect()
}

fn unquote(cell: &str) -> &str {
    cell.trim_matches('`')
}

/// A code table as (code, name) pairs, in the README's order.
fn code_table(text: &str, heading: &str) -> Vec<(u32, String)> {
    rows(section(text, heading))
        .iter()
        .map(|r| (r[0].parse().unwrap(), unquote(&r[1]).to_string()))
        .collect()
}

#[test]
fn every_code_table_lists_exactly_the_codes_and_names_of_the_code() {
    let text = readme();
    macro_rules! same {
        ($heading:literal, $ty:ty) => {
            let code: Vec<(u32, String)> = <$ty>::ALL
                .iter()
                .map(|c| (c.code(), c.text().to_string()))
                .collect();
            assert_eq!(code_table(&text, $heading), code, "README {}", $heading);
            // Beside the printed name, the Rust name the prose uses.
            let rust: Vec<String> = <$ty>::ALL.iter().map(|c| format!("{c:?}")).collect();
            let listed: Vec<String> = rows(section(&text, $heading))
                .iter()
                .map(|r| unquote(&r[2]).to_string())
                .collect();
            assert_eq!(listed, rust, "README {}: Rust names", $heading);
        };
    }
    same!("### Mode", Mode);
    same!("### ControllerCode", ControllerCode);
    same!("### CommandCode", CommandCode);
    same!("### ReplyStatus", ReplyStatus);
    same!("### SetpointRejection", SetpointRejection);
    same!("### PointRejection", PointRejection);
    same!("### EventKind", EventKind);
    let bits: Vec<(u32, String)> = rows(section(&text, "### Fault bits"))
        .iter()
        .map(|r| {
            let value = u32::from_str_radix(r[1].trim_start_matches("0x"), 16).unwrap();
            (value, unquote(&r[2]).to_string())
        })
        .collect();
    let code = [
        (fault::LINK, "LINK"),
        (fault::JOINT_LIMIT, "JOINT_LIMIT"),
        (fault::OVER_SPEED, "OVER_SPEED"),
        (fault::ESTOP, "ESTOP"),
        (fault::DEVICE, "DEVICE"),
        (fault::SENSOR, "SENSOR"),
    ]
    .map(|(v, n)| (v, n.to_string()));
    assert_eq!(bits, code, "README fault bits");
    // The holder-only commands the README marks are the ones the daemon guards.
    let marked: Vec<u32> = rows(section(&text, "### CommandCode"))
        .iter()
        .filter(|r| r.last().unwrap().contains("Holder only."))
        .map(|r| r[0].parse().unwrap())
        .collect();
    assert_eq!(
        marked,
        [1, 2, 4, 5, 6, 7, 8, 9, 13, 14],
        "holder-only commands"
    );
}

#[test]
fn every_payload_table_covers_its_type_byte_for_byte() {
    let text = readme();
    let payloads = [
        ("### `armd::State`", size_of::<State>()),
        ("### `armd::Setpoint`", size_of::<Setpoint>()),
        ("### `armd::TrajectoryPoint`", size_of::<TrajectoryPoint>()),
        ("### `armd::Command`", size_of::<Command>()),
        ("### `armd::Reply`", size_of::<Reply>()),
        ("### `armd::Event`", size_of::<Event>()),
        ("### `armd::Diagnostics`", size_of::<Diagnostics>()),
        ("### `armd::Limits`", size_of::<Limits>()),
    ];
    for (heading, size) in payloads {
        let body = section(&text, heading);
        assert!(
            body.contains(&format!("Size {size} bytes")),
            "{heading}: the README must say `Size {size} bytes`"
        );
        let mut next = 0;
        for r in rows(body) {
            let (offset, len): (usize, usize) = (r[0].parse().unwrap(), r[1].parse().unwrap());
            assert_eq!(
                offset, next,
                "{heading}: the row at offset {offset} leaves a gap"
            );
            next = offset + len;
        }
        assert_eq!(
            next, size,
            "{heading}: the rows end at {next}, the type at {size}"
        );
    }
}

/// The first integer in a table cell ("256 samples (…)" → 256).
fn number(cell: &str) -> usize {
    let digits: String = cell
        .chars()
        .skip_while(|c| !c.is_ascii_digit())
        .take_while(char::is_ascii_digit)
        .collect();
    digits
        .parse()
        .unwrap_or_else(|_| panic!("no number in `{cell}`"))
}

/// The settings table's row for a service, as the numbers in its cells.
fn settings_row(text: &str, svc: &str) -> Vec<String> {
    text.lines()
        .filter(|l| l.starts_with(&format!("| `{svc}`")))
        .map(|l| {
            l.trim_matches('|')
                .split(" | ")
                .map(|c| c.trim().to_string())
                .collect::<Vec<_>>()
        })
        // The settings table's row, not the service list's: its second cell is a number.
        .find(|cells| cells.len() > 1 && cells[1].parse::<usize>().is_ok())
        .unwrap_or_else(|| panic!("no settings row for `{svc}`"))
}

fn node() -> Node<ipc::Service> {
    NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .expect("node")
}

fn name(prefix: &str, suffix: &str) -> ServiceName {
    ServiceName::new(&service::name(prefix, suffix)).unwrap()
}

/// (max publishers, max subscribers, subscriber max buffer, history, max nodes, safe overflow)
fn pubsub<T: std::fmt::Debug + ZeroCopySend>(
    node: &Node<ipc::Service>,
    prefix: &str,
    suffix: &str,
) -> Vec<usize> {
    let svc = node
        .service_builder(&name(prefix, suffix))
        .publish_subscribe::<T>()
        .open()
        .unwrap_or_else(|e| panic!("open {suffix}: {e:?}"));
    let c = svc.static_config();
    vec![
        c.max_publishers(),
        c.max_subscribers(),
        c.subscriber_max_buffer_size(),
        c.history_size(),
        c.max_nodes(),
        usize::from(c.has_safe_overflow()),
    ]
}

#[test]
fn the_service_settings_table_is_what_the_daemon_creates() {
    let armd = Armd::start("ipc_settings", &[]);
    let text = readme();
    let settings = section(&text, "## Services");
    let node = node();
    let p = &armd.prefix;
    let live = [
        ("state", pubsub::<State>(&node, p, service::STATE)),
        ("setpoint", pubsub::<Setpoint>(&node, p, service::SETPOINT)),
        (
            "trajectory",
            pubsub::<TrajectoryPoint>(&node, p, service::TRAJECTORY),
        ),
        ("events", pubsub::<Event>(&node, p, service::EVENTS)),
        (
            "diagnostics",
            pubsub::<Diagnostics>(&node, p, service::DIAGNOSTICS),
        ),
        ("limits", pubsub::<Limits>(&node, p, service::LIMITS)),
    ];
    for (svc, got) in live {
        let row = settings_row(settings, svc);
        let mut doc: Vec<usize> = row[1..6].iter().map(|c| number(c)).collect();
        doc.push(usize::from(row[6] == "safe overflow"));
        assert_eq!(got, doc, "`{svc}`: live settings vs the README's row");
    }
    let rr = node
        .service_builder(&name(p, service::COMMAND))
        .request_response::<Command, Reply>()
        .open()
        .expect("open command");
    let c = rr.static_config();
    let command_row = format!(
        "max servers {}, max clients {}, max active requests per client {}, max response \
         buffer size {}, max nodes {}",
        c.max_servers(),
        c.max_clients(),
        c.max_active_requests_per_client(),
        c.max_response_buffer_size(),
        c.max_nodes()
    );
    assert!(
        settings.contains(&command_row),
        "README lacks `{command_row}`"
    );
    let ev = node
        .service_builder(&name(p, service::EVENTS))
        .event()
        .open()
        .expect("open the events event service");
    let c = ev.static_config();
    let event_row = format!(
        "max listeners {}, max notifiers {}, max nodes {}",
        c.max_listeners(),
        c.max_notifiers(),
        c.max_nodes()
    );
    assert!(settings.contains(&event_row), "README lacks `{event_row}`");
}

/// Events after `seq`, until `n` have come.
fn events_after(events: &armd_client::EventSubscriber, n: usize) -> Vec<Event> {
    let deadline = Instant::now() + T;
    let mut got = Vec::new();
    while got.len() < n && Instant::now() < deadline {
        got.extend(events.wait(Duration::from_millis(100)));
    }
    got
}

#[test]
fn a_fault_event_carries_the_mode_it_was_raised_in_and_mode_changed_follows() {
    let armd = Armd::start("ipc_event_order", &[]);
    let conn = Connection::connect(&armd.prefix, "t-order").unwrap();
    let events = conn.event_subscriber().unwrap();
    check(&conn.request(command(CommandCode::Enable), T).unwrap()).unwrap();
    let enabled = events_after(&events, 1);
    assert_eq!(enabled[0].mode, Mode::Hold.code(), "{enabled:?}");
    check(&conn.request(command(CommandCode::EStop), T).unwrap()).unwrap();
    let got = events_after(&events, 2);
    let seen: Vec<(u32, u32, u32)> = got.iter().map(|e| (e.kind, e.mode, e.detail)).collect();
    assert_eq!(
        seen[..2],
        [
            (EventKind::Fault.code(), Mode::Hold.code(), fault::ESTOP),
            (EventKind::ModeChanged.code(), Mode::EStopped.code(), 0),
        ],
        "README: a fault event carries the mode it was raised in, then mode changed"
    );
    assert_eq!(got[1].seq, got[0].seq + 1);
}

#[test]
fn a_real_time_setup_that_is_required_and_fails_exits_2_naming_it() {
    let dir = scratch_dir("ipc_rt_required");
    let cfg = dir.join("armd.toml");
    // CPU 4095 exists on no machine this runs on.
    std::fs::write(&cfg, "[rt]\nrequired = true\ncpu = 4095\npriority = 0\nlock_memory = false\ncpu_dma_latency_us = -1\n").unwrap();
    let prefix = format!("t_rt_required_{}/", std::process::id());
    let out = std::process::Command::new(bin("armd"))
        .args(["--config", cfg.to_str().unwrap(), "--prefix", &prefix])
        .output()
        .expect("run armd");
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("rt.required"), "{err}");
    assert!(err.contains("4095"), "the failure names the CPU: {err}");
}
