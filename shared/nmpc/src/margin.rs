//! The clearance the controller plans with beyond `r_i + r_safe`, derived every tick from what
//! is known instead of a fixed worst case.
//!
//! For stage `k` (1..N) of the horizon the margin is
//! ```text
//! mₖ = m_fixed + κ σ̂ + ê_min(k, L)
//! ```
//! * `σ̂` — the estimator's position standard deviation, scaled to the noise its innovations
//!   actually show ([`StateEstimator::position_std`](crate::StateEstimator::position_std));
//!   `κ` = `noise_sigmas`. A clean sensor gives almost nothing.
//! * `ê_j` — how far the vehicle ended up from where the plan made `j` ticks earlier put it
//!   (`‖p̂(t) − p_plan(t − j t_s)[j]‖`, `j = 1..L`, `L` = `residual_lags`): a peak envelope
//!   that follows each new residual up at once and decays by `residual_decay` per tick. It is
//!   what model error (lag, delay, drag, wind the disturbance estimate has not caught) and
//!   noise did to the predictions lately — zero with an exact model and a clean sensor.
//! * `m_fixed` = `safety_margin_m`, a floor the user may add (0 by default).
//!
//! Each obstacle adds its own term `m_{i,k}`: how far its reported position ended up from
//! where its report `j` ticks earlier predicted it (constant velocity), a peak envelope
//! `ô_{i,j}` like the vehicle's, `j = 1..L`; beyond `L` it grows as `(k/L)²` — the
//! extrapolation error of an accelerating obstacle grows with the square of the time — so an
//! obstacle that turns or oscillates gets room for it, and one that moves as reported gets
//! none.
//!
//! The chord between samples is added per stage by the obstacle constraints
//! ([`ObstacleConstraints`](crate::obstacles::ObstacleConstraints)), from the planned motion.

use crate::obstacles::ObstacleEstimate;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// How the margin is derived.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MarginSettings {
    /// `κ`: standard deviations of the position estimate kept as margin.
    pub noise_sigmas: f64,
    /// `L`: the longest prediction (in ticks) whose residual is tracked; later stages use it.
    pub residual_lags: usize,
    /// Factor by which the residual envelope decays per tick (in (0, 1]).
    pub residual_decay: f64,
    /// Keep the chord between two samples out of the sphere (the chord term); `false` leaves
    /// the rows at the samples only, as the paper's OCP has them (for comparing solvers on
    /// exactly that problem).
    pub between_samples: bool,
}

impl Default for MarginSettings {
    fn default() -> Self {
        Self {
            noise_sigmas: 3.0,
            residual_lags: 5,
            residual_decay: 0.99,
            between_samples: true,
        }
    }
}

impl MarginSettings {
    /// Checks the values; the error names the field.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        if !(self.noise_sigmas.is_finite() && self.noise_sigmas >= 0.0) {
            return Err(("margin.noise_sigmas", "must be finite and ≥ 0".into()));
        }
        if !(1..=100).contains(&self.residual_lags) {
            return Err(("margin.residual_lags", "must be in 1..=100".into()));
        }
        if !(self.residual_decay > 0.0 && self.residual_decay <= 1.0) {
            return Err(("margin.residual_decay", "must be in (0, 1]".into()));
        }
        Ok(())
    }
}

/// One earlier plan's predicted positions: made at `t0_s`, `positions[j]` at `t0_s + j t_s`.
#[derive(Debug, Clone)]
struct PastPlan {
    t0_s: f64,
    positions: Vec<Vector3<f64>>,
}

/// The residual envelopes and the margins of the current tick.
#[derive(Debug, Clone)]
pub(crate) struct Margin {
    settings: MarginSettings,
    sample_time_s: f64,
    /// The last `L` plans, newest last.
    past: std::collections::VecDeque<PastPlan>,
    /// `ê_j`, `j = 1..=L` (index `j − 1`).
    envelope: Vec<f64>,
    /// `mₖ`, `k = 0..=N` (index `k`; `m₀` unused).
    stage: Vec<f64>,
    /// The last `L` ticks' obstacle reports, newest last.
    past_obstacles: std::collections::VecDeque<(f64, Vec<ObstacleEstimate>)>,
    /// Per obstacle id: `ô_{i,j}` (index `j − 1`).
    obstacle_envelope: Vec<(u32, Vec<f64>)>,
}

impl Margin {
    /// No history yet, for a horizon of `n` samples of `sample_time_s`.
    pub(crate) fn new(settings: MarginSettings, n: usize, sample_time_s: f64) -> Self {
        let lags = settings.residual_lags;
        Self {
            settings,
            sample_time_s,
            past: std::collections::VecDeque::with_capacity(lags + 1),
            envelope: vec![0.0; lags],
            stage: vec![0.0; n + 1],
            past_obstacles: std::collections::VecDeque::with_capacity(lags + 1),
            obstacle_envelope: Vec::new(),
        }
    }

