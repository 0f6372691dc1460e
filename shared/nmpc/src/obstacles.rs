//! Obstacles as the controller sees them, their prediction over the horizon, the choice of
//! which ones get the QP's fixed number of slots, and the constraints they make.
//!
//! For the obstacle in slot `j` with predicted centre `cⱼ(tₖ)` and required distance
//! `rⱼₖ = Rⱼₖ + σ(Rⱼₖ, Lⱼₖ) + βⱼₖ`, `Rⱼₖ = radius + r_safe + mₖ` (`mₖ` the stage's margin,
//! see [`margin`](crate::margin)), stage `k` (1..N) carries the soft constraint
//! `‖pₖ − cⱼ(tₖ)‖ ≥ rⱼₖ − sₖⱼ`, `sₖⱼ ≥ 0`. The chord term `σ(R, L) = R − √(R² − L²/4)` is
//! how far a straight segment of length `L` between two points at distance `R` from the
//! centre dips inside: `Lⱼₖ` is the longer of the two segments of the relative path
//! `qₖ = pₖ − cⱼ(tₖ)` that meet at stage `k`. The bow term `βⱼₖ = maxᵢ ‖qᵢ₊₁ − 2qᵢ + qᵢ₋₁‖ / 8`
//! (`i = k−1..k+1`) is how far the motion between two samples strays from their chord (the
//! parabola through three samples, a path that accelerates). Both are taken from the path the
//! slots were chosen on, so the motion between samples cannot cut through the sphere either.
//! [`ObstacleConstraints`] holds the chosen slots and
//! their predicted centres for one tick, and is the one place that measures `‖pₖ − cⱼ(tₖ)‖`:
//! for the linearised QP rows, the initial slacks, the merit function's shortfalls and the
//! primal residual alike.

use crate::ocp_qp::SoftRow;
use hexa_model::State;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// An obstacle measured at time `stamp_s`: a sphere of `radius` moving with `velocity` (and,
/// as the controller predicts it, `acceleration`).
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
    /// Acceleration \[m/s²\] assumed over the horizon: 0 as reported; the controller sets it
    /// from the obstacle's reports ([`obstacle_motion`](crate::obstacle_motion)).
    #[serde(default)]
    pub acceleration: [f64; 3],
    /// Radius `r_i` \[m\].
    #[serde(default)]
    pub radius: f64,
    /// Time the position refers to \[s\]; defaults to the tick's time.
    #[serde(default)]
    pub stamp_s: Option<f64>,
}

impl ObstacleEstimate {
    /// Predicted centre at time `t`, extrapolated from `stamp_s` (`now` when no stamp is set)
    /// at the velocity and acceleration: `p + v Δt + ½ a Δt²`.
    pub fn predict(&self, t: f64, now: f64) -> Vector3<f64> {
        let dt = t - self.stamp_s.unwrap_or(now);
        Vector3::from(self.position)
            + Vector3::from(self.velocity) * dt
            + Vector3::from(self.acceleration) * (0.5 * dt * dt)
    }

    /// True when every number is finite and within the working range, and the radius is not
    /// negative ([`check`](Self::check) says which is not).
    pub fn is_valid(&self) -> bool {
        self.check().is_ok()
    }

    /// The first field that makes the obstacle unusable.
    pub fn check(&self) -> Result<(), ObstacleError> {
        let range = crate::controller::WORKING_RANGE;
        let bad = |v: &f64| !(v.is_finite() && v.abs() <= range);
        if let Some(i) = self.position.iter().position(bad) {
            return Err(ObstacleError::new("position", i, self.position[i]));
        }
        if let Some(i) = self.velocity.iter().position(bad) {
            return Err(ObstacleError::new("velocity", i, self.velocity[i]));
        }
        if let Some(i) = self.acceleration.iter().position(bad) {
            return Err(ObstacleError::new("acceleration", i, self.acceleration[i]));
        }
        if bad(&self.radius) || self.radius < 0.0 {
            return Err(ObstacleError::new("radius", 0, self.radius));
        }
        if let Some(t) = self.stamp_s.filter(|t| !t.is_finite()) {
            return Err(ObstacleError::new("stamp_s", 0, t));
        }
        Ok(())
    }
}

