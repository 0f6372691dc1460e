//! Controller settings with the paper's values (Table 5) as defaults, the horizon excepted
//! ([`DEFAULT_HORIZON`]), and their validation.

use crate::dead_time::DeadTimeSettings;
use crate::estimator::EstimatorSettings;
use crate::margin::MarginSettings;
use hexa_model::{Input, NU, NX};
use serde::{Deserialize, Serialize};

/// Which QP solver the SQP hands its subproblems to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum QpBackendKind {
    /// Clarabel's sparse interior-point method on the whole KKT system.
    Clarabel,
    /// The structure-exploiting interior-point method: one Riccati recursion per Newton step
    /// (the default: same safety and tracking as Clarabel on paper-sim over 10 noise seeds,
    /// agreement tests in `tests/riccati_agreement.rs`, ~4× faster ticks).
    #[default]
    Riccati,
}

/// Settings of the QP solver.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QpSettings {
    /// The backend.
    pub backend: QpBackendKind,
    /// Feasibility and duality-gap tolerance of the interior-point method; absent, the
    /// backend's own ([`QpSettings::tolerance`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tolerance: Option<f64>,
    /// Interior-point iteration limit per QP.
    pub max_iterations: u32,
    /// Iterative refinement of each KKT solve (more accurate, ~2× the triangular solves).
    pub iterative_refinement: bool,
}

impl QpSettings {
    /// The tolerance in force: the one set, or the backend's default. Riccati's is a decade
    /// below the SQP's default `primal_tolerance` (1e-5): each QP is solved as far as the
    /// SQP's own tests can tell and no further, since a tighter one costs interior-point
    /// iterations on every QP and changes no plan the SQP reports converged. Clarabel scales
    /// its stopping test differently, and needs 1e-6 for the same accuracy.
    pub fn tolerance(&self) -> f64 {
        self.tolerance.unwrap_or(match self.backend {
            QpBackendKind::Riccati => 1e-5,
            QpBackendKind::Clarabel => 1e-6,
        })
    }
}

impl Default for QpSettings {
    fn default() -> Self {
        Self {
            backend: QpBackendKind::Riccati,
            tolerance: None,
            max_iterations: 50,
            iterative_refinement: false,
        }
    }
}

/// The paper's horizon (Table 5: `N` = 20 samples of 0.1 s, 2 s of look-ahead): the OCP the
/// IPOPT reference and the solver benchmarks pose.
pub const PAPER_HORIZON: usize = 20;

/// hexa's horizon: 30 samples, 3 s of look-ahead. The Riccati QP's cost is linear in `N`, so
/// the longer horizon costs about half as much again per tick; seeing an obstacle a second
/// earlier lets the rate-limited vehicle leave the reference less abruptly, which lowered the
/// random benchmark's median rmse by about a fifth on every kind of scenario
/// (`docs/measurements.md`, "The horizon").
pub const DEFAULT_HORIZON: usize = 30;

