//! Real-time plumbing shared by the daemon's control loop and the virtual motor board
//! (`arm-vdev`): what runs once before a loop, and the clock it runs on. Neither the daemon
//! nor the device owns it, so the device depends on this crate and not on the daemon.
//!
//! # Before the loop (setup; not real-time safe)
//!
//! [`setup::apply`] on the loop's thread itself: CPU pinning, `mlockall`, `SCHED_FIFO`,
//! then [`prefault_stack`]. Whatever is not permitted is reported ([`RtReport::warnings`],
//! logged once) and the caller carries on, unless [`RtSettings::required`] makes it an
//! [`RtError`]. [`hold_cpu_latency`] keeps the CPUs out of deep idle states while held.
//!
//! # In the loop (real-time safe)
//!
//! [`Ticker::wait`] sleeps to the next absolute `CLOCK_MONOTONIC` deadline
//! (`clock_nanosleep`, `TIMER_ABSTIME`) and reports latency and skipped deadlines; its
//! overrun policy is *skip, never catch up*. [`now_ns`] and [`sleep_until_ns`] are the
//! primitives under it.
//!
//! Linux only (`clock_nanosleep`, `sched_setaffinity`, `/proc`).

#![deny(missing_docs)]

pub mod clock;
mod pm_qos;
pub mod setup;

pub use clock::{now_ns, sleep_until_ns, thread_cpu_ns, Ticker};
pub use pm_qos::{hold_cpu_latency, CpuLatencyGuard};
pub use setup::{prefault_stack, RtError, RtItem, RtItemError, RtReport, RtSettings};
