//! How each obstacle is expected to move over the horizon, and how far that expectation has
//! missed lately.
//!
//! An obstacle report gives a centre `p` and a velocity `v` at its stamp. The controller
//! predicts the centre `t` later as `p + v t + ½ a t²`, with `a` from one of three predictors
//! of a small bank, all fed the same reports:
//! * **reported velocity** — `a = 0`: the paper's constant-velocity extrapolation;
//! * **recent acceleration** — `a` the derivative, at the newest report, of the parabola
//!   through the last three reported velocities (exact for a velocity that changes
//!   quadratically over two periods; the last two when only two are known);
//! * **smoothed acceleration** — `a` the least-squares slope of the last
//!   [`SMOOTHING_REPORTS`] reported velocities (for a velocity sensor with noise, which the
//!   recent acceleration amplifies).
//!
//! Every predictor's `j`-step miss `‖pₙₒw − p̂ⱼ‖` (the report `j` ticks old, carried to now) is
//! kept as a peak envelope `ô_{i,j}` that decays by `obstacle_residual_decay` per tick,
//! `j = 1..L` (`residual_lags`). The obstacle is predicted by the predictor whose envelope
//! (summed over the lags) is the smallest — another one takes over only when its sum falls
//! below [`SWITCH_RATIO`] of the one in force (and by more than a micrometre a lag), so the prediction does not flicker — and its
//! margin `m_{i,k}` is that predictor's envelope at lag `k` (the largest over lags `1..k`;
//! beyond `L` it grows as `(k/L)²`). A new obstacle is predicted at its reported velocity
//! until the reports say otherwise, and gets no margin until one of its predictions has
//! missed.
//!
//! So an obstacle that moves as reported keeps the paper's prediction and no margin; one that
//! oscillates or turns is predicted with its acceleration, and the margin it gets is the
//! (third-order) error of that, not the (second-order) error of a constant velocity.
//! [`ObstaclePrediction::ConstantVelocity`] keeps the first predictor for every obstacle (the
//! paper's prediction, with its envelope as margin).

use crate::obstacles::ObstacleEstimate;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Which obstacle predictors the controller may use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ObstaclePrediction {
    /// Each obstacle by the predictor of the bank that has missed least lately.
    #[default]
    Adaptive,
    /// Every obstacle at its reported velocity (the paper's).
    ConstantVelocity,
}

/// The number of reported velocities the smoothed acceleration is fitted to.
pub const SMOOTHING_REPORTS: usize = 10;

/// Another predictor takes an obstacle over when its summed envelope is below this fraction of
/// the summed envelope of the predictor in force.
pub const SWITCH_RATIO: f64 = 0.7;

/// The predictors of the bank, in the order of their envelopes.
const PREDICTORS: usize = 3;
const REPORTED_VELOCITY: usize = 0;
const RECENT_ACCELERATION: usize = 1;
const SMOOTHED_ACCELERATION: usize = 2;

/// Misses below this are rounding, not motion \[m\]: a predictor must beat the one in force by
/// more than this at every lag to take over.
const NEGLIGIBLE_MISS_M: f64 = 1e-6;

/// Two stamps closer than this are the same report repeated \[s\].
const SAME_STAMP_S: f64 = 1e-9;

/// One report as kept: where it was, and what each predictor made of it.
#[derive(Debug, Clone, Copy)]
struct Report {
    stamp_s: f64,
    position: Vector3<f64>,
    velocity: Vector3<f64>,
    /// The acceleration each predictor assumed from this report on; `None` where it had too
    /// few reports to say (it predicted at the reported velocity then, and is not judged by
    /// that guess: a peak envelope would hold it for a minute).
    acceleration: [Option<Vector3<f64>>; PREDICTORS],
}

impl Report {
    /// The centre predictor `p` put at `t` from this report.
    fn predict(&self, p: usize, t: f64) -> Vector3<f64> {
        let dt = t - self.stamp_s;
        let a = self.acceleration[p].unwrap_or_else(Vector3::zeros);
        self.position + self.velocity * dt + a * (0.5 * dt * dt)
    }
}