/// Settings of the NMPC. Structural ones (horizon, obstacle slots, integrator) are fixed when the
/// controller is built; weights, bounds and limits may be changed between ticks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NmpcSettings {
    /// Horizon length `N` (stages; default [`DEFAULT_HORIZON`], the paper's is [`PAPER_HORIZON`]).
    pub horizon: usize,
    /// Sample time `t_s` \[s\].
    pub sample_time_s: f64,
    /// RK4 substeps per sample in the prediction model.
    pub rk4_substeps: usize,
    /// Stage weights on the pose error `[x, y, z, ψ]` (`Q_t`, diagonal).
    pub pose_weight: [f64; 4],
    /// Terminal weights on the pose error (`Q_T`, diagonal).
    pub terminal_pose_weight: [f64; 4],
    /// Weights on the input (`Q_u`, diagonal).
    pub input_weight: [f64; 4],
    /// Input bounds `|u_i| ≤ u_max_i` \[m/s, rad/s\].
    pub input_max: [f64; 4],
    /// Rate limits `|u_i(k+1) − u_i(k)| ≤ du_max_i` per sample, including the step from the
    /// last applied command.
    pub input_rate_max: [f64; 4],
    /// The vehicle's safety radius `r_safe` \[m\]: the plant must stay `r_i + r_safe` away.
    pub safety_radius_m: f64,
    /// A fixed clearance added to the margin derived each tick (noise seen, prediction
    /// residuals, the chord between samples: see `margin`) \[m\]; 0 by default.
    pub safety_margin_m: f64,
    /// How the margin beyond `r_i + r_safe` is derived each tick.
    pub margin: MarginSettings,
    /// Exact-penalty weight on the obstacle slacks (must exceed the constraints' multipliers).
    pub slack_penalty: f64,
    /// Obstacles considered per tick (the nearest to the predicted path); fixes the QP size.
    pub obstacle_slots: usize,
    /// SQP iteration limit per tick (per side tried).
    pub max_sqp_iterations: usize,
    /// Other sides of the nearest obstacle tried per tick (0..=3: the mirror side, then over
    /// and under it, one more each tick in turn) when the plan presses on it, each solved
    /// from its own warm start; the cheapest plan is kept. 0 by default in the loop: each side
    /// costs a tick's SQP again, from a harder start (`hexa solve` tries all 3).
    pub explore_sides: usize,
    /// Other sides tried on a tick whose plan cannot keep out of a sphere (a slack beyond
    /// `primal_tolerance`), whatever `explore_sides` says (0..=3): the side the plan is on may
    /// be a trap, and such ticks are rare, so they may cost another SQP.
    pub sides_when_short: usize,
    /// Ticks a short tick's side search waits after one that kept the side it was on (0: try
    /// on every short tick). A side just refused is rarely better one sample later, and a
    /// flight that cannot keep out for a while would otherwise pay the extra SQP on every
    /// tick of it.
    pub sides_retry_ticks: usize,
    /// Wall-time limit per tick \[s\] (ignored on a lockstep clock).
    pub max_solve_time_s: f64,
    /// Converged when the nonlinear constraints are met to this (dynamics defect, obstacle
    /// distance beyond the slack) at the new iterate.
    pub primal_tolerance: f64,
    /// Converged when the Lagrangian's gradient with the new Jacobians is below this, scaled
    /// by the multipliers' mean magnitude as IPOPT does (`max(100, ‖y‖₁/m)/100`).
    pub dual_tolerance: f64,
    /// The QP solver.
    pub qp: QpSettings,
    /// The state estimator in front of the NMPC.
    pub estimator: EstimatorSettings,
    /// The command dead time, estimated from the flight and compensated.
    pub dead_time: DeadTimeSettings,
}

impl Default for NmpcSettings {
    fn default() -> Self {
        Self {
            horizon: DEFAULT_HORIZON,
            sample_time_s: 0.1,
            rk4_substeps: 1,
            pose_weight: [1.0; 4],
            terminal_pose_weight: [1.0; 4],
            input_weight: [0.005; 4],
            input_max: [1.0, 1.0, 1.0, 1.5],
            input_rate_max: [0.05; 4],
            safety_radius_m: 0.4,
            safety_margin_m: 0.0,
            margin: MarginSettings::default(),
            slack_penalty: 1000.0,
            obstacle_slots: 4,
            max_sqp_iterations: 2,
            explore_sides: 0,
            sides_when_short: 1,
            sides_retry_ticks: 5,
            max_solve_time_s: 0.05,
            primal_tolerance: 1e-4,
            dual_tolerance: 1e-3,
            qp: QpSettings::default(),
            estimator: EstimatorSettings::default(),
            dead_time: DeadTimeSettings::default(),
        }
    }
}

/// A setting outside its domain.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("NMPC setting `{field}`: {reason}")]
pub struct SettingsError {
    /// The setting.
    pub field: &'static str,
    /// What is wrong.
    pub reason: String,
}