    /// Forgets the history (the vehicle was reset).
    pub(crate) fn reset(&mut self) {
        self.past.clear();
        self.envelope.fill(0.0);
        self.past_obstacles.clear();
        self.obstacle_envelope.clear();
    }

    /// Measures the residuals of the kept plans against the position `p` estimated at
    /// `time_s`, and of the kept obstacle reports against `obstacles`; sets this tick's stage
    /// margins from them, `position_std` and `fixed`.
    pub(crate) fn update(
        &mut self,
        time_s: f64,
        p: &Vector3<f64>,
        position_std: f64,
        fixed: f64,
        obstacles: &[ObstacleEstimate],
    ) {
        self.update_obstacles(time_s, obstacles);
        let decay = self.settings.residual_decay;
        for e in &mut self.envelope {
            *e *= decay;
        }
        for plan in &self.past {
            let j = ((time_s - plan.t0_s) / self.sample_time_s).round();
            if j >= 1.0 && (j as usize) <= self.envelope.len() {
                let j = j as usize;
                if let Some(predicted) = plan.positions.get(j) {
                    let e = (p - predicted).norm();
                    if e.is_finite() {
                        self.envelope[j - 1] = self.envelope[j - 1].max(e);
                    }
                }
            }
        }
        let noise = self.settings.noise_sigmas * position_std;
        let lags = self.envelope.len();
        // A longer prediction never gets a smaller envelope than a shorter one.
        let mut running: f64 = 0.0;
        for k in 1..self.stage.len() {
            if k <= lags {
                running = running.max(self.envelope[k - 1]);
            }
            self.stage[k] = fixed + noise + running;
        }
        self.stage[0] = fixed + noise;
    }

    /// Keeps the positions of the plan made at `t0_s` (states at `t0_s + k t_s`).
    pub(crate) fn remember(&mut self, t0_s: f64, positions: impl Iterator<Item = Vector3<f64>>) {
        let lags = self.settings.residual_lags;
        let mut plan = if self.past.len() > lags {
            self.past.pop_front().unwrap_or(PastPlan {
                t0_s,
                positions: Vec::new(),
            })
        } else {
            PastPlan {
                t0_s,
                positions: Vec::with_capacity(lags + 1),
            }
        };
        plan.t0_s = t0_s;
        plan.positions.clear();
        plan.positions.extend(positions.take(lags + 1));
        self.past.push_back(plan);
    }

    /// The margins `mₖ` of this tick (index `k`, 0..=N).
    #[cfg(test)]
    pub(crate) fn stages(&self) -> &[f64] {
        &self.stage
    }

    /// `mₖ`.
    pub(crate) fn stage(&self, k: usize) -> f64 {
        self.stage[k.min(self.stage.len() - 1)]
    }

    /// The distance the plan must keep at stage `k` from the centre of `o`, before the chord
    /// term: `rᵢ + r_safe + mₖ + m_{i,k}`.
    pub(crate) fn required(&self, o: &ObstacleEstimate, safety_radius_m: f64, k: usize) -> f64 {
        o.radius + safety_radius_m + self.stage(k) + self.obstacle(o.id, k)
    }

    /// `m_{i,k}` of the obstacle with `id` (0 for one not seen before).
    pub(crate) fn obstacle(&self, id: u32, k: usize) -> f64 {
        let Some((_, envelope)) = self.obstacle_envelope.iter().find(|(i, _)| *i == id) else {
            return 0.0;
        };
        let lags = envelope.len();
        let upto = k.clamp(1, lags);
        let peak = envelope[..upto].iter().fold(0.0_f64, |a, &e| a.max(e));
        if k <= lags {
            peak
        } else {
            let growth = k as f64 / lags as f64;
            peak * growth * growth
        }
    }