/// One obstacle's reports and its predictors' envelopes.
#[derive(Debug, Clone)]
struct Track {
    id: u32,
    /// Newest last; at most `max(L, SMOOTHING_REPORTS) + 1`.
    reports: VecDeque<Report>,
    /// `ô_{i,j}` per predictor (index `j − 1`).
    envelope: [Vec<f64>; PREDICTORS],
    /// The predictor in force.
    chosen: usize,
}

impl Track {
    fn new(id: u32, lags: usize) -> Self {
        Self {
            id,
            reports: VecDeque::with_capacity(lags.max(SMOOTHING_REPORTS) + 2),
            envelope: std::array::from_fn(|_| vec![0.0; lags]),
            chosen: REPORTED_VELOCITY,
        }
    }

    /// Measures every predictor against `now`, then keeps `now` with the accelerations each
    /// predictor takes from it.
    fn observe(&mut self, now: &ObstacleEstimate, stamp_s: f64, sample_time_s: f64) {
        let position = Vector3::from(now.position);
        let velocity = Vector3::from(now.velocity);
        let lags = self.envelope[0].len();
        for then in &self.reports {
            let j = ((stamp_s - then.stamp_s) / sample_time_s).round();
            if !(j >= 1.0 && j as usize <= lags) {
                continue;
            }
            let j = j as usize;
            for (p, envelope) in self.envelope.iter_mut().enumerate() {
                if then.acceleration[p].is_none() {
                    continue;
                }
                let e = (position - then.predict(p, stamp_s)).norm();
                if e.is_finite() {
                    envelope[j - 1] = envelope[j - 1].max(e);
                }
            }
        }
        let mut acceleration = [Some(Vector3::zeros()); PREDICTORS];
        acceleration[RECENT_ACCELERATION] = self.recent_acceleration(stamp_s, &velocity);
        acceleration[SMOOTHED_ACCELERATION] = self.smoothed_acceleration(stamp_s, &velocity);
        if self.reports.len() > lags.max(SMOOTHING_REPORTS) {
            self.reports.pop_front();
        }
        self.reports.push_back(Report {
            stamp_s,
            position,
            velocity,
            acceleration,
        });
    }

    /// The derivative at `t2` of the parabola through the last two kept velocities and `v2`
    /// (the chord's slope when one is kept, none when none is).
    fn recent_acceleration(&self, t2: f64, v2: &Vector3<f64>) -> Option<Vector3<f64>> {
        let mut last = self.reports.iter().rev();
        let r1 = last.next()?;
        let h2 = t2 - r1.stamp_s;
        let Some(r0) = last.next() else {
            return Some((v2 - r1.velocity) / h2);
        };
        let h1 = r1.stamp_s - r0.stamp_s;
        let h = h1 + h2;
        Some(
            r0.velocity * (h2 / (h1 * h)) - r1.velocity * (h / (h1 * h2))
                + v2 * ((2.0 * h2 + h1) / (h2 * h)),
        )
    }

    /// The least-squares slope of the last `SMOOTHING_REPORTS` velocities, `v2` at `t2` the
    /// newest (none when fewer than three are known).
    fn smoothed_acceleration(&self, t2: f64, v2: &Vector3<f64>) -> Option<Vector3<f64>> {
        let kept = self.reports.len().min(SMOOTHING_REPORTS - 1);
        if kept < 2 {
            return None;
        }
        let points = || {
            self.reports
                .iter()
                .skip(self.reports.len() - kept)
                .map(|r| (r.stamp_s - t2, r.velocity))
                .chain(std::iter::once((0.0, *v2)))
        };
        let count = (kept + 1) as f64;
        let (t_sum, v_sum) =
            points().fold((0.0, Vector3::zeros()), |(ts, vs), (t, v)| (ts + t, vs + v));
        let (t_mean, v_mean) = (t_sum / count, v_sum / count);
        let (mut stt, mut stv) = (0.0, Vector3::zeros());
        for (t, v) in points() {
            stt += (t - t_mean) * (t - t_mean);
            stv += (v - v_mean) * (t - t_mean);
        }
        Some(stv / stt)
    }

