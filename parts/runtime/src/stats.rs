//! Timing statistics of a thread: execution time, lateness against the deadline, overruns.

use serde::Serialize;

/// How many recent lateness samples percentiles are computed over.
const WINDOW: usize = 16384;

/// Timing of one thread, updated by the thread and read by reports and the admin tool.
#[derive(Debug, Clone, Default)]
pub struct ThreadStats {
    pub part: String,
    pub thread: String,
    /// Nominal cycle time in ns; 0 for an input-triggered thread.
    pub cycle_ns: u64,
    pub cycles: u64,
    /// Cycles that ended after the next deadline.
    pub overruns: u64,
    /// Deadlines skipped whole because a cycle ran longer than a period.
    pub skipped: u64,
    pub module_errors: u64,
    pub last_exec_ns: u64,
    pub max_exec_ns: u64,
    sum_exec_ns: u128,
    pub max_lateness_ns: u64,
    lateness: Vec<u32>,
    next: usize,
    /// Monotonic time of the first and the latest cycle start.
    pub first_start_ns: u64,
    pub last_start_ns: u64,
}

/// A snapshot for printing and JSON.
#[derive(Debug, Clone, Serialize)]
pub struct StatsSummary {
    pub part: String,
    pub thread: String,
    pub cycle_us: f64,
    pub cycles: u64,
    pub overruns: u64,
    pub skipped: u64,
    pub module_errors: u64,
    pub last_exec_us: f64,
    pub mean_exec_us: f64,
    pub max_exec_us: f64,
    pub lateness_p50_us: f64,
    pub lateness_p99_us: f64,
    pub lateness_max_us: f64,
    /// Cycles per second actually achieved since the first cycle.
    pub rate_hz: f64,
}

impl ThreadStats {
    pub fn new(part: &str, thread: &str, cycle_ns: u64) -> ThreadStats {
        ThreadStats {
            part: part.to_string(),
            thread: thread.to_string(),
            cycle_ns,
            lateness: Vec::with_capacity(WINDOW),
            ..ThreadStats::default()
        }
    }

    /// Records one cycle.
    #[inline]
    pub fn record(&mut self, start_ns: u64, lateness_ns: u64, exec_ns: u64) {
        if self.cycles == 0 {
            self.first_start_ns = start_ns;
        }
        self.last_start_ns = start_ns;
        self.cycles += 1;
        self.last_exec_ns = exec_ns;
        self.max_exec_ns = self.max_exec_ns.max(exec_ns);
        self.sum_exec_ns += exec_ns as u128;
        self.max_lateness_ns = self.max_lateness_ns.max(lateness_ns);
        let l = lateness_ns.min(u32::MAX as u64) as u32;
        if self.lateness.len() < WINDOW {
            self.lateness.push(l);
        } else {
            self.lateness[self.next] = l;
        }
        self.next = (self.next + 1) % WINDOW;
    }

    /// Records a cycle of an input-triggered thread: no deadline, so no lateness sample (and no
    /// growth of the lateness window, which would allocate on the reaction path).
    #[inline]
    pub fn record_untimed(&mut self, start_ns: u64, exec_ns: u64) {
        if self.cycles == 0 {
            self.first_start_ns = start_ns;
        }
        self.last_start_ns = start_ns;
        self.cycles += 1;
        self.last_exec_ns = exec_ns;
        self.max_exec_ns = self.max_exec_ns.max(exec_ns);
        self.sum_exec_ns += exec_ns as u128;
    }

    /// Adds cycles counted elsewhere (an input-triggered thread's batch: no lateness).
    pub fn merge_untimed(&mut self, other: &ThreadStats) {
        if other.cycles == 0 {
            return;
        }
        if self.cycles == 0 {
            self.first_start_ns = other.first_start_ns;
        }
        self.last_start_ns = other.last_start_ns;
        self.cycles += other.cycles;
        self.last_exec_ns = other.last_exec_ns;
        self.max_exec_ns = self.max_exec_ns.max(other.max_exec_ns);
        self.sum_exec_ns += other.sum_exec_ns;
    }

    /// The lateness samples of the recent window, in ns, in no particular order (a benchmark
    /// pools them over several runs).
    pub fn lateness_samples(&self) -> &[u32] {
        &self.lateness
    }

    /// Lateness percentile over the recent window, in ns.
    pub fn lateness_percentile(&self, q: f64) -> u64 {
        percentile(&self.lateness, q)
    }

    pub fn summary(&self) -> StatsSummary {
        let us = |ns: u64| ns as f64 / 1e3;
        let span = self.last_start_ns.saturating_sub(self.first_start_ns);
        let rate_hz = if self.cycles > 1 && span > 0 {
            (self.cycles - 1) as f64 / (span as f64 / 1e9)
        } else {
            0.0
        };
        StatsSummary {
            part: self.part.clone(),
            thread: self.thread.clone(),
            cycle_us: us(self.cycle_ns),
            cycles: self.cycles,
            overruns: self.overruns,
            skipped: self.skipped,
            module_errors: self.module_errors,
            last_exec_us: us(self.last_exec_ns),
            mean_exec_us: if self.cycles > 0 {
                self.sum_exec_ns as f64 / self.cycles as f64 / 1e3
            } else {
                0.0
            },
            max_exec_us: us(self.max_exec_ns),
            lateness_p50_us: us(self.lateness_percentile(0.5)),
            lateness_p99_us: us(self.lateness_percentile(0.99)),
            lateness_max_us: us(self.max_lateness_ns),
            rate_hz,
        }
    }
}

/// The `q` quantile (nearest rank) of unsorted samples.
pub fn percentile<T: Copy + Ord + Into<u64>>(samples: &[T], q: f64) -> u64 {
    if samples.is_empty() {
        return 0;
    }
    let mut v: Vec<T> = samples.to_vec();
    v.sort_unstable();
    let rank = ((q.clamp(0.0, 1.0) * v.len() as f64).ceil() as usize).clamp(1, v.len());
    v[rank - 1].into()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_use_nearest_rank() {
        let v: Vec<u32> = (1..=100).collect();
        assert_eq!(percentile(&v, 0.5), 50);
        assert_eq!(percentile(&v, 0.99), 99);
        assert_eq!(percentile(&v, 1.0), 100);
        assert_eq!(percentile::<u32>(&[], 0.5), 0);
    }

    #[test]
    fn rate_comes_from_cycle_starts() {
        let mut s = ThreadStats::new("p", "t", 1_000_000);
        for i in 0..1001u64 {
            s.record(i * 1_000_000, 0, 10);
        }
        let sum = s.summary();
        assert!((sum.rate_hz - 1000.0).abs() < 1e-6);
        assert_eq!(sum.cycles, 1001);
    }
}
