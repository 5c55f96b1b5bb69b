//! Facts about the machine a command runs on, read where the system tells them (Linux /proc and
//! the unix CPU-time clocks; `None` elsewhere): cores, load averages, this process's and this
//! thread's CPU seconds, the memory available.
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

/// CPU seconds used so far by every thread of this process, those that have exited included
/// (`clock_gettime(CLOCK_PROCESS_CPUTIME_ID)`, unix); `None` elsewhere. On a shared machine wall
/// time includes the time other processes held the cores; CPU time does not, so throughput per
/// CPU second is the fairer per-core figure (it still includes their cache pollution).
///
/// Why not `/proc/self/task/*/schedstat`, which this read before: the kernel adds a running
/// thread's time to it only at a scheduler tick or a switch, so a run shorter than a tick (a few
/// milliseconds) could read 0 CPU seconds. That is how a `bench --trade` on CI once gave edmd a
/// cost of 0 and its log-scaled figure an axis from 0 (measured here: a 1.3 ms loop read
/// 0.02–0.7 ms from schedstat, 1.3 ms from this clock).
pub fn process_cpu_s() -> Option<f64> {
    cpu_clock_s(CpuClock::Process)
}

/// CPU seconds used so far by the calling thread (`CLOCK_THREAD_CPUTIME_ID`, unix); `None`
/// elsewhere. For a single-threaded benchmark loop, which other threads must not inflate.
pub fn thread_cpu_s() -> Option<f64> {
    cpu_clock_s(CpuClock::Thread)
}

/// Which CPU-time clock [`cpu_clock_s`] reads.
#[derive(Clone, Copy)]
enum CpuClock {
    Process,
    Thread,
}

#[cfg(unix)]
fn cpu_clock_s(clock: CpuClock) -> Option<f64> {
    let id = match clock {
        CpuClock::Process => libc::CLOCK_PROCESS_CPUTIME_ID,
        CpuClock::Thread => libc::CLOCK_THREAD_CPUTIME_ID,
    };
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `t` is a valid, writable timespec; clock_gettime writes it and nothing else.
    let rc = unsafe { libc::clock_gettime(id, &mut t) };
    (rc == 0).then_some(t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9)
}

#[cfg(not(unix))]
fn cpu_clock_s(_clock: CpuClock) -> Option<f64> {
    None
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, Instant};

    /// The CPU clocks see work shorter than a scheduler tick. A spin of 20 000 arithmetic steps
    /// (tens of microseconds) must advance both: `/proc/…/schedstat`, read before, adds a
    /// running thread's time only at a tick or a switch and often read 0 here (measured: a
    /// 1.3 ms loop read 0.02–0.7 ms). The thread's clock can never run ahead of the wall clock
    /// (one thread is on at most one core; 1 µs for the clocks' own resolution), and the
    /// process's includes the thread's.
    #[test]
    #[cfg(unix)]
    fn cpu_clocks_see_work_shorter_than_a_tick() {
        let wall = Instant::now();
        let (p0, t0) = (process_cpu_s().unwrap(), thread_cpu_s().unwrap());
        let mut x = 0u64;
        for i in 0..20_000u64 {
            x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(i));
        }
        let (t1, p1) = (thread_cpu_s().unwrap(), process_cpu_s().unwrap());
        let elapsed = wall.elapsed();
        assert!(t1 > t0, "thread clock did not advance over {elapsed:?}");
        assert!(
            Duration::from_secs_f64(t1 - t0) <= elapsed + Duration::from_micros(1),
            "thread CPU {} s over {elapsed:?} of wall time",
            t1 - t0
        );
        assert!(
            p1 - p0 >= (t1 - t0) - 1e-6,
            "process {} < thread {}",
            p1 - p0,
            t1 - t0
        );
    }
}