    /// Hands the obstacle to a predictor whose summed envelope is well below the one in force.
    fn choose(&mut self, prediction: ObstaclePrediction) {
        if prediction == ObstaclePrediction::ConstantVelocity {
            self.chosen = REPORTED_VELOCITY;
            return;
        }
        let sums = self.envelope.each_ref().map(|e| e.iter().sum::<f64>());
        let best = (0..PREDICTORS)
            .min_by(|&a, &b| sums[a].total_cmp(&sums[b]))
            .unwrap_or(REPORTED_VELOCITY);
        let negligible = NEGLIGIBLE_MISS_M * self.envelope[0].len() as f64;
        if sums[best] + negligible < SWITCH_RATIO * sums[self.chosen] {
            self.chosen = best;
        }
    }
}

/// The obstacles' predictions and their margins.
#[derive(Debug, Clone)]
pub(crate) struct ObstacleMotion {
    prediction: ObstaclePrediction,
    lags: usize,
    decay: f64,
    sample_time_s: f64,
    tracks: Vec<Track>,
}

impl ObstacleMotion {
    /// No reports yet; envelopes over `lags` ticks of `sample_time_s`, decaying by `decay` per
    /// tick.
    pub(crate) fn new(
        prediction: ObstaclePrediction,
        lags: usize,
        decay: f64,
        sample_time_s: f64,
    ) -> Self {
        Self {
            prediction,
            lags,
            decay,
            sample_time_s,
            tracks: Vec::new(),
        }
    }

    /// Forgets every obstacle.
    pub(crate) fn reset(&mut self) {
        self.tracks.clear();
    }

    /// Takes this tick's reports at `time_s`: decays the envelopes, measures each predictor
    /// against the new reports, and writes into `predicted` every obstacle stamped and with
    /// the acceleration of its predictor in force (an unusable report passes as it came, for
    /// the tick to count and skip; a report repeated with its old stamp is not measured
    /// again).
    pub(crate) fn update(
        &mut self,
        time_s: f64,
        obstacles: &[ObstacleEstimate],
        predicted: &mut Vec<ObstacleEstimate>,
    ) {
        for track in &mut self.tracks {
            for envelope in &mut track.envelope {
                envelope.iter_mut().for_each(|e| *e *= self.decay);
            }
        }
        predicted.clear();
        for o in obstacles {
            if !o.is_valid() {
                predicted.push(*o);
                continue;
            }
            let stamp_s = o.stamp_s.unwrap_or(time_s);
            let slot = match self.tracks.iter().position(|t| t.id == o.id) {
                Some(slot) => slot,
                None => {
                    self.tracks.push(Track::new(o.id, self.lags));
                    self.tracks.len() - 1
                }
            };
            let track = &mut self.tracks[slot];
            if track
                .reports
                .back()
                .is_some_and(|r| stamp_s < r.stamp_s - SAME_STAMP_S)
            {
                // Reports back in time: the source restarted; what it said before is void.
                track.reports.clear();
            }
            let repeated = track
                .reports
                .back()
                .is_some_and(|r| (stamp_s - r.stamp_s).abs() < SAME_STAMP_S);
            if !repeated {
                track.observe(o, stamp_s, self.sample_time_s);
                track.choose(self.prediction);
            }
            let acceleration = track
                .reports
                .back()
                .and_then(|r| r.acceleration[track.chosen])
                .unwrap_or_else(Vector3::zeros);
            predicted.push(ObstacleEstimate {
                stamp_s: Some(stamp_s),
                acceleration: acceleration.into(),
                ..*o
            });
        }
        // Only obstacles still reported keep a track: a source that hands out new ids (a
        // tracker re-detecting) must not grow the list over a long flight.
        self.tracks
            .retain(|t| obstacles.iter().any(|o| o.id == t.id && o.is_valid()));
    }

