//! The other sides of an obstacle: warm starts that pass it another way, so a plan is not held
//! on the side the previous plan happened to take (SQP is a local method: from a path that
//! passes an obstacle on the left it finds the best plan on the left).
//!
//! For the slot whose obstacle the path comes closest to (relative to its required distance,
//! within `REACH`), each stage `k` near it has the offset `oₖ = pₖ − cₖ` split into its part
//! along the relative path's tangent `t` and the lateral part `l`; a side rotates `l` about `t`
//! by 180° (the mirror side), +90° or −90° (over or under, left or right), and stretches it so
//! the moved point clears the required distance. The states' velocities and the inputs are
//! kept: the SQP closes the defects. The controller solves from the moved guess, and keeps
//! the plan only if its cost on the nonlinear problem (penalty on any shortfall included) is
//! lower.

use crate::obstacles::ObstacleConstraints;
use hexa_model::State;
use nalgebra::Vector3;

/// Stages within this distance \[m\] beyond the required one count as passing the obstacle.
pub(crate) const REACH: f64 = 0.5;

/// Other sides are tried only when the plan comes this close \[m\] to a required distance
/// (or inside it): the obstacle is pressing on the plan, so which side it takes matters.
pub(crate) const PRESSED: f64 = 0.05;

/// Extra clearance given to a moved point beyond the required distance \[m\].
const CLEAR: f64 = 0.05;

/// A way round: the angle the lateral offset is turned by about the path's tangent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Side {
    /// 180°.
    Mirror,
    /// +90°.
    QuarterLeft,
    /// −90°.
    QuarterRight,
}

impl Side {
    /// Every side, in the order they are tried.
    pub(crate) const ALL: [Side; 3] = [Side::Mirror, Side::QuarterLeft, Side::QuarterRight];

    fn turn(self, lateral: &Vector3<f64>, tangent: &Vector3<f64>) -> Vector3<f64> {
        let normal = tangent.cross(lateral);
        match self {
            Side::Mirror => -lateral,
            Side::QuarterLeft => normal,
            Side::QuarterRight => -normal,
        }
    }
}

impl ObstacleConstraints {
    /// The slot whose obstacle the path `x` comes closest to, `min_k (‖pₖ − cₖ‖ − rₖ)`, when
    /// that is below `PRESSED`.
    pub(crate) fn closest_slot(&self, x: &[State]) -> Option<usize> {
        let mut best: Option<(f64, usize)> = None;
        for j in 0..self.len() {
            for (k, xk) in x.iter().enumerate().skip(1) {
                let gap = self.offset(j, k, xk).norm() - self.required_at(j, k);
                if gap < PRESSED && best.is_none_or(|(g, _)| gap < g) {
                    best = Some((gap, j));
                }
            }
        }
        best.map(|(_, j)| j)
    }

    /// Moves the positions of the stages of `x` that pass slot `j`'s obstacle to `side`.
    pub(crate) fn move_to_side(&self, j: usize, side: Side, x: &mut [State]) {
        let n = x.len() - 1;
        let relative: Vec<Vector3<f64>> = (0..=n).map(|k| self.offset(j, k, &x[k])).collect();
        for k in 1..=n {
            let o = relative[k];
            let required = self.required_at(j, k);
            if o.norm() - required >= REACH {
                continue;
            }
            let ahead = relative[(k + 1).min(n)] - relative[k - 1];
            let Some(tangent) = ahead.try_normalize(1e-9) else {
                continue;
            };
            let along = tangent * o.dot(&tangent);
            let mut lateral = o - along;
            if lateral.norm() < 1e-6 {
                // Passing through the centre: any perpendicular will do.
                let axis = if tangent.z.abs() < 0.9 {
                    Vector3::z()
                } else {
                    Vector3::x()
                };
                lateral = tangent.cross(&axis) * 1e-6;
            }
            let turned = side.turn(&lateral, &tangent);
            let want = ((required + CLEAR).powi(2) - along.norm_squared())
                .max(0.0)
                .sqrt()
                .max(lateral.norm());
            let moved = along + turned.normalize() * want;
            let shift = moved - o;
            for i in 0..3 {
                x[k][i] += shift[i];
            }
        }
    }
}
