//! The command service's server on a thread of its own (normal scheduling), handing each
//! request to the control loop through bounded queues and its reply back.
//!
//! Why: iceoryx2 connects a new client inside the server's `receive()`, which measured
//! 0.1–1 ms of CPU here (shared-memory setup, syscalls that a VM makes slow); in the
//! control cycle that delayed the cycle's torque and broke its CPU budget whenever a client
//! started (`tests/tests/faults_lifecycle.rs`). The cycle now only takes what is queued and
//! queues the reply (`std::sync::mpsc` bounded channels: no allocation, no waiting), as
//! ros2_control hands service calls to its real-time loop. Commands are still handled in
//! the cycle, in order, so an e-stop takes effect in the cycle that handles it; the relay
//! adds at most one poll interval ([`POLL`]) before that.

use super::{iox, ServiceError};
use armd_ipc_types::{Command, Reply};
use iceoryx2::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, SyncSender};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

/// How often the relay looks for requests while none is waiting.
pub const POLL: Duration = Duration::from_millis(1);
/// How long the relay waits for the loop's reply before it gives the request up (the
/// client's own timeout then tells its user): a daemon stalled this long answers nothing.
const REPLY_WAIT: Duration = Duration::from_secs(2);

/// A request numbered by the relay, so that a reply that comes after its request was
/// given up is never taken for the next one's.
type Numbered<T> = (u64, T);

/// The loop's side: the requests waiting and the way back for their replies.
pub struct CommandRelay {
    requests: Receiver<Numbered<Command>>,
    replies: SyncSender<Numbered<Reply>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl CommandRelay {
    /// Starts the relay's thread, which opens `name` (created by the daemon's node) as
    /// its server; returns once the server exists, or with the reason it could not. With a
    /// `priority` (1..=99) the thread runs SCHED_FIFO at it where permitted (a warning
    /// where not): an e-stop must not wait behind the machine's other programs.
    pub fn start(name: ServiceName, priority: Option<u8>) -> Result<Self, ServiceError> {
        let (req_tx, requests) = mpsc::sync_channel(4);
        let (replies, rep_rx) = mpsc::sync_channel(4);
        let (ready_tx, ready) = mpsc::sync_channel(1);
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let thread = std::thread::Builder::new()
            .name("armd-commands".into())
            .spawn(move || {
                if let Some(p) = priority {
                    if let Err(why) = armd_rt::setup::set_thread_fifo(p) {
                        tracing::warn!("command relay thread stays at normal priority: {why}");
                    }
                }
                relay(&name, &req_tx, &rep_rx, &flag, &ready_tx)
            })
            .map_err(iox("command relay thread"))?;
        match ready.recv() {
            Ok(Ok(())) => Ok(Self {
                requests,
                replies,
                stop,
                thread: Some(thread),
            }),
            Ok(Err(e)) => Err(e),
            Err(e) => Err(iox("command relay thread")(e)),
        }
    }

    /// Real-time: hands every queued request to `f` and queues its reply.
    pub fn handle(&self, mut f: impl FnMut(&Command) -> Reply) {
        while let Ok((n, cmd)) = self.requests.try_recv() {
            let reply = f(&cmd);
            // Room for 4: the relay waits for each reply before it takes the next request.
            let _ = self.replies.try_send((n, reply));
        }
    }
}

impl Drop for CommandRelay {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The relay thread: its own node and server; one request at a time, to the loop and back.
fn relay(
    name: &ServiceName,
    requests: &SyncSender<Numbered<Command>>,
    replies: &Receiver<Numbered<Reply>>,
    stop: &AtomicBool,
    ready: &SyncSender<Result<(), ServiceError>>,
) {
    let server = match open_server(name) {
        Ok(s) => {
            let _ = ready.send(Ok(()));
            s
        }
        Err(e) => {
            let _ = ready.send(Err(e));
            return;
        }
    };
    let (_node, server) = server;
    let mut number = 0u64;
    while !stop.load(Ordering::Acquire) {
        let Ok(Some(request)) = server.receive() else {
            std::thread::sleep(POLL);
            continue;
        };
        number += 1;
        if requests.send((number, *request.payload())).is_err() {
            return;
        }
        loop {
            match replies.recv_timeout(REPLY_WAIT) {
                Ok((n, reply)) if n == number => {
                    // A client that vanished before its reply is not the daemon's problem.
                    let _ = request.send_copy(reply);
                    break;
                }
                // The reply to a request given up earlier.
                Ok(_) => {}
                Err(RecvTimeoutError::Timeout) => break,
                Err(RecvTimeoutError::Disconnected) => return,
            }
            if stop.load(Ordering::Acquire) {
                return;
            }
        }
        // Replies of requests given up must not pile up in the queue.
        while replies.try_recv().is_ok() {}
    }
}

type CommandServer = iceoryx2::port::server::Server<ipc::Service, Command, (), Reply, ()>;

fn open_server(name: &ServiceName) -> Result<(Node<ipc::Service>, CommandServer), ServiceError> {
    let node = NodeBuilder::new()
        .name(&NodeName::new("armd-commands").map_err(iox("node name"))?)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(iox("command relay node"))?;
    let service = node
        .service_builder(name)
        .request_response::<Command, Reply>()
        .open()
        .map_err(iox("command"))?;
    let server = service
        .server_builder()
        .create()
        .map_err(iox("command server"))?;
    Ok((node, server))
}
