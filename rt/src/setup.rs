//! Real-time setup of the calling thread: memory locking, CPU pinning, `SCHED_FIFO`, and a
//! pre-faulted stack.
//!
//! Call [`apply`] once, on the thread that will run the control loop, before its first cycle.
//! None of this module is real-time safe (it allocates, reads `/proc` and makes system calls
//! that can block); it is setup code. What it buys is that the loop itself then runs without
//! page faults, without migrating between CPUs and ahead of every `SCHED_OTHER` task.
//!
//! # Policy: warn or refuse
//!
//! A laptop or a CI container usually may not use `SCHED_FIFO` or lock memory. With
//! [`RtSettings::required`] `false`, an item that cannot be had is recorded in the
//! [`RtReport`] (why not, and how to get it) and the daemon carries on; the caller logs
//! [`RtReport::warnings`] once. With `required` `true` (a production arm), the first item
//! that fails stops setup with an [`RtError`] naming it, and the daemon should refuse to
//! start rather than run a controller with unbounded jitter.
//!
//! The items are applied in this order, least side effect first, so that a refusal never
//! leaves the thread at real-time priority: CPU pinning, memory locking, `SCHED_FIFO`, then
//! stack pre-faulting. When `apply` returns an error, the items before the failing one stay
//! applied; the caller is expected to exit.

use std::fmt;
use std::ops::RangeInclusive;

use nix::errno::Errno;
use thread_priority::{
    RealtimeThreadSchedulePolicy, ThreadPriority, ThreadPriorityValue, ThreadSchedulePolicy,
};

/// Highest `SCHED_FIFO` priority Linux accepts.
pub const MAX_FIFO_PRIORITY: u8 = 99;

/// Bytes of stack [`prefault_stack`] touches (when the thread's stack has room for them).
pub const PREFAULT_STACK_BYTES: usize = 256 * 1024;

/// Linux capability number of `CAP_IPC_LOCK` (bit index in `CapEff`).
const CAP_IPC_LOCK: u32 = 14;

