//! Obstacles as the controller sees them, their prediction over the horizon, the choice of
//! which ones get the QP's fixed number of slots, and the constraints they make.
//!
//! For the obstacle in slot `j` with predicted centre `cⱼ(tₖ)` and required distance
//! `rⱼ = radius + r_safe + margin`, stage `k` (1..N) carries the soft constraint
//! `‖pₖ − cⱼ(tₖ)‖ ≥ rⱼ − sₖⱼ`, `sₖⱼ ≥ 0`. [`ObstacleConstraints`] holds the chosen slots and
//! their predicted centres for one tick, and is the one place that measures `‖pₖ − cⱼ(tₖ)‖`:
//! for the linearised QP rows, the initial slacks, the merit function's shortfalls and the
//! primal residual alike.

use crate::ocp_qp::SoftRow;
use hexa_model::State;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// An obstacle measured at time `stamp_s`: a sphere of `radius` moving with `velocity`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleEstimate {
    /// Identifier (stable across ticks).
    #[serde(default)]
    pub id: u32,
    /// Centre at `stamp_s` \[m\].
    pub position: [f64; 3],
    /// Velocity \[m/s\]; the controller extrapolates it over the horizon.
    #[serde(default)]
    pub velocity: [f64; 3],
    /// Radius `r_i` \[m\].
    #[serde(default)]
    pub radius: f64,
    /// Time the position refers to \[s\]; defaults to the tick's time.
    #[serde(default)]
    pub stamp_s: Option<f64>,
}

impl ObstacleEstimate {
    /// Predicted centre at time `t`, by constant-velocity extrapolation from `stamp_s`
    /// (`now` when no stamp is set).
    pub fn predict(&self, t: f64, now: f64) -> Vector3<f64> {
        let dt = t - self.stamp_s.unwrap_or(now);
        Vector3::from(self.position) + Vector3::from(self.velocity) * dt
    }

    /// True when every number is finite and the radius is not negative.
    pub fn is_valid(&self) -> bool {
        self.position
            .iter()
            .chain(&self.velocity)
            .chain([&self.radius])
            .all(|v| v.is_finite())
            && self.radius >= 0.0
            && self.stamp_s.is_none_or(f64::is_finite)
    }
}

/// Fills `chosen` with the indices of the (at most `slots`) obstacles that come closest to the
/// predicted positions `path[k]` at times `times[k]`, nearest first. Invalid obstacles are
/// skipped. `scratch` is reused to avoid allocation.
pub fn select_nearest(
    obstacles: &[ObstacleEstimate],
    path: &[Vector3<f64>],
    times: &[f64],
    now: f64,
    slots: usize,
    scratch: &mut Vec<(f64, usize)>,
    chosen: &mut Vec<usize>,
) {
    scratch.clear();
    chosen.clear();
    for (i, o) in obstacles.iter().enumerate() {
        if !o.is_valid() {
            continue;
        }
        let clearance = path
            .iter()
            .zip(times)
            .map(|(p, &t)| (p - o.predict(t, now)).norm() - o.radius)
            .fold(f64::INFINITY, f64::min);
        scratch.push((clearance, i));
    }
    scratch.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    chosen.extend(scratch.iter().take(slots).map(|&(_, i)| i));
}

/// The position `p = x[0..3]` of a state.
fn position(x: &State) -> Vector3<f64> {
    x.fixed_rows::<3>(0).into_owned()
}

/// The obstacle constraints of one tick: which obstacles hold the slots, their required
/// distances and predicted centres at the horizon's sample times. Built once, refilled every
/// tick without allocating.
#[derive(Debug, Clone)]
pub(crate) struct ObstacleConstraints {
    slots: usize,
    chosen: Vec<usize>,
    required: Vec<f64>,
    centres: Vec<Vec<Vector3<f64>>>,
    // Scratch for the choice.
    path: Vec<Vector3<f64>>,
    times: Vec<f64>,
    scratch: Vec<(f64, usize)>,
}

