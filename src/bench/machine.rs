//! What the benchmark ran on: CPU model, cores, load, and the command line.

/// The machine a benchmark ran on.
#[derive(Clone, Debug)]
pub struct Machine {
    /// `model name` from `/proc/cpuinfo` (or "unknown").
    pub cpu_model: String,
    /// Logical cores this process may use.
    pub cores: usize,
    /// `/proc/loadavg`'s 1, 5 and 15 minute load averages when read.
    pub loadavg: String,
    /// `uname`-like OS description (`std::env::consts`).
    pub os: String,
}

impl Machine {
    /// Reads the current machine's description.
    pub fn detect() -> Machine {
        let cpu_model = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|s| {
                s.lines()
                    .find(|l| l.starts_with("model name"))
                    .and_then(|l| l.split(':').nth(1))
                    .map(|m| m.trim().to_string())
            })
            .unwrap_or_else(|| "unknown".into());
        Machine {
            cpu_model,
            cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
            loadavg: loadavg(),
            os: format!("{} {}", std::env::consts::OS, std::env::consts::ARCH),
        }
    }
}

/// The 1/5/15-minute load averages, e.g. `1.52 1.80 1.95` (empty if unknown).
pub fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_default()
}

/// Seconds of CPU time the hypervisor gave to other guests ("steal"), summed
/// over all cores since boot, from `/proc/stat`; `None` where unavailable.
/// On a shared virtual machine this is the noise a load average cannot
/// show: the cores look busy with our work while another guest runs.
pub fn cpu_steal_s() -> Option<f64> {
    parse_steal_s(&std::fs::read_to_string("/proc/stat").ok()?)
}

/// The steal column of `/proc/stat`'s aggregate `cpu` line (the 8th value),
/// converted from `USER_HZ` ticks (100 per second: fixed by the Linux ABI
/// for this file on every mainstream architecture).
fn parse_steal_s(stat: &str) -> Option<f64> {
    let line = stat.lines().find(|l| l.starts_with("cpu "))?;
    let ticks: u64 = line.split_whitespace().nth(8)?.parse().ok()?;
    Some(ticks as f64 / 100.0)
}

/// Today's date in UTC, `YYYY-MM-DD`, from the system clock.
pub fn utc_date() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    civil_date(secs / 86_400)
}

/// The proleptic Gregorian date of day `days` since 1970-01-01 (Howard
/// Hinnant's `civil_from_days`).
fn civil_date(days: u64) -> String {
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02}")
}

/// The process's command line, shell-quoted where needed.
pub fn command_line() -> String {
    std::env::args()
        .map(|a| {
            if a.is_empty() || a.contains(|c: char| c.is_whitespace() || "'\"$\\".contains(c)) {
                format!("'{}'", a.replace('\'', r"'\''"))
            } else {
                a
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// This process's peak resident memory (`VmHWM` in `/proc/self/status`),
/// or `None` where that file is missing (not Linux) or unreadable.
pub fn peak_rss_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line
        .trim_start_matches("VmHWM:")
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()?;
    Some(kb * 1024)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn civil_dates() {
        assert_eq!(civil_date(0), "1970-01-01");
        assert_eq!(civil_date(11_016), "2000-02-29");
        assert_eq!(civil_date(20_800), "2026-12-13");
    }

    #[test]
    fn steal_is_the_eighth_value_of_the_cpu_line() {
        let stat = "cpu  5112436 59835 280904 1807867 19015 0 2612 13464 0 0\ncpu0 1 2 3 4 5 6 7 8 9 10\n";
        assert_eq!(parse_steal_s(stat), Some(134.64));
        // Kernels before 2.6.11 have no steal column; no `cpu` line at all.
        assert_eq!(parse_steal_s("cpu  1 2 3 4 5 6 7\n"), None);
        assert_eq!(parse_steal_s("intr 1 2\n"), None);
    }
}
