//! What this process used, from /proc (Linux; `None` elsewhere): CPU seconds
//! of the process and of the calling thread, resident memory.

/// User + system seconds of fields 14 and 15 of a `stat` line (after the
/// command name, whose parentheses may hold spaces).
fn stat_cpu_seconds(stat: &str) -> Option<f64> {
    let f: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    let ticks = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    // The kernel's USER_HZ, 100 on every Linux the project runs on.
    Some(ticks / 100.0)
}

/// CPU seconds of this whole process so far, exited threads included.
pub fn process_cpu_seconds() -> Option<f64> {
    stat_cpu_seconds(&std::fs::read_to_string("/proc/self/stat").ok()?)
}

/// CPU seconds of the calling thread so far.
pub fn thread_cpu_seconds() -> Option<f64> {
    stat_cpu_seconds(&std::fs::read_to_string("/proc/thread-self/stat").ok()?)
}

/// A field of /proc/self/status in kB (`VmRSS:` now, `VmHWM:` the peak).
pub fn status_kb(field: &str) -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with(field))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// The most this process has held resident, MB.
pub fn peak_rss_mb() -> Option<f64> {
    status_kb("VmHWM:").map(|kb| kb as f64 / 1024.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpu_seconds_are_read_after_a_command_name_with_spaces() {
        // pid (comm) state ppid ... utime stime: fields 14 and 15.
        let stat = "42 (a (b) c) S 1 2 3 4 5 6 7 8 9 10 250 50 0 0";
        assert_eq!(stat_cpu_seconds(stat), Some(3.0));
        assert_eq!(stat_cpu_seconds("42 (x) S 1"), None);
    }

    #[test]
    fn this_process_reads_its_own_usage() {
        if std::path::Path::new("/proc/self/stat").exists() {
            let spent = process_cpu_seconds().unwrap();
            assert!(spent >= 0.0);
            assert!(thread_cpu_seconds().unwrap() <= spent + 0.01);
            assert!(peak_rss_mb().unwrap() > 1.0);
            assert!(status_kb("VmRSS:").unwrap() > 0);
        }
    }
}
