//! Timing for the bench binaries: medians of repeated runs, wall-clock and
//! on-CPU, and their Markdown rows.

use std::time::{Duration, Instant};

/// Median, 10th and 90th percentile times of `runs` calls.
pub struct Timing {
    pub runs: usize,
    /// Wall clock.
    pub wall: [Duration; 3],
    /// This thread's time on a CPU (Linux schedstat), which a machine shared
    /// with other jobs inflates far less than wall-clock time.
    pub cpu: [Duration; 3],
}

/// [`Timing`] of `runs ≥ 1` calls of `f`, after one to warm caches and the
/// allocator.
pub fn time(runs: usize, mut f: impl FnMut()) -> Timing {
    f();
    let (wall, cpu): (Vec<Duration>, Vec<Duration>) = (0..runs)
        .map(|_| {
            // The schedstat reads stay outside the wall-clock interval.
            let on_cpu = thread_cpu_time();
            let start = Instant::now();
            f();
            let wall = start.elapsed();
            (wall, thread_cpu_time().saturating_sub(on_cpu))
        })
        .unzip();
    Timing {
        runs,
        wall: quantiles(wall),
        cpu: quantiles(cpu),
    }
}

impl Timing {
    /// `| name | runs | median | p10 | p90 |` of `t` (`self.wall` or
    /// `self.cpu`), in ms with `decimals`.
    pub fn row(&self, name: &str, t: [Duration; 3], decimals: usize) -> String {
        let [median, p10, p90] = t.map(|d| fmt_ms(d, decimals));
        format!("| {name} | {} | {median} | {p10} | {p90} |", self.runs)
    }
}

/// [`Timing`] of `runs` calls of `f` as a row of wall-clock ms, 3 decimals.
pub fn row(name: &str, runs: usize, f: impl FnMut()) -> String {
    let t = time(runs, f);
    t.row(name, t.wall, 3)
}

/// `d` as `"12.3 ms"`, with `decimals`.
pub fn fmt_ms(d: Duration, decimals: usize) -> String {
    format!("{:.*} ms", decimals, d.as_secs_f64() * 1e3)
}

/// `[median, p10, p90]` of `t` (not empty).
fn quantiles(mut t: Vec<Duration>) -> [Duration; 3] {
    t.sort_unstable();
    let n = t.len();
    [t[n / 2], t[n / 10], t[n * 9 / 10]]
}

fn thread_cpu_time() -> Duration {
    let stat = std::fs::read_to_string("/proc/thread-self/schedstat").unwrap_or_default();
    Duration::from_nanos(stat.split_whitespace().next().and_then(|t| t.parse().ok()).unwrap_or(0))
}
