//! What the interior-point method need not discover by iterating: with the obstacle rows soft
//! (free slacks, free states), the stage QP is feasible exactly when the input rows admit a
//! sequence, and bounded exactly when its weights are convex and the slack penalty `ρ ≥ 0`.
//!
//! The input rows are separable by component. `u_lo ≤ u_hi`, `du ≥ 0` and a non-empty first
//! interval `[max(u_lo, u_prev − du), min(u_hi, u_prev + du)]` suffice: holding `uₖ = u₀` keeps
//! every later row satisfied, so no later stage can empty.

use crate::ocp_qp::{OcpQp, QpError};
use hexa_model::NU;

/// Refuses instances that are infeasible or not convex, naming the reason.
pub(super) fn check(qp: &OcpQp) -> Result<(), QpError> {
    if qp.slack_penalty < 0.0 {
        return Err(QpError::Infeasible(
            "dual infeasible: a negative slack penalty makes the objective unbounded".into(),
        ));
    }
    let negative = |v: &f64| *v < 0.0;
    if qp.q_diag.iter().flatten().any(negative) || qp.r_diag.iter().flatten().any(negative) {
        return Err(QpError::Numerical(
            "not convex: a negative diagonal weight".into(),
        ));
    }
    for i in 0..NU {
        let (lo, hi, du, prev) = (qp.u_lo[i], qp.u_hi[i], qp.du_max[i], qp.u_prev[i]);
        if lo > hi {
            return Err(QpError::Infeasible(format!(
                "primal infeasible: input {i} has u_lo {lo} > u_hi {hi}"
            )));
        }
        if du < 0.0 {
            return Err(QpError::Infeasible(format!(
                "primal infeasible: input {i} has a negative rate limit {du}"
            )));
        }
        if lo.max(prev - du) > hi.min(prev + du) {
            return Err(QpError::Infeasible(format!(
                "primal infeasible: input {i} cannot move from u_prev {prev} into [{lo}, {hi}] \
                 within the rate limit {du}"
            )));
        }
    }
    Ok(())
}
