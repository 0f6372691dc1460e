//! Globalisation of the SQP step: a backtracking line search on the exact-penalty merit
//! function
//! ```text
//! φ(z) = f(z) + ν (Σₖ ‖F(xₖ, uₖ) − xₖ₊₁‖₁ + Σₖⱼ max(0, rⱼ − ‖pₖ − cⱼ(tₖ)‖ − sₖⱼ) + max(0, −sₖⱼ))
//! ```
//! with `ν = 2 max(‖λ‖∞, ‖μ‖∞) + 1` (above the multipliers, so a minimiser of the constrained
//! problem minimises `φ`), along the step from the current iterate to the QP's solution:
//! `α = 1, ½, ¼, …` (six trials) until the Armijo test `φ(z + αΔz) ≤ φ(z) − 10⁻⁴ α Δ` holds,
//! where `Δ = φ(z) − f(z_QP)` is the decrease the QP predicts (its linearised constraints hold
//! at its solution, so its model of `φ` is `f` alone).

use crate::iterate::Iterate;
use crate::obstacles::ObstacleConstraints;
use crate::ocp_qp::{OcpQp, OcpQpSolution};
use hexa_model::{Disturbance, Input, Rk4, State, VehicleModel};

/// What the merit function reads: the model for the dynamics defects, the QP for the costs,
/// the obstacle constraints for their shortfalls.
pub(crate) struct Merit<'a> {
    pub model: &'a VehicleModel,
    pub rk: &'a Rk4,
    pub disturbance: &'a Disturbance,
    pub qp: &'a OcpQp,
    pub obstacles: &'a ObstacleConstraints,
}

impl Merit<'_> {
    /// The QP's objective (without constants) at `(x, u, s)`.
    fn objective(&self, x: &[State], u: &[Input], s: &[Vec<f64>]) -> f64 {
        let qp = self.qp;
        let mut f = 0.0;
        for (k, xk) in x.iter().enumerate() {
            f += 0.5 * xk.component_mul(&qp.q_diag[k]).dot(xk) + qp.q[k].dot(xk);
        }
        for (k, uk) in u.iter().enumerate() {
            f += 0.5 * uk.component_mul(&qp.r_diag[k]).dot(uk) + qp.r[k].dot(uk);
        }
        f + qp.slack_penalty * s.iter().flatten().sum::<f64>()
    }

    /// `φ(z)` with penalty `nu`.
    fn value(&self, z: &Iterate, nu: f64) -> f64 {
        let mut violation = 0.0;
        for k in 0..z.u.len() {
            let next = self.rk.step(self.model, &z.x[k], &z.u[k], self.disturbance);
            violation += (next - z.x[k + 1]).lp_norm(1);
        }
        let violation = self.obstacles.add_violation(&z.x, &z.s, violation);
        self.objective(&z.x, &z.u, &z.s) + nu * violation
    }
}

/// Backtracks along the step from `guess` to the QP solution `sol`, then moves `guess` to the
/// point taken (`trial` is scratch); returns the step length reported for it.
pub(crate) fn line_search(
    merit: &Merit<'_>,
    sol: &OcpQpSolution,
    guess: &mut Iterate,
    trial: &mut Iterate,
) -> f64 {
    let nu = 2.0 * sol.largest_multiplier() + 1.0;
    let phi0 = merit.value(guess, nu);
    let predicted = phi0 - merit.objective(&sol.x, &sol.u, &sol.slack);
    let mut alpha = 1.0;
    for _ in 0..6 {
        trial.step_between(guess, sol, alpha);
        let phi = merit.value(trial, nu);
        if predicted <= 0.0 || phi <= phi0 - 1e-4 * alpha * predicted {
            break;
        }
        alpha *= 0.5;
    }
    // When every trial fails the last one is taken, and the length reported is half of it.
    std::mem::swap(guess, trial);
    alpha
}