    /// `m_{i,k}` of the obstacle with `id` (0 for one not seen before).
    pub(crate) fn margin(&self, id: u32, k: usize) -> f64 {
        let Some(track) = self.tracks.iter().find(|t| t.id == id) else {
            return 0.0;
        };
        let envelope = &track.envelope[track.chosen];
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

    /// How many of the obstacles are predicted with an acceleration.
    #[cfg(test)]
    fn accelerating(&self) -> usize {
        self.tracks
            .iter()
            .filter(|t| t.chosen != REPORTED_VELOCITY)
            .count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report(id: u32, t: f64, position: [f64; 3], velocity: [f64; 3]) -> ObstacleEstimate {
        ObstacleEstimate {
            id,
            position,
            velocity,
            acceleration: [0.0; 3],
            radius: 0.2,
            stamp_s: Some(t),
        }
    }

    /// Feeds `ticks` reports of `motion(t) -> (position, velocity)` at 10 Hz.
    fn fly(
        m: &mut ObstacleMotion,
        ticks: usize,
        mut motion: impl FnMut(f64) -> ([f64; 3], [f64; 3]),
    ) -> Vec<ObstacleEstimate> {
        let mut predicted = Vec::new();
        for i in 0..ticks {
            let t = i as f64 * 0.1;
            let (p, v) = motion(t);
            m.update(t, &[report(3, t, p, v)], &mut predicted);
        }
        predicted
    }

    fn sinusoid(t: f64) -> ([f64; 3], [f64; 3]) {
        // v = 0.5 cos(0.3 t) along x.
        let (a, w) = (0.5, 0.3);
        (
            [a / w * (w * t).sin(), 1.0, 2.0],
            [a * (w * t).cos(), 0.0, 0.0],
        )
    }

    #[test]
    fn an_obstacle_that_moves_as_reported_keeps_its_velocity_and_gets_no_margin() {
        let mut m = ObstacleMotion::new(ObstaclePrediction::Adaptive, 20, 0.999, 0.1);
        let predicted = fly(&mut m, 60, |t| ([0.3 * t, -0.2 * t, 5.0], [0.3, -0.2, 0.0]));
        assert_eq!(predicted[0].acceleration, [0.0; 3]);
        assert_eq!(m.accelerating(), 0);
        assert!(m.margin(3, 20) < 1e-12, "{}", m.margin(3, 20));
    }

    #[test]
    fn an_oscillating_obstacle_is_predicted_with_its_acceleration_and_a_smaller_margin() {
        let mut adaptive = ObstacleMotion::new(ObstaclePrediction::Adaptive, 20, 0.999, 0.1);
        let mut paper = ObstacleMotion::new(ObstaclePrediction::ConstantVelocity, 20, 0.999, 0.1);
        let predicted = fly(&mut adaptive, 200, sinusoid);
        fly(&mut paper, 200, sinusoid);
        assert_eq!(adaptive.accelerating(), 1);
        // a = −a ω sin(ω t) at the last report.
        let t = 19.9_f64;
        let expected = -0.5 * 0.3 * (0.3 * t).sin();
        assert!(
            (predicted[0].acceleration[0] - expected).abs() < 1e-3,
            "{:?} against {expected}",
            predicted[0].acceleration
        );
        let (with, without) = (adaptive.margin(3, 20), paper.margin(3, 20));
        // Constant velocity misses by up to ½ a ω t² = 0.3 m at 2 s; with the acceleration the
        // miss is of third order, a ω² t³ / 6 ≤ 0.06 m.
        assert!(without > 0.25, "constant velocity's margin {without}");
        assert!(with < 0.07, "the acceleration's margin {with}");
    }

    #[test]
    fn noisy_velocities_are_not_differentiated_into_a_wild_acceleration() {
        // A constant-velocity mover whose velocity reports carry ±0.01 m/s of noise: the recent
        // acceleration amplifies it (≈ 0.3 m/s², 0.6 m over 2 s); the prediction in force must
        // miss no more than the reported velocity's does.
        let mut adaptive = ObstacleMotion::new(ObstaclePrediction::Adaptive, 20, 0.999, 0.1);
        let mut paper = ObstacleMotion::new(ObstaclePrediction::ConstantVelocity, 20, 0.999, 0.1);
        let mut state = 12345_u64;
        let mut noise = move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.02
        };
        let motions: Vec<_> = (0..300)
            .map(|i| {
                let t = i as f64 * 0.1;
                ([0.4 * t, 0.0, 3.0], [0.4 + noise(), noise(), noise()])
            })
            .collect();
        let mut i = 0;
        fly(&mut adaptive, 300, |_| {
            i += 1;
            motions[i - 1]
        });
        let mut i = 0;
        fly(&mut paper, 300, |_| {
            i += 1;
            motions[i - 1]
        });
        assert!(
            adaptive.margin(3, 20) <= paper.margin(3, 20) + 1e-12,
            "{} against constant velocity's {}",
            adaptive.margin(3, 20),
            paper.margin(3, 20)
        );
    }

    #[test]
    fn a_repeated_report_is_not_measured_again_and_a_vanished_obstacle_is_forgotten() {
        let mut m = ObstacleMotion::new(ObstaclePrediction::Adaptive, 20, 1.0, 0.1);
        let mut predicted = Vec::new();
        for i in 0..30 {
            let t = i as f64 * 0.1;
            // The source re-sends its report of t = 0 every tick, and the obstacle moves.
            m.update(
                t,
                &[report(4, 0.0, [0.0; 3], [1.0, 0.0, 0.0])],
                &mut predicted,
            );
        }
        assert!(m.margin(4, 20) < 1e-12);
        assert_eq!(predicted[0].stamp_s, Some(0.0));
        m.update(3.0, &[], &mut predicted);
        assert!(predicted.is_empty());
        assert_eq!(m.tracks.len(), 0);
    }

    #[test]
    fn reported_at_constant_velocity_an_accelerating_obstacle_gets_room_growing_with_the_square_of_the_time()
     {
        let mut m = ObstacleMotion::new(ObstaclePrediction::ConstantVelocity, 5, 0.999, 0.1);
        let mut adaptive = ObstacleMotion::new(ObstaclePrediction::Adaptive, 5, 0.999, 0.1);
        let mut predicted = Vec::new();
        // Obstacle 7 accelerates at 1 m/s² along x; obstacle 8 moves exactly as reported.
        for tick in 0..10 {
            let t = tick as f64 * 0.1;
            let obstacles = [
                report(7, t, [0.5 * t * t, 0.0, 0.0], [t, 0.0, 0.0]),
                report(8, t, [0.3 * t, 5.0, 0.0], [0.3, 0.0, 0.0]),
            ];
            m.update(t, &obstacles, &mut predicted);
            adaptive.update(t, &obstacles, &mut predicted);
        }
        // One tick of extrapolation misses by a t_s² / 2 = 0.005 m; five ticks by 0.125 m;
        // beyond the lags the room grows as the square of the time.
        for (k, miss) in [(1, 0.005), (5, 0.125), (10, 0.5)] {
            assert!(
                (m.margin(7, k) - miss).abs() < 1e-9,
                "{k}: {}",
                m.margin(7, k)
            );
        }
        assert!(m.margin(8, 20).abs() < 1e-12);
        assert_eq!(m.margin(9, 3), 0.0);
        // Predicted with its acceleration, the same obstacle is met exactly.
        assert_eq!(adaptive.accelerating(), 1);
        assert!(predicted[0].acceleration[0] - 1.0 < 1e-9);
        // An obstacle no longer reported is forgotten.
        m.update(1.0, &[], &mut predicted);
        assert_eq!(m.margin(7, 5), 0.0);
    }
}
