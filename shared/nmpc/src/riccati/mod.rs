//! A structure-exploiting primal–dual interior-point backend: Mehrotra's predictor–corrector
//! with each Newton step solved by a Riccati recursion over the horizon, on fixed-size blocks.
//!
//! **Problem** (the [`OcpQp`] of [`crate::ocp_qp`]): diagonal costs, dynamics
//! `xₖ₊₁ = Aₖxₖ + Bₖuₖ + cₖ`, input bounds, rate limits `|uₖ − uₖ₋₁| ≤ du` (`u₋₁ = u_prev`) and
//! soft rows `gᵀxₖ[soft_columns] + s ≥ h`, `s ≥ 0` with the L1 penalty `ρ`.
//!
//! **Newton step.** All inequalities become rows `C w − d = t ≥ 0` with multipliers `λ`
//! ([`rows`]). Eliminating `Δt`, `Δλ` and the slacks leaves an LQ problem whose only coupling
//! beyond the dynamics is the rate rows' barrier term between `uₖ` and `uₖ₋₁`; the recursion
//! carries it by augmenting the state with the previous input, `zₖ = (xₖ, uₖ₋₁)` — a 12-dim value
//! function, but the augmented dynamics `[A 0; 0 0]`, `[B; I]` are exploited block by block, so
//! a stage costs about what a plain 8-state recursion with a cross term does ([`factor`]).
//! Treating the rate rows as general constraints on `(uₖ, uₖ₋₁)` would need that same augmented
//! value function anyway; this form keeps the rows diagonal.
//!
//! The paper models' `Aₖ = [I₃ X; 0 Y]` (position columns are unit vectors) is detected exactly
//! on each solve and halves `AᵀPA` ([`dynamics_shape`]); `Huu` is a 4×4 Cholesky ([`chol4`]).
//! Dense 8×8 / 8×4 blocks otherwise: at these sizes further sparsity did not pay.
//!
//! **Method** ([`ipm`]): infeasible-start Mehrotra predictor–corrector; one factorisation and
//! two cheap vector passes per iteration; stopping test relative to the problem's scale. A QP
//! with the same `(x̂, u_prev)` as the last one solved is the next SQP iteration of the same tick
//! and is warm-started from that solution (paper-sim: 4–6 iterations instead of 7–14), falling
//! back to a cold start if that fails. Optional iterative refinement
//! ([`QpSettings::iterative_refinement`]) for very tight tolerances.
//!
//! **Outcomes.** Non-finite data is refused ([`QpError::NonFiniteData`]); an empty input set or
//! a negative penalty is reported as [`QpError::Infeasible`] before iterating ([`feasibility`]);
//! a factor that loses positive definiteness, non-finite residuals or a vanishing step are
//! [`QpError::Numerical`]; the iteration limit is [`QpError::Limit`] unless the reduced
//! tolerance `min(√ε, 1e-4)` is met (then `reduced_accuracy`).
//!
//! **Multipliers** follow the [`OcpQpSolution`] conventions: `dyn_multiplier` = `y` with
//! `∇f + Σ Jᵀ y − Cᵀλ = 0` for the rows `xₖ₊₁ − Aₖxₖ − Bₖuₖ = cₖ`, and `soft_multiplier` = the
//! `λ ≥ 0` of `gᵀx + s ≥ h` (the same number as the multiplier of `−gᵀx − s ≤ −h`).
//!
//! Every buffer is allocated in [`RiccatiBackend::new`]; `solve` does not allocate (except to
//! format the message of an error).

mod chol4;
mod dynamics_shape;
mod factor;
mod feasibility;
mod ipm;
mod rows;

use crate::ocp_qp::{OcpQp, OcpQpDims, OcpQpSolution, QpBackend, QpError, QpStats};
use crate::settings::QpSettings;
use hexa_model::NX;

/// The Riccati interior-point solver behind [`QpBackend`].
pub struct RiccatiBackend {
    dims: OcpQpDims,
    settings: QpSettings,
    ipm: ipm::Ipm,
}

impl RiccatiBackend {
    /// Allocates the whole workspace for `dims`.
    pub fn new(dims: &OcpQpDims, settings: &QpSettings) -> Self {
        let columns: Vec<usize> = dims
            .soft_columns
            .iter()
            .copied()
            .filter(|&c| c < NX)
            .collect();
        Self {
            ipm: ipm::Ipm::new(dims.horizon, dims.soft_per_stage, &columns),
            dims: dims.clone(),
            settings: settings.clone(),
        }
    }

    /// True when `qp` has the dimensions the workspace was built for.
    fn fits(&self, qp: &OcpQp) -> bool {
        let (n, m) = (self.dims.horizon, self.dims.soft_per_stage);
        qp.dims.horizon == n
            && qp.dims.soft_per_stage == m
            && qp.dims.soft_columns == self.dims.soft_columns
            && self.dims.soft_columns.iter().all(|&c| c < NX)
            && self.dims.soft_columns.len() <= NX
            && qp.a.len() == n
            && qp.b.len() == n
            && qp.c.len() == n
            && qp.q_diag.len() == n + 1
            && qp.q.len() == n + 1
            && qp.r_diag.len() == n
            && qp.r.len() == n
            && qp.soft.len() == n
            && qp.soft.iter().all(|s| s.len() == m)
    }
}

impl QpBackend for RiccatiBackend {
    fn name(&self) -> &'static str {
        "riccati"
    }

    fn solve(&mut self, qp: &OcpQp, out: &mut OcpQpSolution) -> Result<QpStats, QpError> {
        if !qp.is_finite() {
            return Err(QpError::NonFiniteData);
        }
        if !self.fits(qp) {
            return Err(QpError::Setup(
                "QP data does not fit the dimensions the backend was built for".into(),
            ));
        }
        feasibility::check(qp)?;
        let (stats, objective) = self.ipm.solve(
            qp,
            self.settings.tolerance(),
            self.settings.max_iterations,
            self.settings.iterative_refinement,
        )?;
        let it = &self.ipm.it;
        out.x.copy_from_slice(&it.x);
        out.u.copy_from_slice(&it.u);
        out.dyn_multiplier.copy_from_slice(&it.y);
        let m = self.dims.soft_per_stage;
        for k in 0..self.dims.horizon {
            for j in 0..m {
                let idx = k * m + j;
                out.slack[k][j] = it.s[idx];
                out.soft_multiplier[k][j] = it.lam[self.ipm.soft_row(idx)];
            }
        }
        out.objective = objective;
        Ok(stats)
    }

    fn start_cold_next(&mut self) {
        self.ipm.start_cold_next();
    }
}