/// Why an obstacle cannot be used: the field (and component) and its value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObstacleError {
    /// `position`, `velocity`, `acceleration`, `radius` or `stamp_s`.
    pub field: &'static str,
    /// The component of a vector field.
    pub index: usize,
    /// The value refused.
    pub value: f64,
}

impl ObstacleError {
    fn new(field: &'static str, index: usize, value: f64) -> Self {
        Self {
            field,
            index,
            value,
        }
    }
}

impl std::fmt::Display for ObstacleError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (component, requirement) = match self.field {
            "radius" => (String::new(), "must be finite and ≥ 0"),
            "stamp_s" => (String::new(), "must be finite"),
            _ => (
                format!("[{}]", self.index),
                "must be finite and within ±1e6",
            ),
        };
        write!(
            f,
            "{}{component} = {}: {requirement}",
            self.field, self.value
        )
    }
}

impl std::error::Error for ObstacleError {}

/// A mover whose future is announced instead of extrapolated — another vehicle's plan: its
/// centre at `start_s + i dt_s` is `positions[i]`. Between points the centre moves on the
/// straight segment; before the first it is at the first, and after the last it stays at the
/// last (a vehicle whose plan has run out is taken to hover where the plan ended).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObstaclePath<'a> {
    /// Radius `r_i` \[m\] (the vehicle's own; the planner adds `r_safe` and its margin).
    pub radius: f64,
    /// Time of the first point \[s\].
    pub start_s: f64,
    /// Time between points \[s\].
    pub dt_s: f64,
    /// The centres \[m\].
    pub positions: &'a [[f64; 3]],
}

impl ObstaclePath<'_> {
    /// The centre at time `t`.
    pub fn centre(&self, t: f64) -> Vector3<f64> {
        let Some(last) = self.positions.last() else {
            return Vector3::zeros();
        };
        let u = (t - self.start_s) / self.dt_s;
        if u.is_nan() || u <= 0.0 {
            return Vector3::from(self.positions[0]);
        }
        let i = u.floor() as usize;
        if i + 1 >= self.positions.len() {
            return Vector3::from(*last);
        }
        let (a, b) = (
            Vector3::from(self.positions[i]),
            Vector3::from(self.positions[i + 1]),
        );
        a + (b - a) * (u - i as f64)
    }

    /// The first field that makes the path unusable (`path.positions`, `path.dt_s`,
    /// `path.radius`, `path.start_s`).
    pub fn check(&self) -> Result<(), ObstacleError> {
        let range = crate::controller::WORKING_RANGE;
        let bad = |v: &f64| !(v.is_finite() && v.abs() <= range);
        if self.positions.is_empty() {
            return Err(ObstacleError::new("path.positions", 0, 0.0));
        }
        for p in self.positions {
            if let Some(i) = p.iter().position(bad) {
                return Err(ObstacleError::new("path.positions", i, p[i]));
            }
        }
        if bad(&self.dt_s) || self.dt_s <= 0.0 {
            return Err(ObstacleError::new("path.dt_s", 0, self.dt_s));
        }
        if bad(&self.radius) || self.radius < 0.0 {
            return Err(ObstacleError::new("path.radius", 0, self.radius));
        }
        if bad(&self.start_s) {
            return Err(ObstacleError::new("path.start_s", 0, self.start_s));
        }
        Ok(())
    }
}

/// An obstacle as one tick sees it: its radius and its predicted centre at each of the
/// horizon's sample times (index `k`, 0..=N), whether reported (extrapolated) or announced (a
/// path).
#[derive(Debug, Clone)]
pub(crate) struct Sphere {
    /// The id of a reported obstacle, whose prediction residuals give it a margin of its own;
    /// `None` for a path.
    pub track: Option<u32>,
    pub radius: f64,
    pub centres: Vec<Vector3<f64>>,
}

