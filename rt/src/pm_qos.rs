//! CPU wake-up latency through the kernel's PM QoS interface (`/dev/cpu_dma_latency`).
//!
//! While a process holds that file open with a value written, the kernel keeps every CPU
//! out of idle states deeper than the value allows. On this VM's `haltpoll` cpuidle driver
//! that halves the loop's wake-up latency (p50 47 → 32 µs, p99 211 → 117 µs, measured with
//! the benchmark suite's latency section); `cyclictest` does the same by default. The cost: idle CPUs
//! poll instead of halting, which uses power (on a VM, host CPU).

use std::fs::File;
use std::io::Write;

/// Holds the latency request; dropping it (closing the file) withdraws it.
#[derive(Debug)]
pub struct CpuLatencyGuard {
    _file: File,
}

/// Asks the kernel to keep CPU wake-up latency at or below `us` microseconds for as long
/// as the guard lives. Needs write access to `/dev/cpu_dma_latency` (root, or a udev rule).
pub fn hold_cpu_latency(us: u32) -> std::io::Result<CpuLatencyGuard> {
    let mut file = File::options().write(true).open("/dev/cpu_dma_latency")?;
    // The interface takes a binary 32-bit value.
    file.write_all(&(us as i32).to_ne_bytes())?;
    Ok(CpuLatencyGuard { _file: file })
}