    /// Decays the obstacle envelopes, raises them by each obstacle's prediction residuals
    /// against the kept reports, and keeps this tick's reports.
    fn update_obstacles(&mut self, time_s: f64, obstacles: &[ObstacleEstimate]) {
        let decay = self.settings.residual_decay;
        let lags = self.settings.residual_lags;
        for (_, e) in &mut self.obstacle_envelope {
            e.iter_mut().for_each(|v| *v *= decay);
        }
        for (t0, reports) in &self.past_obstacles {
            let j = ((time_s - t0) / self.sample_time_s).round();
            if !(j >= 1.0 && (j as usize) <= lags) {
                continue;
            }
            let j = j as usize;
            for now in obstacles.iter().filter(|o| o.is_valid()) {
                let Some(then) = reports.iter().find(|o| o.id == now.id) else {
                    continue;
                };
                let e = (now.predict(time_s, time_s) - then.predict(time_s, *t0)).norm();
                if !e.is_finite() {
                    continue;
                }
                let slot = match self
                    .obstacle_envelope
                    .iter()
                    .position(|(i, _)| *i == now.id)
                {
                    Some(s) => s,
                    None => {
                        self.obstacle_envelope.push((now.id, vec![0.0; lags]));
                        self.obstacle_envelope.len() - 1
                    }
                };
                let env = &mut self.obstacle_envelope[slot].1[j - 1];
                *env = env.max(e);
            }
        }
        // Only obstacles still reported keep an envelope: a source that hands out new ids
        // (a tracker re-detecting) must not grow the list over a long flight.
        self.obstacle_envelope
            .retain(|(id, _)| obstacles.iter().any(|o| o.id == *id));
        let mut kept = if self.past_obstacles.len() > lags {
            self.past_obstacles
                .pop_front()
                .map_or_else(Vec::new, |(_, v)| v)
        } else {
            Vec::new()
        };
        kept.clear();
        kept.extend(obstacles.iter().filter(|o| o.is_valid()).copied());
        self.past_obstacles.push_back((time_s, kept));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_predictions_and_a_clean_sensor_need_no_margin() {
        let mut m = Margin::new(MarginSettings::default(), 20, 0.1);
        for tick in 0..30 {
            let t = tick as f64 * 0.1;
            // The vehicle moves at 1 m/s along x and every plan predicts exactly that.
            m.update(t, &Vector3::new(t, 0.0, 0.0), 0.0, 0.0, &[]);
            m.remember(
                t,
                (0..=20).map(|k| Vector3::new(t + k as f64 * 0.1, 0.0, 0.0)),
            );
        }
        assert!(
            m.stages().iter().all(|&v| v.abs() < 1e-12),
            "{:?}",
            m.stages()
        );
    }

    #[test]
    fn a_prediction_that_was_off_raises_the_margin_from_its_lag_on() {
        let mut m = Margin::new(MarginSettings::default(), 20, 0.1);
        m.update(0.0, &Vector3::zeros(), 0.01, 0.0, &[]);
        m.remember(0.0, (0..=20).map(|_| Vector3::zeros()));
        m.update(0.1, &Vector3::zeros(), 0.01, 0.0, &[]);
        m.remember(0.1, (0..=20).map(|_| Vector3::zeros()));
        // Two ticks after the first plan the vehicle is 0.2 m from where both plans put it.
        m.update(0.2, &Vector3::new(0.2, 0.0, 0.0), 0.01, 0.05, &[]);
        let s = m.stages();
        assert!((s[1] - (0.05 + 0.03 + 0.2)).abs() < 1e-12, "{s:?}");
        assert!((s[2] - s[1]).abs() < 1e-12 && (s[20] - s[1]).abs() < 1e-12);
    }

    #[test]
    fn an_obstacle_that_accelerates_gets_room_growing_with_the_square_of_the_time() {
        let mut m = Margin::new(MarginSettings::default(), 20, 0.1);
        // Obstacle 7 accelerates at 1 m/s² along x, reported at constant velocity each tick;
        // obstacle 8 moves exactly as reported.
        for tick in 0..10 {
            let t = tick as f64 * 0.1;
            let report = |id, position: [f64; 3], velocity: [f64; 3]| ObstacleEstimate {
                id,
                position,
                velocity,
                radius: 0.0,
                stamp_s: Some(t),
            };
            let obstacles = [
                report(7, [0.5 * t * t, 0.0, 0.0], [t, 0.0, 0.0]),
                report(8, [0.3 * t, 5.0, 0.0], [0.3, 0.0, 0.0]),
            ];
            m.update(t, &Vector3::zeros(), 0.0, 0.0, &obstacles);
        }
        // One tick of extrapolation misses by a t_s² / 2 = 0.005 m; five ticks by 0.125 m.
        assert!(
            (m.obstacle(7, 1) - 0.005).abs() < 1e-9,
            "{}",
            m.obstacle(7, 1)
        );
        assert!(
            (m.obstacle(7, 5) - 0.125).abs() < 1e-9,
            "{}",
            m.obstacle(7, 5)
        );
        assert!(
            (m.obstacle(7, 10) - 0.5).abs() < 1e-9,
            "{}",
            m.obstacle(7, 10)
        );
        assert!(m.obstacle(8, 20).abs() < 1e-12);
        assert_eq!(m.obstacle(9, 3), 0.0);
        // An obstacle no longer reported is forgotten.
        m.update(1.0, &Vector3::zeros(), 0.0, 0.0, &[]);
        assert_eq!(m.obstacle(7, 5), 0.0);
    }
}