/// Refills `spheres` with the usable `obstacles` and `paths` predicted at `time_s + k t_s`,
/// `k = 0..=n` (reusing the allocations); the unusable ones are left out.
pub(crate) fn predict_spheres(
    spheres: &mut Vec<Sphere>,
    obstacles: &[ObstacleEstimate],
    paths: &[ObstaclePath<'_>],
    time_s: f64,
    sample_time_s: f64,
    n: usize,
) {
    let times = (0..=n).map(|k| time_s + k as f64 * sample_time_s);
    let mut used = 0;
    for o in obstacles.iter().filter(|o| o.is_valid()) {
        let centres = reuse(spheres, &mut used, Some(o.id), o.radius);
        centres.extend(times.clone().map(|t| o.predict(t, time_s)));
    }
    for p in paths.iter().filter(|p| p.check().is_ok()) {
        let centres = reuse(spheres, &mut used, None, p.radius);
        centres.extend(times.clone().map(|t| p.centre(t)));
    }
    spheres.truncate(used);
}

/// How far another vehicle's centre is displaced to the left of the relative motion, and its
/// radius grown, so that the cheaper way past it is on the right \[m\].
pub const KEEP_RIGHT_M: f64 = 0.1;

/// Vehicles are passed on the right: each path sphere's centre at stage `k` is moved
/// [`KEEP_RIGHT_M`] to the left of the relative motion there (`ẑ × t`, `t` the direction of
/// `(pₖ₊₁ − cₖ₊₁) − (pₖ₋₁ − cₖ₋₁)` along the path `x`, horizontal) and its radius grown by as
/// much. The grown sphere holds the true one, so nothing is given up; a pass on the left costs
/// `2 KEEP_RIGHT_M` more room than one on the right, and a head-on pair — two vehicles whose
/// problems mirror each other, where the side is otherwise left to rounding and the model's
/// drift — both turn to their own right.
pub(crate) fn keep_right_of_paths(spheres: &mut [Sphere], x: &[State]) {
    let n = x.len() - 1;
    for sphere in spheres.iter_mut().filter(|s| s.track.is_none()) {
        let relative: Vec<Vector3<f64>> = (0..=n)
            .map(|k| position(&x[k]) - sphere.centres[k])
            .collect();
        let mut left = Vector3::zeros();
        for k in 0..=n {
            let ahead = relative[(k + 1).min(n)] - relative[k.saturating_sub(1)];
            // Where the relative motion is vertical or nil, the last direction holds.
            if let Some(l) = Vector3::z().cross(&ahead).try_normalize(1e-9) {
                left = l;
            }
            sphere.centres[k] += left * KEEP_RIGHT_M;
        }
        sphere.radius += KEEP_RIGHT_M;
    }
}

/// The next sphere of `spheres` (one more when all `used`), set to `track` and `radius`; its
/// centres emptied, to be filled.
fn reuse<'s>(
    spheres: &'s mut Vec<Sphere>,
    used: &mut usize,
    track: Option<u32>,
    radius: f64,
) -> &'s mut Vec<Vector3<f64>> {
    if *used == spheres.len() {
        spheres.push(Sphere {
            track,
            radius,
            centres: Vec::new(),
        });
    }
    let sphere = &mut spheres[*used];
    *used += 1;
    sphere.track = track;
    sphere.radius = radius;
    sphere.centres.clear();
    &mut sphere.centres
}

