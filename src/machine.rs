//! Facts about the machine a command runs on, read where the system tells them (Linux /proc;
//! `None` elsewhere): cores, load averages, this process's CPU seconds, the memory available.
//! `bench` records them beside its figures (a shared machine's load explains a slow window), and
//! the engines' admission checks a run's memory against them.

/// Cores of this machine.
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// The 1-minute load average (Linux `/proc/loadavg`), `None` elsewhere.
pub fn load_average() -> Option<f64> {
    std::fs::read_to_string("/proc/loadavg")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// CPU seconds used so far by every thread of this process (Linux: the sum of
/// `/proc/self/task/*/schedstat`, nanoseconds on a CPU); `None` elsewhere. On a shared machine
/// wall time includes the time other processes held the cores; CPU time does not, so throughput
/// per CPU second is the fairer per-core figure (it still includes their cache pollution).
pub fn process_cpu_s() -> Option<f64> {
    let mut total = 0u64;
    for task in std::fs::read_dir("/proc/self/task").ok()? {
        let path = task.ok()?.path().join("schedstat");
        // A thread may exit between the listing and the read: skip it.
        if let Ok(text) = std::fs::read_to_string(path) {
            total += text.split_whitespace().next()?.parse::<u64>().ok()?;
        }
    }
    Some(total as f64 * 1e-9)
}

/// The 1-, 5- and 15-minute load averages as `uptime` prints them, `a / b / c` (Linux
/// `/proc/loadavg`), `None` elsewhere.
pub fn load_averages() -> Option<String> {
    let text = std::fs::read_to_string("/proc/loadavg").ok()?;
    let v: Vec<&str> = text.split_whitespace().take(3).collect();
    (v.len() == 3).then(|| v.join(" / "))
}

/// CPU seconds since `start` (0 where unknown).
pub fn cpu_since(start: Option<f64>) -> f64 {
    match (start, process_cpu_s()) {
        (Some(a), Some(b)) => b - a,
        _ => 0.0,
    }
}

/// The memory this machine has available to a new allocation (`MemAvailable` of /proc/meminfo),
/// in bytes; `None` where /proc is not there.
pub fn mem_available_bytes() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0)
}
