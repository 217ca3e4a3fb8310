//! The context printed under the table, and the Markdown copy of the result.

use std::process::Command;

/// How the idle/busy, scaling and resource phases start the measured loops.
pub const INVOCATION: &str =
    "armd --priority 80 --cpu 1 (mlock on); cyclictest -m -p 80 -a 1 -i 1000 -q -h 10000; \
     cyclictest reports whole µs";

/// Kernel, CPUs, date, load and `settings`, the rounds of the phases run.
pub fn header(settings: &str) -> Vec<String> {
    let sh = |cmd: &str, args: &[&str]| {
        Command::new(cmd)
            .args(args)
            .output()
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
            .unwrap_or_default()
    };
    let read = |p: &str| {
        std::fs::read_to_string(p)
            .unwrap_or_default()
            .trim()
            .to_string()
    };
    // SAFETY: sysconf has no preconditions.
    let cpus = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) };
    let cpuinfo = read("/proc/cpuinfo");
    let model = cpuinfo
        .lines()
        .find_map(|l| l.strip_prefix("model name")?.split(':').nth(1))
        .unwrap_or("?")
        .trim()
        .to_string();
    let virt = if cpuinfo.contains(" hypervisor") {
        ", virtual machine"
    } else {
        ""
    };
    vec![
        format!(
            "{model}{virt}, {cpus} CPUs, kernel {} ({}), {}; load average at start {}",
            sh("uname", &["-r"]),
            sh("uname", &["-v"]),
            sh("date", &["-u", "+%Y-%m-%d %H:%M UTC"]),
            load_average()
        ),
        format!(
            "cpuidle {}, sched_rt_runtime_us {}; {settings}",
            read("/sys/devices/system/cpu/cpuidle/current_driver"),
            read("/proc/sys/kernel/sched_rt_runtime_us"),
        ),
    ]
}

/// The 1, 5 and 15 minute load averages: other work on the machine disturbs both sides.
pub fn load_average() -> String {
    let text = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    text.split_whitespace()
        .take(3)
        .collect::<Vec<_>>()
        .join(" ")
}
