//! The process's own resource use, read from Linux's `/proc/self`: peak resident memory
//! (`VmHWM` in `status`) and the user and system CPU time of all its threads (`utime` and
//! `stime` in `stat`, in the kernel's fixed user clock of 100 ticks per second). Elsewhere the
//! figures are absent, never made up.

use std::path::Path;

/// What the process has used so far.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct ProcessResources {
    /// Peak resident set size, MiB.
    pub peak_rss_mb: f64,
    /// CPU time in user mode, all threads, seconds.
    pub cpu_user_s: f64,
    /// CPU time in the kernel, all threads, seconds.
    pub cpu_system_s: f64,
}

/// Linux's USER_HZ: `/proc` reports times in these ticks on every architecture it supports.
const TICKS_PER_SECOND: f64 = 100.0;

/// This process's resource use; `None` where `/proc/self` is missing or unreadable.
pub fn process_resources() -> Option<ProcessResources> {
    let status = std::fs::read_to_string(Path::new("/proc/self/status")).ok()?;
    let stat = std::fs::read_to_string(Path::new("/proc/self/stat")).ok()?;
    let (user, system) = parse_stat_times(&stat)?;
    Some(ProcessResources {
        peak_rss_mb: parse_peak_rss_kb(&status)? / 1024.0,
        cpu_user_s: user / TICKS_PER_SECOND,
        cpu_system_s: system / TICKS_PER_SECOND,
    })
}

/// `VmHWM:   12345 kB` of `/proc/self/status`, kB.
fn parse_peak_rss_kb(status: &str) -> Option<f64> {
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// Fields 14 and 15 (utime, stime) of `/proc/self/stat`, ticks. The command name (field 2) is
/// in parentheses and may hold spaces, so the fields are counted after its closing one.
fn parse_stat_times(stat: &str) -> Option<(f64, f64)> {
    let rest = &stat[stat.rfind(')')? + 1..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    // After the name: field 3 (state) is fields[0], so field n is fields[n - 3].
    let user = fields.get(14 - 3)?.parse().ok()?;
    let system = fields.get(15 - 3)?.parse().ok()?;
    Some((user, system))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_kernel_formats() {
        let status = "Name:\trdhslam\nVmPeak:\t  900 kB\nVmHWM:\t  20480 kB\nVmRSS:\t 100 kB\n";
        assert_eq!(parse_peak_rss_kb(status), Some(20480.0));
        let stat = "4242 (rdh slam) R 1 2 3 4 5 6 7 8 9 10 250 37 0 0 20 0 3 0 99";
        assert_eq!(parse_stat_times(stat), Some((250.0, 37.0)));
        assert_eq!(parse_peak_rss_kb("Name: x\n"), None);
        assert_eq!(parse_stat_times("12 (x) R 1"), None);
    }

    #[test]
    fn reads_this_process() {
        let Some(r) = process_resources() else {
            println!("skipped: no /proc/self on this system");
            return;
        };
        // A test binary with its test harness resident takes at least a megabyte.
        assert!(r.peak_rss_mb > 1.0, "{r:?}");
        assert!(r.cpu_user_s >= 0.0 && r.cpu_system_s >= 0.0, "{r:?}");
    }
}
