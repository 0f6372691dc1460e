//! Real-time pacing of the plant: simulated time `t` is due at wall `epoch + t / speed`.
//!
//! A plant that finds itself behind by more than `max_lag` (its process was descheduled) moves
//! the epoch instead of racing to catch up: integrating the missed substeps in a burst would fly
//! them blind, since no command can arrive in between. The simulated physics pauses with the
//! process, as a simulator's real-time factor drops below 1.

use std::time::{Duration, Instant};

/// The plant's real-time clock, with its slips counted.
pub(crate) struct Pacer {
    epoch: Instant,
    speed: f64,
    max_lag: Duration,
    pub(crate) slips: u64,
    pub(crate) slipped: Duration,
    started: Instant,
}

impl Pacer {
    pub(crate) fn new(speed: f64, max_lag_ms: f64) -> Self {
        let now = Instant::now();
        Self {
            epoch: now,
            speed,
            max_lag: Duration::from_secs_f64(max_lag_ms.max(0.0) * 1e-3),
            slips: 0,
            slipped: Duration::ZERO,
            started: now,
        }
    }

    /// The wall instant at which simulated time `t_s` is due.
    pub(crate) fn wall_at(&self, t_s: f64) -> Instant {
        self.epoch + Duration::from_secs_f64(t_s.max(0.0) / self.speed)
    }

    /// Simulated time now, by the wall clock.
    pub(crate) fn sim_now(&self) -> f64 {
        self.epoch.elapsed().as_secs_f64() * self.speed
    }

    /// Called before integrating from `t_s`: re-bases the clock if the plant is late.
    pub(crate) fn keep_up(&mut self, t_s: f64) {
        if let Some(late) = Instant::now().checked_duration_since(self.wall_at(t_s))
            && late > self.max_lag
        {
            self.epoch += late;
            self.slips += 1;
            self.slipped += late;
        }
    }

    /// Simulated seconds per (wall seconds × speed) since the start.
    pub(crate) fn real_time_factor(&self, t_s: f64) -> f64 {
        let wall = self.started.elapsed().as_secs_f64() * self.speed;
        if wall > 0.0 { t_s / wall } else { 1.0 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn on_time_nothing_slips() {
        let mut p = Pacer::new(1.0, 1000.0);
        p.keep_up(0.0);
        assert_eq!(p.slips, 0);
    }

    #[test]
    fn a_late_plant_rebases_instead_of_racing() {
        let mut p = Pacer::new(1.0, 1.0);
        std::thread::sleep(Duration::from_millis(5));
        p.keep_up(0.0);
        assert_eq!(p.slips, 1);
        assert!(p.slipped >= Duration::from_millis(4));
        // The next substep is due in the future again, not in the past.
        assert!(p.wall_at(0.01) > Instant::now());
        assert!(p.real_time_factor(0.0) < 1.0);
    }
}
