//! Figures of the plan in force, as telemetry reports them: its cost on the nonlinear problem
//! (tracking, inputs, and the L1 penalty of any clearance shortfall), the largest shortfall
//! `max(0, rᵢₖ − ‖pₖ − oᵢ(tₖ)‖)` (`rᵢₖ = rᵢ + r_safe + mₖ + m_{i,k}`, the stage's margin and
//! the obstacle's own, without the chord term) and the smallest clearance `‖pₖ − oᵢ(tₖ)‖ − radiusᵢ` over
//! every valid obstacle and path (not only those that held a slot).

use crate::controller::{Pose, TickInput};
use crate::margin::Margin;
use crate::obstacles::Sphere;
use crate::plan::Plan;
use crate::settings::NmpcSettings;
use hexa_model::NU;

/// What [`evaluate`] measures.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PlanFigures {
    pub cost: f64,
    pub constraint_violation: f64,
    pub min_clearance: f64,
}

/// Measures `plan` (made at `input`'s time) against the tick's reference poses and its
/// spheres (the usable obstacles and paths, predicted at the plan's sample times).
pub(crate) fn evaluate(
    plan: &Plan,
    ref_pose: &[Pose],
    input: &TickInput<'_>,
    spheres: &[Sphere],
    s: &NmpcSettings,
    margin: &Margin,
) -> PlanFigures {
    debug_assert!((plan.t0_s - input.time_s).abs() < 1e-9);
    let n = s.horizon;
    let mut cost = 0.0;
    let mut violation: f64 = 0.0;
    let mut clearance = f64::INFINITY;
    for k in 1..=n {
        let w = if k == n {
            &s.terminal_pose_weight
        } else {
            &s.pose_weight
        };
        for i in 0..4 {
            let e = plan.x[k][i] - ref_pose[k][i];
            cost += 0.5 * w[i] * e * e;
        }
        let p = plan.x[k].fixed_rows::<3>(0).into_owned();
        for o in spheres {
            let dist = (p - o.centres[k]).norm();
            let required = margin.required_sphere(o, s.safety_radius_m, k);
            let short = (required - dist).max(0.0);
            violation = violation.max(short);
            cost += s.slack_penalty * short;
            clearance = clearance.min(dist - o.radius);
        }
    }
    for k in 0..n {
        for i in 0..NU {
            cost += 0.5 * s.input_weight[i] * plan.u[k][i] * plan.u[k][i];
        }
    }
    PlanFigures {
        cost,
        constraint_violation: violation,
        min_clearance: clearance,
    }
}
