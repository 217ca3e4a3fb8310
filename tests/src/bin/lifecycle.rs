//! Test support for the client-lifecycle fault tests: clients that get killed at a chosen
//! point of their life.
//!
//! - `lifecycle-client hold PREFIX`: takes control, prints "holding", then idles (never
//!   streams) until killed.
//! - `lifecycle-client request-then-stop PREFIX`: sends a take-control request and stops
//!   itself (SIGSTOP) before reading the reply, so the test can kill it while its reply
//!   waits unread in shared memory.
//! - `lifecycle-client churn PREFIX PAUSE_MS`: connects, subscribes to the state, reads one
//!   sample, requests the status and drops everything, then pauses, over and over until its
//!   stdin closes; then prints "churn rounds=N failures=M". Every failure is also printed
//!   to stderr.

use armd_client::{check, command, take_control, Connection};
use armd_ipc_types::{service, text, Command, CommandCode, Reply, PROTOCOL_VERSION};
use iceoryx2::prelude::*;
use std::io::Read;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

const T: Duration = Duration::from_secs(5);

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (Some(what), Some(prefix)) = (args.first(), args.get(1)) else {
        eprintln!("usage: lifecycle-client hold|request-then-stop|churn PREFIX");
        std::process::exit(2);
    };
    match what.as_str() {
        "hold" => hold(prefix),
        "request-then-stop" => request_then_stop(prefix),
        "churn" => {
            let pause = args.get(2).and_then(|p| p.parse().ok()).unwrap_or(0);
            churn(prefix, Duration::from_millis(pause))
        }
        other => {
            eprintln!("lifecycle-client: unknown mode `{other}`");
            std::process::exit(2);
        }
    }
}

fn hold(prefix: &str) {
    let conn = Connection::connect(prefix, "lc-hold").expect("connect");
    let reply = conn.request(take_control(), T).expect("take-control");
    check(&reply).expect("control granted");
    println!("holding");
    loop {
        std::thread::sleep(Duration::from_secs(3600));
    }
}

/// The request goes out through iceoryx2 directly: `Connection::request` always reads the
/// reply, and the point here is a client that never does.
fn request_then_stop(prefix: &str) {
    let node = NodeBuilder::new()
        .name(&NodeName::new("lc-request").unwrap())
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .expect("node");
    let name = ServiceName::new(&service::name(prefix, service::COMMAND)).unwrap();
    let svc = node
        .service_builder(&name)
        .request_response::<Command, Reply>()
        .open()
        .expect("command service");
    let client = svc.client_builder().create().expect("client");
    let mut cmd = command(CommandCode::TakeControl);
    cmd.protocol_version = PROTOCOL_VERSION;
    cmd.pid = std::process::id();
    cmd.name = text("lc-request");
    let _pending = client.send_copy(cmd).expect("send");
    // SAFETY: stopping this very process; the test resumes or kills it.
    unsafe { libc::raise(libc::SIGSTOP) };
    // Only reached if the test sends SIGCONT instead of SIGKILL.
    std::thread::sleep(Duration::from_secs(3600));
}

fn churn(prefix: &str, pause: Duration) {
    // Below the daemon and the streaming client, as on a real controller: armd's control
    // thread runs SCHED_FIFO where permitted (the test harness starts it as shipped), its
    // other threads and the streamer at normal priority, and fifty churners at their
    // priority on two cores would only measure the scheduler. The churn itself (ports
    // coming and going, dead nodes to clean up) is what meets the daemon.
    // SAFETY: setpriority on this process only.
    unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, 10) };
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    std::thread::spawn(move || {
        let _ = std::io::stdin().read_to_end(&mut Vec::new());
        flag.store(true, Ordering::Relaxed);
    });
    let (mut rounds, mut failures) = (0u64, 0u64);
    while !stop.load(Ordering::Relaxed) {
        rounds += 1;
        if let Err(e) = churn_round(prefix) {
            failures += 1;
            eprintln!("lifecycle-client: churn round {rounds}: {e}");
        }
        std::thread::sleep(pause);
    }
    println!("churn rounds={rounds} failures={failures}");
}

fn churn_round(prefix: &str) -> Result<(), String> {
    let conn = Connection::connect(prefix, "lc-churn").map_err(|e| e.to_string())?;
    let sub = conn
        .state_subscriber_with_buffer(1)
        .map_err(|e| e.to_string())?;
    sub.next(T).ok_or("no state sample")?;
    let reply = conn
        .request(command(CommandCode::GetStatus), T)
        .map_err(|e| e.to_string())?;
    check(&reply).map_err(|e| e.to_string())?;
    Ok(())
}