/// Fills `chosen` with the indices of the (at most `slots`) spheres that come closest to the
/// positions `path[k]` (stage `k`, 1..=N; `path[0]` is not looked at), nearest first.
/// `scratch` holds every sphere's clearance, nearest first.
fn select_nearest(
    spheres: &[Sphere],
    path: &[Vector3<f64>],
    slots: usize,
    scratch: &mut Vec<(f64, usize)>,
    chosen: &mut Vec<usize>,
) {
    scratch.clear();
    chosen.clear();
    for (i, o) in spheres.iter().enumerate() {
        let clearance = path
            .iter()
            .zip(&o.centres)
            .skip(1)
            .map(|(p, c)| (p - c).norm() - o.radius)
            .fold(f64::INFINITY, f64::min);
        scratch.push((clearance, i));
    }
    scratch.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    chosen.extend(scratch.iter().take(slots).map(|&(_, i)| i));
}

/// `R − √(R² − h²)`: how far inside a sphere of radius `R` the middle of a chord of half
/// length `h` lies (`R` when the chord is longer than the diameter).
fn chord_dip(r: f64, half: f64) -> f64 {
    if r <= 0.0 {
        0.0
    } else if half >= r {
        r
    } else {
        r - (r * r - half * half).sqrt()
    }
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
    /// Add the chord term to the required distances.
    between_samples: bool,
    chosen: Vec<usize>,
    /// `rⱼₖ`, index `[j][k]`.
    required: Vec<Vec<f64>>,
    centres: Vec<Vec<Vector3<f64>>>,
    /// The slots' obstacles before the last change.
    previous: Vec<usize>,
    unslotted_shortfall: f64,
    // Scratch for the choice.
    nearest: Vec<usize>,
    arranged: Vec<Option<usize>>,
    path: Vec<Vector3<f64>>,
    scratch: Vec<(f64, usize)>,
}

impl ObstacleConstraints {
    /// Room for `slots` obstacles over a horizon of `n` samples; `between_samples` adds the
    /// chord term to the required distances.
    pub(crate) fn new(n: usize, slots: usize, between_samples: bool) -> Self {
        Self {
            slots,
            between_samples,
            chosen: Vec::with_capacity(slots),
            required: vec![vec![0.0; n + 1]; slots],
            centres: vec![vec![Vector3::zeros(); n + 1]; slots],
            previous: Vec::with_capacity(slots),
            unslotted_shortfall: 0.0,
            nearest: Vec::with_capacity(slots),
            arranged: Vec::with_capacity(slots),
            path: vec![Vector3::zeros(); n + 1],
            scratch: Vec::new(),
        }
    }