impl NmpcSettings {
    /// Checks every setting's domain.
    pub fn validate(&self) -> Result<(), SettingsError> {
        let err = |field: &'static str, reason: &str| {
            Err(SettingsError {
                field,
                reason: reason.to_string(),
            })
        };
        let finite_nonneg = |v: &[f64]| v.iter().all(|x| x.is_finite() && *x >= 0.0);
        let finite_pos = |v: &[f64]| v.iter().all(|x| x.is_finite() && *x > 0.0);
        if self.horizon < 1 || self.horizon > 1000 {
            return err("horizon", "must be in 1..=1000");
        }
        if !(self.sample_time_s.is_finite() && self.sample_time_s > 0.0) {
            return err("sample_time_s", "must be a positive number");
        }
        if self.rk4_substeps < 1 || self.rk4_substeps > 1000 {
            return err("rk4_substeps", "must be in 1..=1000");
        }
        if !finite_nonneg(&self.pose_weight) {
            return err("pose_weight", "weights must be finite and ≥ 0");
        }
        if !finite_nonneg(&self.terminal_pose_weight) {
            return err("terminal_pose_weight", "weights must be finite and ≥ 0");
        }
        if !finite_pos(&self.input_weight) {
            return err("input_weight", "weights must be finite and > 0");
        }
        if !finite_pos(&self.input_max) {
            return err("input_max", "bounds must be finite and > 0");
        }
        if !finite_pos(&self.input_rate_max) {
            return err("input_rate_max", "rate limits must be finite and > 0");
        }
        if !finite_nonneg(&[self.safety_radius_m]) {
            return err("safety_radius_m", "must be finite and ≥ 0");
        }
        if !finite_nonneg(&[self.safety_margin_m]) {
            return err("safety_margin_m", "must be finite and ≥ 0");
        }
        if !finite_pos(&[self.slack_penalty]) {
            return err("slack_penalty", "must be finite and > 0");
        }
        if !(1..=256).contains(&self.obstacle_slots) {
            return err(
                "obstacle_slots",
                "must be in 1..=256 (0 would ignore every obstacle)",
            );
        }
        if self.max_sqp_iterations < 1 {
            return err("max_sqp_iterations", "must be ≥ 1");
        }
        if self.explore_sides > 3 {
            return err("explore_sides", "must be in 0..=3");
        }
        if self.sides_when_short > 3 {
            return err("sides_when_short", "must be in 0..=3");
        }
        if self.sides_retry_ticks > 1000 {
            return err("sides_retry_ticks", "must be in 0..=1000");
        }
        if !finite_pos(&[self.max_solve_time_s]) {
            return err("max_solve_time_s", "must be finite and > 0");
        }
        if !finite_pos(&[self.primal_tolerance, self.dual_tolerance]) {
            return err(
                "primal_tolerance / dual_tolerance",
                "must be finite and > 0",
            );
        }
        let tolerance = self.qp.tolerance();
        if !(tolerance.is_finite() && tolerance > 0.0 && tolerance < 1.0) {
            return err("qp.tolerance", "must be in (0, 1)");
        }
        if self.qp.max_iterations < 1 {
            return err("qp.max_iterations", "must be ≥ 1");
        }
        if let Err((field, reason)) = self.estimator.validate() {
            return Err(SettingsError { field, reason });
        }
        if let Err((field, reason)) = self.margin.validate() {
            return Err(SettingsError { field, reason });
        }
        if let Err((field, reason)) = self.dead_time.validate() {
            return Err(SettingsError { field, reason });
        }
        Ok(())
    }

    /// The least planned clearance from an obstacle of radius `r`: `r + r_safe + m_fixed`
    /// (the tick adds its derived margin and the chord term to it).
    pub fn required_distance(&self, obstacle_radius: f64) -> f64 {
        obstacle_radius + self.safety_radius_m + self.safety_margin_m
    }

    /// `u_max` as a vector.
    pub fn input_max(&self) -> Input {
        Input::from_column_slice(&self.input_max)
    }

    /// `du_max` as a vector.
    pub fn input_rate_max(&self) -> Input {
        Input::from_column_slice(&self.input_rate_max)
    }
}

const _: () = assert!(
    NX == 8 && NU == 4,
    "settings assume the paper's 8 states and 4 inputs"
);
