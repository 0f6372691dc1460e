//! The paper's nonlinear MPC (eqs. 38–45, Table 5), solved by SQP with Clarabel or Riccati
//! interior-point QPs.
//!
//! **Problem.** Direct multiple shooting over `N` samples of `t_s`:
//! ```text
//! min  Σₖ₌₁ᴺ⁻¹ ½‖η_ref,k − ηₖ‖²_Q + ½‖η_ref,N − η_N‖²_{Q_T} + Σₖ₌₀ᴺ⁻¹ ½‖uₖ‖²_{Q_u} + ρ Σ sₖⱼ
//! s.t. x₀ = x̂,  xₖ₊₁ = F(xₖ, uₖ)                       (RK4 of the model)
//!      |uₖ| ≤ u_max,  |uₖ − uₖ₋₁| ≤ du_max,  u₋₁ = last applied command
//!      ‖pₖ − oⱼ(tₖ)‖ ≥ rⱼ + r_safe + mₖ + σⱼₖ − sₖⱼ,  sₖⱼ ≥ 0   (k = 1..N)
//! ```
//! with the **true distance** (not the paper's squared one), obstacles `oⱼ(t)` extrapolated
//! from their measured velocity (and the acceleration their reports show, [`obstacle_motion`])
//! or read off an announced path (another vehicle's plan, [`ObstaclePath`]), and an exact L1 penalty `ρ` on the slacks so every QP is
//! feasible (the hard-constrained problem is not, under noise). `F` carries the disturbance
//! the estimator infers (offset-free prediction, [`estimator`]); the margin `mₖ` is derived
//! each tick from the noise seen and the recent prediction residuals ([`margin`]), `σⱼₖ` is the
//! chord between samples ([`obstacles`]).
//!
//! **SQP.** Each iteration linearises the dynamics (exact RK4 Jacobians) and the distance
//! constraints at the current iterate, solves the QP ([`ocp_qp`]) and takes a step towards its solution, backtracked on an
//! exact-penalty merit function (`globalisation`).
//! The cost is quadratic in the state, so the Gauss–Newton Hessian is exact for it. Convergence
//! is declared from the KKT conditions of the nonlinear problem at the new iterate, using the
//! QP's multipliers: constraint residual ≤ `primal_tolerance` and Lagrangian gradient with the
//! new Jacobians ≤ `dual_tolerance` — so a converged tick needs no confirming extra QP.
//! Ticks are warm-started from the previous plan shifted by the elapsed samples.
//!
//! **Outcome.** Every tick ends [`TickOutcome::Converged`], `IterationLimit`, `TimeLimit`
//! (never on a lockstep clock) or `SolverFailure`; the command is the plan's first input
//! (inputs projected so bounds and rates hold exactly, states rolled out with the model), or
//! on failure the previous plan's next input, then zero velocity (hover).

#![warn(missing_docs)]

mod clarabel_backend;
mod controller;
mod convergence;
mod csc;
pub mod dead_time;
pub mod estimator;
mod evaluate;
mod fallback;
mod globalisation;
mod iterate;
pub mod margin;
pub mod obstacle_motion;
pub mod obstacles;
pub mod ocp_qp;
mod outcome;
mod plan;
mod plan_in_force;
mod riccati;
mod settings;
mod sides;
#[cfg(test)]
mod test_models;
mod transcription;

pub use clarabel_backend::ClarabelBackend;
pub use controller::{
    BuildError, Deadline, Nmpc, Pose, TickError, TickInput, TickResult, WORKING_RANGE,
};
pub use dead_time::DeadTimeSettings;
pub use estimator::{EstimatorSettings, GroupStd, StateEstimator};
pub use margin::MarginSettings;
pub use obstacle_motion::ObstaclePrediction;
pub use obstacles::{ObstacleError, ObstacleEstimate, ObstaclePath};
pub use outcome::{CommandMode, Telemetry, TickOutcome};
pub use plan::{Plan, project_inputs};
pub use riccati::RiccatiBackend;
pub use settings::{
    DEFAULT_HORIZON, NmpcSettings, PAPER_HORIZON, QpBackendKind, QpSettings, SettingsError,
};