impl ObstacleConstraints {
    /// Room for `slots` obstacles over a horizon of `n` samples.
    pub(crate) fn new(n: usize, slots: usize) -> Self {
        Self {
            slots,
            chosen: Vec::with_capacity(slots),
            required: vec![0.0; slots],
            centres: vec![vec![Vector3::zeros(); n + 1]; slots],
            path: vec![Vector3::zeros(); n + 1],
            times: vec![0.0; n + 1],
            scratch: Vec::new(),
        }
    }

    /// Picks the obstacles nearest to the guessed path `guess` (states at `time_s + k t_s`)
    /// for the slots and predicts their centres over the horizon; `required(radius)` is the
    /// planned clearance from an obstacle of that radius.
    pub(crate) fn choose(
        &mut self,
        obstacles: &[ObstacleEstimate],
        guess: &[State],
        time_s: f64,
        sample_time_s: f64,
        required: impl Fn(f64) -> f64,
    ) {
        let n = guess.len() - 1;
        for k in 0..=n {
            self.times[k] = time_s + k as f64 * sample_time_s;
            self.path[k] = position(&guess[k]);
        }
        select_nearest(
            obstacles,
            &self.path[1..],
            &self.times[1..],
            time_s,
            self.slots,
            &mut self.scratch,
            &mut self.chosen,
        );
        for (slot, &i) in self.chosen.iter().enumerate() {
            let o = &obstacles[i];
            self.required[slot] = required(o.radius);
            for k in 0..=n {
                self.centres[slot][k] = o.predict(self.times[k], time_s);
            }
        }
    }

    /// Obstacles holding a slot.
    pub(crate) fn len(&self) -> usize {
        self.chosen.len()
    }

    /// `pₖ − cⱼ(tₖ)` for the state `x` at stage `k`.
    fn offset(&self, j: usize, k: usize, x: &State) -> Vector3<f64> {
        position(x) - self.centres[j][k]
    }

    /// The QP's soft rows at the states `x` ([`SoftRow::linearised_distance`]); unused slots
    /// get an always-satisfied row.
    pub(crate) fn linearised_rows(&self, x: &[State], soft: &mut [Vec<SoftRow>]) {
        for k in 1..x.len() {
            let p = position(&x[k]);
            for j in 0..self.slots {
                soft[k - 1][j] = if j < self.chosen.len() {
                    SoftRow::linearised_distance(&p, &self.centres[j][k], self.required[j])
                } else {
                    SoftRow::inactive()
                };
            }
        }
    }

    /// The smallest slacks with which the states `x` meet every row: `max(0, r − ‖p − c‖)`.
    pub(crate) fn initial_slacks(&self, x: &[State], s: &mut [Vec<f64>]) {
        for k in 1..x.len() {
            for j in 0..self.slots {
                s[k - 1][j] = if j < self.chosen.len() {
                    (self.required[j] - self.offset(j, k, &x[k]).norm()).max(0.0)
                } else {
                    0.0
                };
            }
        }
    }

    /// `max(0, r − ‖p − c‖ − s)` over stages and slots: how far `(x, s)` is from meeting the
    /// soft constraints.
    pub(crate) fn shortfall_beyond_slack(&self, x: &[State], s: &[Vec<f64>]) -> f64 {
        let mut worst: f64 = 0.0;
        for k in 1..x.len() {
            for j in 0..self.chosen.len() {
                let dist = self.offset(j, k, &x[k]).norm();
                worst = worst.max(self.required[j] - dist - s[k - 1][j]);
            }
        }
        worst
    }

    /// `total + Σₖⱼ max(0, r − ‖p − c‖ − s) + max(0, −s)`, summed onto `total` stage by stage
    /// (the merit function's constraint violation).
    pub(crate) fn add_violation(&self, x: &[State], s: &[Vec<f64>], mut total: f64) -> f64 {
        for k in 1..x.len() {
            for j in 0..self.chosen.len() {
                let sk = s[k - 1][j];
                let dist = self.offset(j, k, &x[k]).norm();
                total += (self.required[j] - dist - sk).max(0.0) + (-sk).max(0.0);
            }
        }
        total
    }
}
