//! The controller's per-tick telemetry.

use crate::{UnknownCode, code_enum};
use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

code_enum!(
    /// How the NMPC tick ended.
    SolveOutcome, "telemetry.outcome" {
        /// The nonlinear problem's KKT conditions were met.
        Converged = 0,
        /// The SQP iteration limit ended the tick.
        IterationLimit = 1,
        /// The wall-time limit ended the tick.
        TimeLimit = 2,
        /// No QP succeeded; a fallback command was sent.
        SolverFailure = 3,
        /// The state was refused (stale or not finite); nothing was sent.
        StateRefused = 4,
    }
);

/// One NMPC tick's outcome and figures.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[repr(C)]
#[type_name("hexa::ControllerTelemetry")]
pub struct ControllerTelemetry {
    /// Simulated time of the state \[s\].
    pub stamp_s: f64,
    /// Wall-clock time of publication \[ns since the epoch\].
    pub wall_ns: u64,
    /// Sequence number, consecutive per publisher.
    pub seq: u64,
    /// Sequence number of the state.
    pub state_seq: u64,
    /// Whole-tick wall time \[s\].
    pub solve_time_s: f64,
    /// Objective of the plan.
    pub cost: f64,
    /// Largest obstacle slack \[m\].
    pub max_slack: f64,
    /// Largest clearance shortfall of the plan \[m\].
    pub constraint_violation: f64,
    /// Smallest predicted clearance \[m\] (a large number without obstacles).
    pub min_predicted_clearance: f64,
    /// Nonlinear constraint residual.
    pub primal_residual: f64,
    /// Lagrangian-gradient residual.
    pub dual_residual: f64,
    /// Age of the obstacle data used \[s\].
    pub obstacle_age_s: f64,
    /// The margin planned beyond `r_i + r_safe` at the first stage \[m\].
    pub margin_m: f64,
    /// [`SolveOutcome`] code.
    pub outcome: u32,
    /// [`crate::CommandMode`] code of the command sent.
    pub mode: u32,
    /// SQP iterations.
    pub sqp_iterations: u32,
    /// Interior-point iterations.
    pub qp_iterations: u32,
    /// QPs that failed.
    pub qp_failures: u32,
    /// Obstacles in the QP's slots.
    pub obstacles_considered: u32,
    /// 1 when the controller runs degraded (stale obstacles).
    pub degraded: u32,
    /// Other sides of an obstacle tried this tick.
    pub sides_tried: u32,
    /// 1 when the plan passes an obstacle on another side than its warm start.
    pub side_switched: u32,
    /// The command dead time compensated \[samples\].
    pub dead_time_samples: u32,
}

impl ControllerTelemetry {
    /// The outcome.
    pub fn outcome(&self) -> Result<SolveOutcome, UnknownCode> {
        SolveOutcome::from_code(self.outcome)
    }
}