    /// Gives the slots to the spheres nearest to the path `x` (states at the spheres' sample
    /// times) and takes their centres over the horizon; `required(sphere, k)`
    /// is the planned clearance `R` from that obstacle at stage `k`, to which the chord term
    /// is added. Called at the warm start and
    /// again at every SQP iterate, so the slots follow the plan as it moves: an obstacle that
    /// keeps a slot keeps its slot number (its slacks and multipliers stay meaningful), a
    /// newcomer takes a freed one. Returns true when the set of obstacles changed. Also
    /// measures the largest shortfall of the obstacles left without a slot
    /// ([`unslotted_shortfall`](Self::unslotted_shortfall)).
    pub(crate) fn choose(
        &mut self,
        spheres: &[Sphere],
        x: &[State],
        required: impl Fn(&Sphere, usize) -> f64,
    ) -> bool {
        let n = x.len() - 1;
        for k in 0..=n {
            self.path[k] = position(&x[k]);
        }
        select_nearest(
            spheres,
            &self.path,
            self.slots,
            &mut self.scratch,
            &mut self.nearest,
        );
        self.unslotted_shortfall = 0.0;
        for &(_, i) in self.scratch.iter().skip(self.slots) {
            let o = &spheres[i];
            for k in 1..=n {
                let dist = (self.path[k] - o.centres[k]).norm();
                let short = required(o, k) - dist;
                self.unslotted_shortfall = self.unslotted_shortfall.max(short);
            }
        }
        let changed = self.nearest.len() != self.chosen.len()
            || self.nearest.iter().any(|i| !self.chosen.contains(i));
        if !changed {
            return false;
        }
        self.previous.clone_from(&self.chosen);
        let count = self.nearest.len();
        self.arranged.clear();
        self.arranged.resize(count, None);
        // Obstacles that stay keep their slot while it exists; the rest fill the gaps,
        // nearest first.
        for (slot, old) in self.previous.iter().enumerate() {
            if slot < count && self.nearest.contains(old) {
                self.arranged[slot] = Some(*old);
            }
        }
        for &i in &self.nearest {
            if !self.arranged.contains(&Some(i))
                && let Some(gap) = self.arranged.iter_mut().find(|e| e.is_none())
            {
                *gap = Some(i);
            }
        }
        self.chosen.clear();
        self.chosen.extend(self.arranged.iter().flatten());
        // A slot's centres and required distances are fixed while its obstacle keeps it, so
        // the problem does not move under the SQP; the chord term comes from the path the
        // obstacle got its slot on.
        for (slot, &i) in self.chosen.iter().enumerate() {
            if self.previous.get(slot) == Some(&i) {
                continue;
            }
            let o = &spheres[i];
            self.centres[slot].copy_from_slice(&o.centres);
            let relative = |k: usize| self.path[k] - self.centres[slot][k];
            for k in 1..=n {
                let before = (relative(k) - relative(k - 1)).norm();
                let after = if k < n {
                    (relative(k + 1) - relative(k)).norm()
                } else {
                    0.0
                };
                let r = required(o, k);
                let half = 0.5 * before.max(after);
                // The path between samples is not the chord: it bows from it by an eighth
                // of the second difference of the samples (the parabola through three of
                // them), taken at the samples around both segments that meet at stage `k`.
                let bend = (k.saturating_sub(1).max(1)..=(k + 1).min(n.saturating_sub(1)))
                    .map(|i| (relative(i + 1) - 2.0 * relative(i) + relative(i - 1)).norm() / 8.0)
                    .fold(0.0, f64::max);
                self.required[slot][k] = if self.between_samples {
                    r + chord_dip(r, half) + bend
                } else {
                    r
                };
            }
        }
        true
    }

    /// Forgets the slots (a new tick chooses afresh).
    pub(crate) fn clear(&mut self) {
        self.chosen.clear();
    }

    /// The largest `rᵢ − ‖pₖ − oᵢ(tₖ)‖` (0 when met) over the obstacles that hold no slot, at
    /// the path of the last [`choose`](Self::choose): a shortfall no slack accounts for.
    pub(crate) fn unslotted_shortfall(&self) -> f64 {
        self.unslotted_shortfall
    }

    /// After a [`choose`](Self::choose) that changed the set: sets the slacks of the slots
    /// whose obstacle changed to the smallest that meet their rows at `x`; the other slots
    /// keep theirs.
    pub(crate) fn refresh_slacks(&self, x: &[State], s: &mut [Vec<f64>]) {
        for j in 0..self.slots {
            let kept = j < self.chosen.len() && self.previous.get(j) == Some(&self.chosen[j]);
            if !kept {
                self.fill_slacks(j, x, s);
            }
        }
    }

    /// Obstacles holding a slot.
    pub(crate) fn len(&self) -> usize {
        self.chosen.len()
    }

    /// `pₖ − cⱼ(tₖ)` for the state `x` at stage `k`.
    pub(crate) fn offset(&self, j: usize, k: usize, x: &State) -> Vector3<f64> {
        position(x) - self.centres[j][k]
    }

    /// `rⱼₖ`, the required distance of slot `j` at stage `k`.
    pub(crate) fn required_at(&self, j: usize, k: usize) -> f64 {
        self.required[j][k]
    }

