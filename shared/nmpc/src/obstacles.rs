//! Obstacles as the controller sees them, their prediction over the horizon, and the choice of
//! which ones get the QP's fixed number of slots.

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
