//! Real-time plumbing of the daemon: what runs once before the control loop, and the clock
//! the loop runs on.
//!
//! # Before the loop (setup; not real-time safe)
//!
//! 1. [`signals::install`]: SIGTERM/SIGINT set a [`ShutdownFlag`] instead of killing the
//!    process, so the loop can stop the arm in order.
//! 2. [`setup::apply`] on the control thread itself: CPU pinning, `mlockall`, `SCHED_FIFO`,
//!    then [`prefault_stack`]. Whatever is not permitted is reported ([`RtReport::warnings`],
//!    logged once) and the daemon carries on, unless [`RtSettings::required`] makes it an
//!    [`RtError`].
//! 3. [`Notifier::from_env`], and [`Notifier::ready`] once the loop and services run.
//!
//! # In the loop (real-time safe)
//!
//! - [`Ticker::wait`] sleeps to the next absolute `CLOCK_MONOTONIC` deadline
//!   (`clock_nanosleep`, `TIMER_ABSTIME`) and reports latency and skipped deadlines; its
//!   overrun policy is *skip, never catch up*. [`now_ns`] and [`sleep_until_ns`] are the
//!   primitives under it.
//! - [`ShutdownFlag::requested`] is one atomic load per cycle.
//!
//! [`Notifier`] is *not* real-time safe: ping the watchdog from a non-real-time thread that
//! checks the loop's progress.
//!
//! Linux only (`clock_nanosleep`, `sched_setaffinity`, `/proc`).

pub mod clock;
mod host;
pub mod notify;
mod pm_qos;
pub mod setup;
pub mod signals;

pub use clock::{now_ns, sleep_until_ns, thread_cpu_ns, Tick, Ticker};
pub use host::SystemHost;
pub use notify::Notifier;
pub use pm_qos::{hold_cpu_latency, CpuLatencyGuard};
pub use setup::{prefault_stack, RtError, RtItem, RtItemError, RtReport, RtSettings};
pub use signals::ShutdownFlag;
