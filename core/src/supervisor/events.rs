//! A fixed-capacity queue of events raised during a cycle, published after it.

use armd_ipc_types::{EventKind, Mode};

/// One event waiting to be published.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PendingEvent {
    /// Loop time at which it was raised, ns.
    pub t_ns: u64,
    /// What happened.
    pub kind: EventKind,
    /// The mode after the event; a `Fault` event carries the mode the fault was raised in.
    pub mode: Mode,
    /// The latched fault bits after the event.
    pub faults: u32,
    /// Kind-specific detail: the fault bits raised, or the new control token's low bits.
    pub detail: u32,
}

const CAPACITY: usize = 16;

/// Ring buffer on the stack: pushing never allocates; when full, the oldest event is
/// dropped and counted, as a slow subscriber would lose it anyway.
#[derive(Debug, Clone, Copy)]
pub struct EventQueue {
    items: [Option<PendingEvent>; CAPACITY],
    head: usize,
    len: usize,
    /// Events dropped since start because the queue was full (more than 16 pending).
    pub dropped: u64,
}

impl Default for EventQueue {
    fn default() -> Self {
        Self {
            items: [None; CAPACITY],
            head: 0,
            len: 0,
            dropped: 0,
        }
    }
}

impl EventQueue {
    /// Real-time safe.
    pub fn push(&mut self, t_ns: u64, kind: EventKind, mode: Mode, faults: u32, detail: u32) {
        if self.len == CAPACITY {
            self.head = (self.head + 1) % CAPACITY;
            self.len -= 1;
            self.dropped += 1;
        }
        let at = (self.head + self.len) % CAPACITY;
        self.items[at] = Some(PendingEvent {
            t_ns,
            kind,
            mode,
            faults,
            detail,
        });
        self.len += 1;
    }

    /// Real-time safe: takes the oldest event.
    pub fn pop(&mut self) -> Option<PendingEvent> {
        if self.len == 0 {
            return None;
        }
        let e = self.items[self.head].take();
        self.head = (self.head + 1) % CAPACITY;
        self.len -= 1;
        e
    }

    /// Whether no event is waiting.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}