    /// The QP's soft rows at the states `x` ([`SoftRow::linearised_distance`]); unused slots
    /// get an always-satisfied row.
    pub(crate) fn linearised_rows(&self, x: &[State], soft: &mut [Vec<SoftRow>]) {
        for k in 1..x.len() {
            let p = position(&x[k]);
            for j in 0..self.slots {
                soft[k - 1][j] = if j < self.chosen.len() {
                    SoftRow::linearised_distance(&p, &self.centres[j][k], self.required[j][k])
                } else {
                    SoftRow::inactive()
                };
            }
        }
    }

    /// The smallest slacks with which the states `x` meet every row: `max(0, r − ‖p − c‖)`.
    pub(crate) fn initial_slacks(&self, x: &[State], s: &mut [Vec<f64>]) {
        for j in 0..self.slots {
            self.fill_slacks(j, x, s);
        }
    }

    /// Slot `j`'s smallest slacks at `x` (0 for an unused slot).
    fn fill_slacks(&self, j: usize, x: &[State], s: &mut [Vec<f64>]) {
        for k in 1..x.len() {
            s[k - 1][j] = if j < self.chosen.len() {
                (self.required[j][k] - self.offset(j, k, &x[k]).norm()).max(0.0)
            } else {
                0.0
            };
        }
    }

