//! The control-loop latency the plant measures: from the publication of a state (its wall
//! stamp, carried back in the command that answers it) to that command's arrival here, solve
//! and both transports included.
//!
//! The samples go into a histogram of fixed size (1 ns to 60 s, three significant digits, so
//! every figure is within 0.1 %): a soak of hours costs no more memory than a run of seconds,
//! and the figures are cheap enough to publish in every heartbeat.

use hdrhistogram::Histogram;
use hexa_msgs::Health;
use hexa_sim::ControlLoopLatency;

/// Longest latency kept apart from the rest \[ns\]; longer ones count as this.
const HIGHEST_NS: u64 = 60_000_000_000;

/// The distribution of the control-loop latency so far.
pub(crate) struct LoopLatency {
    ns: Histogram<u64>,
}

impl LoopLatency {
    pub(crate) fn new() -> Self {
        Self {
            ns: Histogram::new_with_bounds(1, HIGHEST_NS, 3)
                .expect("1 ns to 60 s at 3 digits is a valid histogram"),
        }
    }

    /// One command received `latency_ns` after its state was published.
    pub(crate) fn record(&mut self, latency_ns: u64) {
        self.ns.saturating_record(latency_ns.min(HIGHEST_NS));
    }

    /// The figures, or `None` before the first command.
    pub(crate) fn figures(&self) -> Option<ControlLoopLatency> {
        if self.ns.is_empty() {
            return None;
        }
        let ms = |ns: u64| ns as f64 * 1e-6;
        Some(ControlLoopLatency {
            commands: self.ns.len(),
            p50: ms(self.ns.value_at_quantile(0.50)),
            p99: ms(self.ns.value_at_quantile(0.99)),
            max: ms(self.ns.max()),
            mean: self.ns.mean() * 1e-6,
        })
    }

    /// Writes the figures into a heartbeat (nothing before the first command).
    pub(crate) fn fill(&self, h: &mut Health) {
        if let Some(f) = self.figures() {
            h.loop_latency_samples = f.commands;
            h.loop_latency_p50_ms = f.p50;
            h.loop_latency_p99_ms = f.p99;
            h.loop_latency_max_ms = f.max;
            h.loop_latency_mean_ms = f.mean;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hexa_msgs::{HealthState, ServiceKind};

    #[test]
    fn no_command_no_figures() {
        assert_eq!(LoopLatency::new().figures(), None);
    }

    #[test]
    fn figures_within_a_tenth_of_a_percent() {
        let mut l = LoopLatency::new();
        // 1..=1000 us: p50 500 us, p99 990 us, max 1 ms, mean 500.5 us.
        for us in 1..=1000u64 {
            l.record(us * 1000);
        }
        let f = l.figures().expect("figures");
        assert_eq!(f.commands, 1000);
        let close = |got: f64, want: f64| (got - want).abs() <= 1e-3 * want;
        assert!(close(f.p50, 0.500), "p50 {}", f.p50);
        assert!(close(f.p99, 0.990), "p99 {}", f.p99);
        assert!(close(f.max, 1.000), "max {}", f.max);
        assert!(close(f.mean, 0.5005), "mean {}", f.mean);
    }

    #[test]
    fn a_huge_or_zero_latency_is_kept_not_lost() {
        let mut l = LoopLatency::new();
        l.record(0);
        l.record(u64::MAX);
        let f = l.figures().expect("figures");
        assert_eq!(f.commands, 2);
        assert!(f.max >= 59_000.0 && f.max <= 60_100.0, "max {}", f.max);
    }

    #[test]
    fn a_heartbeat_carries_the_figures() {
        let mut l = LoopLatency::new();
        let mut h = Health::new(ServiceKind::PlantSim, HealthState::Ok, 1, 0.0);
        l.fill(&mut h);
        assert_eq!(
            h.loop_latency_samples, 0,
            "nothing before the first command"
        );
        l.record(2_000_000);
        l.fill(&mut h);
        assert_eq!(h.loop_latency_samples, 1);
        assert!((h.loop_latency_max_ms - 2.0).abs() < 2e-3);
    }
}