/// What real-time treatment the calling thread should get.
///
/// The default asks for nothing: `SCHED_OTHER`, no pinning, no locking, not required.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RtSettings {
    /// `0`: stay `SCHED_OTHER`. `1..=99`: `SCHED_FIFO` at this priority. Above 99 is an
    /// [`RtError::InvalidPriority`]. Stay below the kernel's own threads (≤ 90 or so) on a
    /// machine that also runs other real-time work.
    pub priority: u8,
    /// Pin the calling thread to this CPU (`None`: let the scheduler choose).
    pub cpu: Option<usize>,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)`: the whole process, every thread, now and later.
    pub lock_memory: bool,
    /// Fail instead of warning when a requested item cannot be applied.
    pub required: bool,
}

/// What [`apply`] achieved, item by item; `Err` says why an item was not applied, and its
/// message is a sentence that also says how to get it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RtReport {
    /// `Ok(p)`: the thread runs `SCHED_FIFO` at priority `p`; `Ok(0)`: `SCHED_OTHER` was
    /// asked for and the policy was left alone.
    pub fifo: Result<u8, RtItemError>,
    /// `Ok(Some(cpu))`: pinned to `cpu`; `Ok(None)`: no pinning was asked for.
    pub pinned: Result<Option<usize>, RtItemError>,
    /// `Ok(true)`: all memory is locked; `Ok(false)`: no locking was asked for.
    pub locked: Result<bool, RtItemError>,
}

impl RtReport {
    /// One human sentence per item that was requested but not achieved, with its
    /// consequence; empty when everything asked for was applied.
    pub fn warnings(&self) -> Vec<String> {
        let mut out = Vec::new();
        if let Err(why) = &self.locked {
            out.push(format!(
                "{why}; memory stays unlocked, so page faults may stall the control loop"
            ));
        }
        if let Err(why) = &self.pinned {
            out.push(format!(
                "{why}; the control thread is not pinned and may migrate between CPUs"
            ));
        }
        if let Err(why) = &self.fifo {
            out.push(format!(
                "{why}; the control thread runs SCHED_OTHER, so expect millisecond jitter under load"
            ));
        }
        out
    }

    /// `true` when every requested item was applied.
    pub fn is_complete(&self) -> bool {
        self.fifo.is_ok() && self.pinned.is_ok() && self.locked.is_ok()
    }
}

/// One item of the real-time setup, to say which one failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RtItem {
    /// `mlockall`.
    MemoryLock,
    /// CPU affinity.
    CpuPin,
    /// `SCHED_FIFO` priority.
    Fifo,
}

impl fmt::Display for RtItem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            RtItem::MemoryLock => "memory locking",
            RtItem::CpuPin => "CPU pinning",
            RtItem::Fifo => "SCHED_FIFO",
        })
    }
}

/// Why one requested item was not applied. Each message is one sentence that names the item,
/// gives the system's reason (with the errno's symbolic name, which is what people search
/// for) and, where there is one, the fix.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RtItemError {
    /// This thread's CPU affinity could not be read, so `cpu` could not be checked.
    #[error(
        "pinning to CPU {cpu} failed: cannot read this thread's CPU affinity: {}",
        describe(*.errno)
    )]
    AffinityUnreadable {
        /// The CPU asked for.
        cpu: usize,
        /// Why the affinity could not be read.
        errno: Errno,
    },
    /// `cpu` is not among the CPUs this process may run on (`allowed`), of the `online`
    /// ones (`None`: not known).
    #[error(
        "CPU {cpu} is not available for pinning: this process may run on {}{} CPU(s) ({})",
        .allowed.len(),
        of_online(*.online),
        cpu_list(.allowed)
    )]
    CpuUnavailable {
        /// The CPU asked for.
        cpu: usize,
        /// The CPUs this process may run on.
        allowed: Vec<usize>,
        /// How many CPUs are online, if known.
        online: Option<usize>,
    },
    /// Setting the affinity to `cpu` failed.
    #[error("pinning to CPU {cpu} failed: {}", describe(*.errno))]
    PinFailed {
        /// The CPU asked for.
        cpu: usize,
        /// Why the kernel refused.
        errno: Errno,
    },
    /// `mlockall` was not attempted: without `CAP_IPC_LOCK`, `MCL_FUTURE` under a finite
    /// `RLIMIT_MEMLOCK` of `limit` bytes would make later allocations fail.
    #[error(
        "memory locking skipped: CAP_IPC_LOCK is missing and RLIMIT_MEMLOCK is {}, so \
         locking future allocations (MCL_FUTURE) would make later allocations fail; set \
         LimitMEMLOCK=infinity or grant CAP_IPC_LOCK",
        format_limit(Some(*.limit))
    )]
    MemlockWouldFail {
        /// `RLIMIT_MEMLOCK`, bytes.
        limit: u64,
    },
    /// `mlockall` failed with `errno`, under an `RLIMIT_MEMLOCK` of `limit` bytes (`None`:
    /// unlimited or unreadable).
    #[error(
        "mlockall(MCL_CURRENT|MCL_FUTURE) failed: {}; {}",
        describe(*.errno),
        mlock_hint(*.errno, *.limit)
    )]
    MlockFailed {
        /// Why `mlockall` failed.
        errno: Errno,
        /// `RLIMIT_MEMLOCK`, bytes (`None`: unlimited or unreadable).
        limit: Option<u64>,
    },
    /// The thread-priority crate does not take `priority` as a priority value.
    #[error("SCHED_FIFO priority {priority} refused by the thread-priority crate: {reason}")]
    PriorityRejected {
        /// The priority asked for.
        priority: u8,
        /// The crate's reason.
        reason: String,
    },
    /// The kernel refused `SCHED_FIFO` at `priority` with `errno`; `root`: the process ran
    /// as root (so a missing capability or real-time budget is the cause of an `EPERM`).
    #[error(
        "SCHED_FIFO priority {priority} refused: {}{}",
        describe(*.errno),
        fifo_hint(*.priority, *.errno, *.root)
    )]
    FifoRefused {
        /// The priority asked for.
        priority: u8,
        /// Why the kernel refused.
        errno: Errno,
        /// Whether the process ran as root.
        root: bool,
    },
    /// `priority` is outside the range this system allows for `SCHED_FIFO`.
    #[error(
        "SCHED_FIFO priority {priority} refused: this system allows {}..={}",
        .allowed.start(),
        .allowed.end()
    )]
    FifoOutOfRange {
        /// The priority asked for.
        priority: u8,
        /// The priorities this system allows.
        allowed: RangeInclusive<i32>,
    },
    /// Any other failure of the thread-priority crate, kept as the source.
    #[error("SCHED_FIFO priority {priority} refused: {source}")]
    FifoOther {
        /// The priority asked for.
        priority: u8,
        /// The crate's error.
        #[source]
        source: thread_priority::Error,
    },
}

/// Why [`apply`] refused to carry on.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RtError {
    /// The settings themselves are wrong; this never depends on privileges.
    #[error("SCHED_FIFO priority {0} is out of range: use 1..=99, or 0 to stay SCHED_OTHER")]
    InvalidPriority(u8),
    /// A requested item failed and [`RtSettings::required`] is set. `reason` is what the
    /// report would hold (its message names the item and how to fix it).
    #[error("real-time setup is required but {item} failed: {reason}")]
    Required {
        /// Which item failed.
        item: RtItem,
        /// Why, and what to do about it.
        reason: RtItemError,
    },
}

/// Applies `settings` to the calling thread (and, for memory locking, the process) and
/// reports what was achieved. See the module documentation for the warn/refuse policy and
/// the order of the items. Also calls [`prefault_stack`].
///
/// Not real-time safe: setup only.
pub fn apply(settings: &RtSettings) -> Result<RtReport, RtError> {
    if settings.priority > MAX_FIFO_PRIORITY {
        return Err(RtError::InvalidPriority(settings.priority));
    }
    let required = settings.required;

    let pinned = match settings.cpu {
        None => Ok(None),
        Some(cpu) => settle(required, RtItem::CpuPin, pin_to(cpu).map(Some))?,
    };
    let locked = if settings.lock_memory {
        settle(required, RtItem::MemoryLock, lock_memory().map(|()| true))?
    } else {
        Ok(false)
    };
    let fifo = if settings.priority == 0 {
        Ok(0)
    } else {
        settle(
            required,
            RtItem::Fifo,
            set_fifo(settings.priority).map(|()| settings.priority),
        )?
    };

    // After mlockall, so that the pages touched here stay resident (MCL_FUTURE locks them as
    // they fault in); without locking it still saves the first cycles those faults.
    prefault_stack();

    Ok(RtReport {
        fifo,
        pinned,
        locked,
    })
}

/// Turns an item's failure into an error when setup is required; otherwise passes it on to
/// be recorded in the report.
fn settle<T>(
    required: bool,
    item: RtItem,
    result: Result<T, RtItemError>,
) -> Result<Result<T, RtItemError>, RtError> {
    match result {
        Err(reason) if required => Err(RtError::Required { item, reason }),
        other => Ok(other),
    }
}

/// Pins the calling thread to `cpu`, after checking that this process may run there at all
/// (`core_affinity` would otherwise index past its CPU set, or fail without a reason).
fn pin_to(cpu: usize) -> Result<usize, RtItemError> {
    let allowed: Vec<usize> = core_affinity::get_core_ids()
        .ok_or_else(|| RtItemError::AffinityUnreadable {
            cpu,
            errno: Errno::last(),
        })?
        .into_iter()
        .map(|c| c.id)
        .collect();
    if !allowed.contains(&cpu) {
        return Err(RtItemError::CpuUnavailable {
            cpu,
            allowed,
            online: online_cpus(),
        });
    }
    if core_affinity::set_for_current(core_affinity::CoreId { id: cpu }) {
        Ok(cpu)
    } else {
        Err(RtItemError::PinFailed {
            cpu,
            errno: Errno::last(),
        })
    }
}

/// " of the machine's 4 online", or nothing when that count is not known.
fn of_online(online: Option<usize>) -> String {
    match online {
        Some(n) => format!(" of the machine's {n} online"),
        None => String::new(),
    }
}

/// "0, 1, 3".
fn cpu_list(cpus: &[usize]) -> String {
    cpus.iter()
        .map(|c| c.to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

fn online_cpus() -> Option<usize> {
    // SAFETY: sysconf has no memory-safety preconditions.
    let n = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) };
    usize::try_from(n).ok().filter(|&n| n > 0)
}

/// `mlockall(MCL_CURRENT | MCL_FUTURE)`, unless it would make later allocations fail.
fn lock_memory() -> Result<(), RtItemError> {
    memlock_precheck(has_cap_ipc_lock(), memlock_limit())?;
    // SAFETY: mlockall has no memory-safety preconditions.
    let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
    if rc == 0 {
        return Ok(());
    }
    Err(RtItemError::MlockFailed {
        errno: Errno::last(),
        limit: memlock_limit(),
    })
}

/// What to do about an `mlockall` that failed with `errno` under `limit`.
fn mlock_hint(errno: Errno, limit: Option<u64>) -> String {
    match errno {
        Errno::ENOMEM => format!(
            "RLIMIT_MEMLOCK ({}) is smaller than the memory already mapped; set \
             LimitMEMLOCK=infinity or grant CAP_IPC_LOCK",
            format_limit(limit)
        ),
        Errno::EPERM => "grant CAP_IPC_LOCK or run under the systemd unit".to_owned(),
        _ => "see mlockall(2)".to_owned(),
    }
}

/// Decides whether `mlockall` may be attempted at all.
///
/// Without `CAP_IPC_LOCK` the kernel caps locked memory at `RLIMIT_MEMLOCK` (8 MiB for
/// ordinary users here). `MCL_CURRENT` may well fit, but `MCL_FUTURE` then makes every later
/// `mmap`/`brk` past the limit fail, so the daemon would die of an allocation failure (or
/// iceoryx2 would fail to map a segment) long after setup "succeeded". So lock only when the
/// capability is there or the limit is unlimited; `None` means "could not tell", in which
/// case the kernel is left to decide.
fn memlock_precheck(cap_ipc_lock: Option<bool>, limit: Option<u64>) -> Result<(), RtItemError> {
    match (cap_ipc_lock, limit) {
        (Some(false), Some(limit)) => Err(RtItemError::MemlockWouldFail { limit }),
        _ => Ok(()),
    }
}

/// The soft `RLIMIT_MEMLOCK` in bytes, `None` when unlimited or unreadable.
fn memlock_limit() -> Option<u64> {
    let mut rl = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: `rl` is a valid, writable rlimit.
    let rc = unsafe { libc::getrlimit(libc::RLIMIT_MEMLOCK, &mut rl) };
    if rc != 0 || rl.rlim_cur == libc::RLIM_INFINITY {
        None
    } else {
        Some(rl.rlim_cur)
    }
}

fn format_limit(limit: Option<u64>) -> String {
    match limit {
        None => "unlimited".to_owned(),
        Some(b) if b >= 1 << 20 && b % (1 << 20) == 0 => format!("{} MiB", b >> 20),
        Some(b) if b >= 1 << 10 && b % (1 << 10) == 0 => format!("{} KiB", b >> 10),
        Some(b) => format!("{b} bytes"),
    }
}

/// Whether `CAP_IPC_LOCK` is in this thread's effective set, from `/proc/thread-self/status`
/// (`None` if that cannot be read).
fn has_cap_ipc_lock() -> Option<bool> {
    let status = std::fs::read_to_string("/proc/thread-self/status")
        .or_else(|_| std::fs::read_to_string("/proc/self/status"))
        .ok()?;
    cap_eff_has(&status, CAP_IPC_LOCK)
}

fn cap_eff_has(status: &str, cap: u32) -> Option<bool> {
    let line = status.lines().find_map(|l| l.strip_prefix("CapEff:"))?;
    let bits = u64::from_str_radix(line.trim(), 16).ok()?;
    Some(bits & (1u64 << cap) != 0)
}

/// `SCHED_FIFO` at `priority` (1..=99) for the calling thread, for a helper thread of the
/// loop's (the command relay); the reason, with its fix, when not permitted.
pub fn set_thread_fifo(priority: u8) -> Result<(), RtItemError> {
    set_fifo(priority)
}

/// `SCHED_FIFO` at `priority` (1..=99) for the calling thread.
fn set_fifo(priority: u8) -> Result<(), RtItemError> {
    let value =
        ThreadPriorityValue::try_from(priority).map_err(|e| RtItemError::PriorityRejected {
            priority,
            reason: e.to_string(),
        })?;
    thread_priority::set_thread_priority_and_policy(
        thread_priority::thread_native_id(),
        ThreadPriority::Crossplatform(value),
        ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
    )
    .map_err(|e| fifo_failure_reason(priority, &e, is_root()))
}

fn is_root() -> bool {
    // SAFETY: geteuid has no preconditions and cannot fail.
    unsafe { libc::geteuid() == 0 }
}

fn fifo_failure_reason(priority: u8, err: &thread_priority::Error, root: bool) -> RtItemError {
    match err {
        thread_priority::Error::OS(errno) => RtItemError::FifoRefused {
            priority,
            errno: Errno::from_i32(*errno),
            root,
        },
        thread_priority::Error::PriorityNotInRange(range) => RtItemError::FifoOutOfRange {
            priority,
            allowed: range.clone(),
        },
        other => RtItemError::FifoOther {
            priority,
            source: other.clone(),
        },
    }
}

/// What to add to a refused `SCHED_FIFO`: for `EPERM`, the likely cause and the fix.
fn fifo_hint(priority: u8, errno: Errno, root: bool) -> String {
    match errno {
        Errno::EPERM if root => " even as root; CAP_SYS_NICE is dropped or this cgroup has no \
                                 real-time budget (cpu.rt_runtime_us = 0), as in many containers"
            .to_owned(),
        Errno::EPERM => format!(
            "; grant CAP_SYS_NICE (or LimitRTPRIO={priority}) or run under the systemd unit"
        ),
        _ => String::new(),
    }
}

/// "Operation not permitted (EPERM)": the system's message (the C library's, as `strerror`
/// words it) and the symbolic name (nix's), which is what people search for.
fn describe(errno: Errno) -> String {
    if errno == Errno::UnknownErrno {
        // nix names every errno Linux defines; this is a number it does not know (or 0).
        return "an unknown error (no errno name)".to_owned();
    }
    let msg = std::io::Error::from(errno).to_string();
    // std formats it as "Operation not permitted (os error 1)"; keep the text only.
    let text = msg.split(" (os error").next().unwrap_or(&msg);
    format!("{text} ({errno:?})")
}

/// Size of the pieces [`prefault_stack`] touches, one stack frame each.
const PREFAULT_CHUNK: usize = 16 * 1024;
/// Stack left untouched below the pre-faulted region, for whatever the caller calls later
/// and for the frames of the pre-faulting itself.
const PREFAULT_MARGIN: usize = 64 * 1024;

/// Touches up to [`PREFAULT_STACK_BYTES`] of the calling thread's stack below the current
/// frame, so that the loop's deeper calls find their stack pages already mapped (and, after
/// `mlockall`, locked) instead of page-faulting in the middle of a cycle. Returns the number
/// of bytes touched.
///
/// It never goes deeper than the thread's stack allows: on a thread with a small stack it
/// touches less (leaving a 64 KiB margin), rather than overflowing. Not real-time safe (it
/// is meant for setup; [`apply`] calls it), although it neither allocates nor locks.
pub fn prefault_stack() -> usize {
    let budget = match stack_headroom() {
        Some(room) => room
            .saturating_sub(PREFAULT_MARGIN)
            .min(PREFAULT_STACK_BYTES),
        None => PREFAULT_STACK_BYTES,
    };
    let chunks = budget / PREFAULT_CHUNK;
    if chunks == 0 {
        0
    } else {
        touch_stack_chunks(chunks)
    }
}

/// Each level holds one zeroed chunk on its own frame and recurses. `black_box` makes the
/// compiler materialise the zeroes in memory (so every page is written) and keeps the
/// recursion from becoming a loop that reuses one frame.
#[inline(never)]
fn touch_stack_chunks(remaining: usize) -> usize {
    let mut chunk = [0u8; PREFAULT_CHUNK];
    std::hint::black_box(&mut chunk);
    let deeper = if remaining > 1 {
        touch_stack_chunks(remaining - 1)
    } else {
        0
    };
    std::hint::black_box(&mut chunk);
    PREFAULT_CHUNK + deeper
}

/// Bytes between the current stack position and the lowest usable address of this thread's
/// stack (guard page excluded), or `None` if the stack's bounds cannot be read.
fn stack_headroom() -> Option<usize> {
    let mut attr = std::mem::MaybeUninit::<libc::pthread_attr_t>::uninit();
    // SAFETY: `attr` is valid storage for a pthread_attr_t; on success pthread_getattr_np
    // initialises it, and it is destroyed exactly once below.
    let (low, size) = unsafe {
        if libc::pthread_getattr_np(libc::pthread_self(), attr.as_mut_ptr()) != 0 {
            return None;
        }
        let mut addr: *mut libc::c_void = std::ptr::null_mut();
        let mut size: libc::size_t = 0;
        let rc = libc::pthread_attr_getstack(attr.as_ptr(), &mut addr, &mut size);
        libc::pthread_attr_destroy(attr.as_mut_ptr());
        if rc != 0 || addr.is_null() {
            return None;
        }
        (addr as usize, size)
    };
    let marker = 0u8;
    let here = std::hint::black_box(&marker) as *const u8 as usize;
    if here < low || here > low + size {
        return None;
    }
    Some(here - low)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs `f` on a fresh thread so that priority and affinity changes die with it.
    fn on_thread<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
        std::thread::spawn(f).join().expect("thread panicked")
    }

    #[test]
    fn nothing_requested_changes_nothing() {
        let report = on_thread(|| apply(&RtSettings::default())).unwrap();
        assert_eq!(report.fifo, Ok(0));
        assert_eq!(report.pinned, Ok(None));
        assert_eq!(report.locked, Ok(false));
        assert!(report.warnings().is_empty());
        assert!(report.is_complete());
    }

    #[test]
    fn priority_above_99_is_invalid_even_when_optional() {
        for required in [false, true] {
            let settings = RtSettings {
                priority: 100,
                required,
                ..RtSettings::default()
            };
            assert_eq!(apply(&settings), Err(RtError::InvalidPriority(100)));
        }
        assert!(RtError::InvalidPriority(100).to_string().contains("1..=99"));
    }

    #[test]
    fn missing_cpu_is_a_warning_when_optional() {
        // Far beyond CPU_SETSIZE too: must be rejected before it reaches core_affinity.
        let report = on_thread(|| {
            apply(&RtSettings {
                cpu: Some(100_000),
                ..RtSettings::default()
            })
        })
        .unwrap();
        let why = report.pinned.clone().unwrap_err().to_string();
        assert!(why.contains("CPU 100000"), "{why}");
        assert!(why.contains("may run on"), "{why}");
        let warnings = report.warnings();
        assert_eq!(warnings.len(), 1);
        assert!(warnings[0].contains("CPU 100000"));
        assert!(!report.is_complete());
    }

    #[test]
    fn missing_cpu_is_an_error_when_required() {
        let err = on_thread(|| {
            apply(&RtSettings {
                cpu: Some(100_000),
                required: true,
                ..RtSettings::default()
            })
        })
        .unwrap_err();
        match &err {
            RtError::Required { item, reason } => {
                assert_eq!(*item, RtItem::CpuPin);
                assert!(matches!(
                    reason,
                    RtItemError::CpuUnavailable { cpu: 100_000, .. }
                ));
                assert!(reason.to_string().contains("CPU 100000"));
            }
            other => panic!("unexpected {other:?}"),
        }
        assert!(err.to_string().contains("CPU pinning failed"));
    }

    #[test]
    fn cpu_message_names_cpu_and_count() {
        let msg = RtItemError::CpuUnavailable {
            cpu: 5,
            allowed: vec![0, 1],
            online: Some(2),
        }
        .to_string();
        assert_eq!(
            msg,
            "CPU 5 is not available for pinning: this process may run on 2 of the machine's 2 \
             online CPU(s) (0, 1)"
        );
    }

    #[test]
    fn pins_to_an_allowed_cpu() {
        let (report, now_allowed) = on_thread(|| {
            let cpu = core_affinity::get_core_ids().unwrap().last().unwrap().id;
            let report = apply(&RtSettings {
                cpu: Some(cpu),
                required: true,
                ..RtSettings::default()
            })
            .unwrap();
            let now_allowed: Vec<usize> = core_affinity::get_core_ids()
                .unwrap()
                .into_iter()
                .map(|c| c.id)
                .collect();
            (report, now_allowed)
        });
        let cpu = report.pinned.clone().unwrap().unwrap();
        assert_eq!(now_allowed, vec![cpu]);
    }

    #[test]
    fn fifo_is_applied_or_explained() {
        // Priority 1 on a short-lived thread that only sleeps: harmless if it is granted.
        let (report, policy) = on_thread(|| {
            let report = apply(&RtSettings {
                priority: 1,
                ..RtSettings::default()
            })
            .unwrap();
            (report, thread_priority::thread_schedule_policy().unwrap())
        });
        match &report.fifo {
            Ok(p) => {
                assert_eq!(*p, 1);
                assert_eq!(
                    policy,
                    ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo)
                );
                assert!(report.warnings().is_empty());
            }
            Err(why) => {
                let why = why.to_string();
                assert!(why.starts_with("SCHED_FIFO priority 1 refused"), "{why}");
                assert!(!matches!(policy, ThreadSchedulePolicy::Realtime(_)));
                assert_eq!(report.warnings().len(), 1);
            }
        }
    }

    #[test]
    fn eperm_message_says_how_to_fix() {
        let msg =
            fifo_failure_reason(80, &thread_priority::Error::OS(libc::EPERM), false).to_string();
        assert_eq!(
            msg,
            "SCHED_FIFO priority 80 refused: Operation not permitted (EPERM); grant \
             CAP_SYS_NICE (or LimitRTPRIO=80) or run under the systemd unit"
        );
        let root =
            fifo_failure_reason(80, &thread_priority::Error::OS(libc::EPERM), true).to_string();
        assert_eq!(
            root,
            "SCHED_FIFO priority 80 refused: Operation not permitted (EPERM) even as root; \
             CAP_SYS_NICE is dropped or this cgroup has no real-time budget \
             (cpu.rt_runtime_us = 0), as in many containers"
        );
        let other =
            fifo_failure_reason(80, &thread_priority::Error::OS(libc::EINVAL), false).to_string();
        assert_eq!(
            other,
            "SCHED_FIFO priority 80 refused: Invalid argument (EINVAL)"
        );
        let range = fifo_failure_reason(
            80,
            &thread_priority::Error::PriorityNotInRange(1..=50),
            false,
        );
        assert_eq!(
            range.to_string(),
            "SCHED_FIFO priority 80 refused: this system allows 1..=50"
        );
    }

    #[test]
    fn required_turns_failures_into_errors() {
        let nope = RtItemError::FifoOther {
            priority: 80,
            source: thread_priority::Error::Ffi("nope"),
        };
        let fail: Result<u8, RtItemError> = Err(nope.clone());
        assert_eq!(settle(false, RtItem::Fifo, fail.clone()), Ok(Err(nope)));
        let err = settle(true, RtItem::Fifo, fail).unwrap_err();
        assert_eq!(
            err.to_string(),
            "real-time setup is required but SCHED_FIFO failed: SCHED_FIFO priority 80 \
             refused: FFI error: nope"
        );
        assert_eq!(
            settle(true, RtItem::Fifo, Ok::<u8, RtItemError>(80)),
            Ok(Ok(80))
        );
    }

    #[test]
    fn memlock_refused_without_capability_under_a_finite_limit() {
        let why = memlock_precheck(Some(false), Some(8 << 20))
            .unwrap_err()
            .to_string();
        assert!(why.contains("8 MiB"), "{why}");
        assert!(why.contains("CAP_IPC_LOCK"), "{why}");
        assert!(memlock_precheck(Some(true), Some(8 << 20)).is_ok());
        assert!(memlock_precheck(Some(false), None).is_ok());
        assert!(memlock_precheck(None, Some(8 << 20)).is_ok());
    }

    #[test]
    fn reads_cap_ipc_lock_from_status() {
        let with = "Name:\tx\nCapEff:\t0000000000004000\n";
        let without = "CapEff:\t0000000000000000\n";
        assert_eq!(cap_eff_has(with, CAP_IPC_LOCK), Some(true));
        assert_eq!(cap_eff_has(without, CAP_IPC_LOCK), Some(false));
        assert_eq!(cap_eff_has("Name:\tx\n", CAP_IPC_LOCK), None);
        assert!(has_cap_ipc_lock().is_some());
    }

    #[test]
    fn warnings_give_one_sentence_per_failed_item() {
        let report = RtReport {
            fifo: Err(RtItemError::FifoOther {
                priority: 80,
                source: thread_priority::Error::Ffi("x"),
            }),
            pinned: Ok(Some(1)),
            locked: Err(RtItemError::MlockFailed {
                errno: Errno::ENOMEM,
                limit: Some(8 << 20),
            }),
        };
        let w = report.warnings();
        assert_eq!(w.len(), 2);
        assert!(w.iter().any(|s| s.starts_with("SCHED_FIFO priority 80")));
        assert!(w.iter().any(|s| s.starts_with(
            "mlockall(MCL_CURRENT|MCL_FUTURE) failed: Cannot allocate memory (ENOMEM); \
             RLIMIT_MEMLOCK (8 MiB) is smaller than the memory already mapped"
        )));
    }

    #[test]
    fn prefault_touches_the_full_amount_on_a_normal_stack() {
        let touched = on_thread(prefault_stack);
        assert_eq!(touched, PREFAULT_STACK_BYTES);
    }

    #[test]
    fn prefault_stays_inside_a_small_stack() {
        let touched = std::thread::Builder::new()
            .stack_size(192 * 1024)
            .spawn(prefault_stack)
            .unwrap()
            .join()
            .unwrap();
        assert!(touched < 192 * 1024, "{touched}");
    }

    #[test]
    fn errno_description_has_the_symbol() {
        assert_eq!(describe(Errno::EPERM), "Operation not permitted (EPERM)");
        assert_eq!(
            describe(Errno::from_i32(libc::EIO)),
            "Input/output error (EIO)"
        );
        assert!(describe(Errno::from_i32(4000)).contains("unknown"));
    }
}
