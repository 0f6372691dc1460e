//! The machine's own latency floor, measured beside the transports: one thread per core reads
//! the monotonic clock in a tight loop, and every gap between two reads longer than
//! [`GAP_THRESHOLD`] is a pause — the core was taken away (by the kernel, or by the hypervisor
//! from a virtual machine's vCPU).
//!
//! A message that reaches a paused receiver waits out the rest of the pause. If messages are
//! sent at instants unrelated to the receiver's pauses, the share of messages delayed by more
//! than `d` is at least the share of time in which a pause still has more than `d` to run:
//! `Σ max(0, gap − d) / T`. When that share exceeds 1 %, no transport can have a one-way p99
//! below `d` on this machine.

use std::time::{Duration, Instant};

/// Clock-read gaps longer than this count as pauses.
pub const GAP_THRESHOLD: Duration = Duration::from_micros(10);

/// What the spinning threads saw, summed over cores.
#[derive(Debug, Clone, Default)]
pub struct PauseStats {
    /// Cores probed (one spinning thread each).
    pub cores: usize,
    /// Wall time probed per core.
    pub duration: Duration,
    /// Gaps longer than the threshold.
    pub pauses: u64,
    /// Gaps longer than 1 ms.
    pub pauses_over_1ms: u64,
    /// The longest gap.
    pub longest: Duration,
    /// Time lost in pauses.
    pub lost: Duration,
    /// Gap lengths, for the tail share at any delay.
    gaps: Vec<Duration>,
}

impl PauseStats {
    /// Share of the probed time lost in pauses.
    pub fn lost_share(&self) -> f64 {
        self.lost.as_secs_f64() / self.total().as_secs_f64().max(1e-9)
    }

    /// Share of time in which a pause still had more than `delay` to run: a lower bound on the
    /// share of messages delayed by more than `delay`.
    pub fn share_delayed_beyond(&self, delay: Duration) -> f64 {
        let beyond: f64 = self
            .gaps
            .iter()
            .map(|g| g.saturating_sub(delay).as_secs_f64())
            .sum();
        beyond / self.total().as_secs_f64().max(1e-9)
    }

    /// Pauses per second per core.
    pub fn rate_hz(&self) -> f64 {
        self.pauses as f64 / self.total().as_secs_f64().max(1e-9)
    }

    fn total(&self) -> Duration {
        self.duration * self.cores as u32
    }

    fn merge(&mut self, other: PauseStats) {
        self.pauses += other.pauses;
        self.pauses_over_1ms += other.pauses_over_1ms;
        self.longest = self.longest.max(other.longest);
        self.lost += other.lost;
        self.gaps.extend(other.gaps);
    }
}

/// Spins one thread per available core for `duration` and collects the pauses.
pub fn probe(duration: Duration) -> PauseStats {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let per_core: Vec<PauseStats> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..cores)
            .map(|_| scope.spawn(move || spin(duration)))
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or_default())
            .collect()
    });
    let mut total = PauseStats {
        cores,
        duration,
        ..Default::default()
    };
    for s in per_core {
        total.merge(s);
    }
    total
}

fn spin(duration: Duration) -> PauseStats {
    let mut s = PauseStats::default();
    let start = Instant::now();
    let mut last = start;
    while last.duration_since(start) < duration {
        let now = Instant::now();
        let gap = now.duration_since(last);
        if gap > GAP_THRESHOLD {
            s.pauses += 1;
            s.pauses_over_1ms += u64::from(gap > Duration::from_millis(1));
            s.longest = s.longest.max(gap);
            s.lost += gap;
            s.gaps.push(gap);
        }
        last = now;
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shares_follow_the_gaps() {
        let s = PauseStats {
            cores: 1,
            duration: Duration::from_secs(1),
            pauses: 2,
            pauses_over_1ms: 1,
            longest: Duration::from_millis(5),
            lost: Duration::from_micros(5_050),
            gaps: vec![Duration::from_millis(5), Duration::from_micros(50)],
        };
        assert!((s.lost_share() - 0.00505).abs() < 1e-12);
        // Beyond 20 µs: 4.98 ms of the first gap + 30 µs of the second, in one second.
        let beyond = s.share_delayed_beyond(Duration::from_micros(20));
        assert!((beyond - 0.00501).abs() < 1e-12, "{beyond}");
        assert_eq!(s.share_delayed_beyond(Duration::from_secs(1)), 0.0);
    }

    #[test]
    fn a_short_probe_counts_every_core() {
        let s = probe(Duration::from_millis(20));
        assert!(s.cores >= 1);
        assert!(s.lost <= s.total() + Duration::from_millis(50));
    }
}
