//! What a tick produced: the typed outcome, the command's mode, and the figures for telemetry.

use serde::{Deserialize, Serialize};

/// How the SQP ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TickOutcome {
    /// The KKT residuals of the nonlinear problem met the tolerances.
    Converged,
    /// The SQP iteration limit ended the tick; the last QP's plan is used.
    IterationLimit,
    /// The wall-time limit ended the tick; the last QP's plan is used.
    TimeLimit,
    /// No QP of this tick succeeded; the fallback command is used.
    SolverFailure,
}

/// What the command is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CommandMode {
    /// The first input of this tick's plan.
    Tracking,
    /// The next input of the previous plan (the solver failed this tick).
    Fallback,
    /// Zero velocity: no plan is left.
    Hover,
}

/// Figures of one tick.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Telemetry {
    /// How the SQP ended.
    pub outcome: TickOutcome,
    /// What the command is.
    pub mode: CommandMode,
    /// Wall time of the whole tick \[s\] (linearisation, QPs, roll-out).
    pub solve_time_s: f64,
    /// SQP iterations (QPs attempted).
    pub sqp_iterations: u32,
    /// Interior-point iterations summed over the QPs.
    pub qp_iterations: u32,
    /// QPs that failed this tick.
    pub qp_failures: u32,
    /// Objective of the returned plan: tracking + input cost + penalty on clearance shortfall.
    pub cost: f64,
    /// Largest clearance shortfall accepted \[m\]: the last QP's largest obstacle slack, or
    /// the returned plan's shortfall against any obstacle (one without a slot included) when
    /// larger.
    pub max_slack: f64,
    /// Largest shortfall of the returned plan below the planned clearance
    /// (`r_i + r_safe + margin − distance`, 0 when met) \[m\].
    pub constraint_violation: f64,
    /// Smallest predicted distance to an obstacle surface over the plan \[m\] (∞ without any).
    pub min_predicted_clearance: f64,
    /// Nonlinear-constraint residual at the last iterate.
    pub primal_residual: f64,
    /// Lagrangian-gradient residual at the last iterate.
    pub dual_residual: f64,
    /// Smallest SQP step length the line search accepted (1 = full steps).
    pub min_step: f64,
    /// Obstacles given the QP's slots.
    pub obstacles_considered: u32,
    /// Obstacles refused as invalid (non-finite, negative radius).
    pub obstacles_rejected: u32,
    /// The margin planned with beyond `r_i + r_safe` at the first stage \[m\] (derived each
    /// tick; later stages may carry more, the chord term comes on top).
    pub margin_m: f64,
    /// Other sides of the nearest obstacle tried this tick.
    pub sides_tried: u32,
    /// True when the plan is one from another side than the warm start's.
    pub side_switched: bool,
    /// The command dead time the tick compensated \[samples\] (`dead_time`).
    pub dead_time_samples: u32,
}

impl Telemetry {
    /// The figures a tick starts from before its first QP: a solver failure in hover until an
    /// iterate says otherwise, no cost or residuals yet (NaN), no clearance limit, full step.
    pub fn before_solve() -> Self {
        Self {
            outcome: TickOutcome::SolverFailure,
            mode: CommandMode::Hover,
            solve_time_s: 0.0,
            sqp_iterations: 0,
            qp_iterations: 0,
            qp_failures: 0,
            cost: f64::NAN,
            max_slack: 0.0,
            constraint_violation: 0.0,
            min_predicted_clearance: f64::INFINITY,
            primal_residual: f64::NAN,
            min_step: 1.0,
            dual_residual: f64::NAN,
            obstacles_considered: 0,
            obstacles_rejected: 0,
            margin_m: 0.0,
            sides_tried: 0,
            side_switched: false,
            dead_time_samples: 0,
        }
    }

    /// The figures of a tick that ran no solve (a refused state, an excitation signal):
    /// `outcome` and `mode` as given, zero time, iterations and residuals, no obstacles.
    pub fn without_solve(outcome: TickOutcome, mode: CommandMode) -> Self {
        Self {
            outcome,
            mode,
            solve_time_s: 0.0,
            sqp_iterations: 0,
            qp_iterations: 0,
            qp_failures: 0,
            cost: 0.0,
            max_slack: 0.0,
            constraint_violation: 0.0,
            min_predicted_clearance: f64::INFINITY,
            primal_residual: 0.0,
            dual_residual: 0.0,
            min_step: 1.0,
            obstacles_considered: 0,
            obstacles_rejected: 0,
            margin_m: 0.0,
            sides_tried: 0,
            side_switched: false,
            dead_time_samples: 0,
        }
    }
}