    /// `max(0, r − ‖p − c‖ − s)` over stages and slots: how far `(x, s)` is from meeting the
    /// soft constraints.
    pub(crate) fn shortfall_beyond_slack(&self, x: &[State], s: &[Vec<f64>]) -> f64 {
        let mut worst: f64 = 0.0;
        for k in 1..x.len() {
            for j in 0..self.chosen.len() {
                let dist = self.offset(j, k, &x[k]).norm();
                worst = worst.max(self.required[j][k] - dist - s[k - 1][j]);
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
                total += (self.required[j][k] - dist - sk).max(0.0) + (-sk).max(0.0);
            }
        }
        total
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn path(points: impl Iterator<Item = [f64; 3]>) -> Vec<State> {
        points
            .map(|p| {
                let mut x = State::zeros();
                x[0] = p[0];
                x[1] = p[1];
                x[2] = p[2];
                x
            })
            .collect()
    }

    fn required_along(x: &[State], between_samples: bool) -> Vec<f64> {
        let mut c = ObstacleConstraints::new(x.len() - 1, 1, between_samples);
        let o = ObstacleEstimate {
            id: 1,
            position: [0.0, 0.0, 0.0],
            velocity: [0.0; 3],
            acceleration: [0.0; 3],
            radius: 0.0,
            stamp_s: Some(0.0),
        };
        let mut spheres = Vec::new();
        predict_spheres(&mut spheres, &[o], &[], 0.0, 0.1, x.len() - 1);
        c.choose(&spheres, x, |_, _| 1.0);
        (0..x.len()).map(|k| c.required_at(0, k)).collect()
    }

    #[test]
    fn a_straight_path_gets_the_chord_term_and_no_bow() {
        // Evenly spaced along a line 2 m from the centre: segments of 0.1 m, no curvature.
        let x = path((0..=10).map(|k| [k as f64 * 0.1 - 0.5, 2.0, 0.0]));
        let r = required_along(&x, true);
        let chord = 1.0 - (1.0 - 0.05_f64 * 0.05).sqrt();
        assert!(
            r[1..].iter().all(|v| (v - 1.0 - chord).abs() < 1e-12),
            "{r:?}"
        );
        assert!(required_along(&x, false)[1..].iter().all(|&v| v == 1.0));
    }

    #[test]
    fn a_path_that_accelerates_gets_an_eighth_of_its_second_difference() {
        // p_k = (½ a (k t)², 2, 0) with a = 2 m/s², t = 0.1 s: second difference a t² = 0.02 m
        // everywhere, so the bow is 0.0025 m at every stage, on top of each stage's chord.
        let x = path((0..=10).map(|k| {
            let t = k as f64 * 0.1;
            [t * t, 2.0, 0.0]
        }));
        let r = required_along(&x, true);
        for k in 1..=10 {
            let before = (x[k][0] - x[k - 1][0]).abs();
            let after = if k < 10 {
                (x[k + 1][0] - x[k][0]).abs()
            } else {
                0.0
            };
            let half = 0.5 * before.max(after);
            let chord = 1.0 - (1.0 - half * half).sqrt();
            assert!(
                (r[k] - 1.0 - chord - 0.0025).abs() < 1e-12,
                "stage {k}: {}",
                r[k]
            );
        }
    }

    #[test]
    fn a_path_is_followed_between_its_points_and_held_at_its_ends() {
        let points = [[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [1.0, 2.0, 1.0]];
        let p = ObstaclePath {
            radius: 0.2,
            start_s: 10.0,
            dt_s: 0.5,
            positions: &points,
        };
        assert!(p.check().is_ok());
        let at = |t: f64| p.centre(t);
        assert_eq!(at(9.0), Vector3::new(0.0, 0.0, 1.0));
        assert!((at(10.25) - Vector3::new(0.5, 0.0, 1.0)).norm() < 1e-12);
        assert!((at(10.75) - Vector3::new(1.0, 1.0, 1.0)).norm() < 1e-12);
        assert_eq!(at(30.0), Vector3::new(1.0, 2.0, 1.0));
        // The spheres of a tick: the reported obstacle extrapolated, the path followed, the
        // unusable path left out.
        let o = ObstacleEstimate {
            id: 4,
            position: [0.0; 3],
            velocity: [1.0, 0.0, 0.0],
            acceleration: [0.0; 3],
            radius: 0.1,
            stamp_s: Some(10.0),
        };
        let broken = ObstaclePath { dt_s: 0.0, ..p };
        assert_eq!(broken.check().map_err(|e| e.field), Err("path.dt_s"));
        let mut spheres = Vec::new();
        predict_spheres(&mut spheres, &[o], &[p, broken], 10.0, 0.25, 4);
        assert_eq!(spheres.len(), 2);
        assert_eq!(spheres[0].track, Some(4));
        assert!((spheres[0].centres[4] - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-12);
        assert_eq!(spheres[1].track, None);
        assert!((spheres[1].centres[3] - Vector3::new(1.0, 1.0, 1.0)).norm() < 1e-12);
    }

    #[test]
    fn another_vehicle_is_seen_to_the_left_of_the_relative_motion_and_larger() {
        // We fly +x along y = 0; the other vehicle comes the other way on the same line.
        let x = path((0..=4).map(|k| [k as f64 * 0.1, 0.0, 7.0]));
        let points: Vec<[f64; 3]> = (0..=4).map(|k| [3.0 - k as f64 * 0.1, 0.0, 7.0]).collect();
        let other = ObstaclePath {
            radius: 0.2,
            start_s: 0.0,
            dt_s: 0.1,
            positions: &points,
        };
        let still = ObstacleEstimate {
            id: 2,
            position: [1.0, 1.0, 7.0],
            velocity: [0.0; 3],
            acceleration: [0.0; 3],
            radius: 0.2,
            stamp_s: Some(0.0),
        };
        let mut spheres = Vec::new();
        predict_spheres(&mut spheres, &[still], &[other], 0.0, 0.1, 4);
        let before = spheres.clone();
        keep_right_of_paths(&mut spheres, &x);
        // The reported obstacle is untouched; the vehicle is moved to our left (+y) and grown
        // by as much, so its true sphere stays inside.
        assert_eq!(spheres[0].centres, before[0].centres);
        assert_eq!(spheres[0].radius, before[0].radius);
        for k in 0..=4 {
            let moved = spheres[1].centres[k] - before[1].centres[k];
            assert!(
                (moved - Vector3::new(0.0, KEEP_RIGHT_M, 0.0)).norm() < 1e-12,
                "{moved:?}"
            );
        }
        assert!((spheres[1].radius - 0.2 - KEEP_RIGHT_M).abs() < 1e-12);
    }
}
