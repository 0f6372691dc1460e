//! The QP subproblem in stage form, and the interface every QP backend implements.
//!
//! ```text
//! min  Σₖ ½ xₖᵀ diag(Qₖ) xₖ + qₖᵀ xₖ + ½ uₖᵀ diag(Rₖ) uₖ + rₖᵀ uₖ  +  ρ Σₖⱼ sₖⱼ
//! s.t. x₀ = x̂
//!      xₖ₊₁ = Aₖ xₖ + Bₖ uₖ + cₖ                       k = 0..N−1
//!      u_lo ≤ uₖ ≤ u_hi                                 k = 0..N−1
//!      −du ≤ uₖ − uₖ₋₁ ≤ du,  u₋₁ = u_prev              k = 0..N−1
//!      gₖⱼᵀ xₖ[soft_columns] + sₖⱼ ≥ hₖⱼ,  sₖⱼ ≥ 0       k = 1..N, j = 0..m−1
//! ```
//! The soft rows are the linearised obstacle constraints; with the exact L1 penalty `ρ` every
//! instance is feasible. A backend keeps its own factorisation memory between calls: the
//! dimensions never change after construction.

use hexa_model::{Input, InputJacobian, JacobianPattern, NU, NX, State, StateJacobian};
use nalgebra::{SVector, Vector3};

/// The fixed dimensions of the QP.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OcpQpDims {
    /// Horizon `N`.
    pub horizon: usize,
    /// Soft rows per stage `m` (stages 1..=N).
    pub soft_per_stage: usize,
    /// State components the soft rows act on (the position: `[0, 1, 2]`).
    pub soft_columns: Vec<usize>,
    /// Entries of `Aₖ`, `Bₖ` that may be non-zero (the model's structure).
    pub jacobian_pattern: JacobianPattern,
}

/// One soft row `gᵀ x[soft_columns] + s ≥ h`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoftRow {
    /// Coefficients on `x[soft_columns]` (only the first `soft_columns.len()` are used).
    pub g: SVector<f64, NX>,
    /// Right-hand side.
    pub h: f64,
}

impl SoftRow {
    /// A row that is always satisfied (an unused slot): `0 + s ≥ −1`.
    pub fn inactive() -> Self {
        Self {
            g: SVector::<f64, NX>::zeros(),
            h: -1.0,
        }
    }

    /// The distance constraint `‖p − c‖ ≥ r − s` linearised at the position `p`:
    /// `‖p‖ ≈ d̄ + nᵀ(p − p̄)`, i.e. `nᵀp + s ≥ r − d̄ + nᵀp̄`, with `n` the unit normal from
    /// the centre `c` (`+z` at the centre itself).
    pub fn linearised_distance(p: &Vector3<f64>, centre: &Vector3<f64>, required: f64) -> Self {
        let diff = p - centre;
        let dist = diff.norm();
        let normal = if dist > 1e-9 {
            diff / dist
        } else {
            Vector3::z()
        };
        let mut g = SVector::<f64, NX>::zeros();
        g.fixed_rows_mut::<3>(0).copy_from(&normal);
        Self {
            g,
            h: required - dist + normal.dot(p),
        }
    }
}

/// The data of one QP instance.
#[derive(Debug, Clone)]
pub struct OcpQp {
    /// Dimensions.
    pub dims: OcpQpDims,
    /// Initial state `x̂`.
    pub x0: State,
    /// Last applied input `u₋₁`.
    pub u_prev: Input,
    /// `Aₖ`, k = 0..N−1.
    pub a: Vec<StateJacobian>,
    /// `Bₖ`, k = 0..N−1.
    pub b: Vec<InputJacobian>,
    /// `cₖ`, k = 0..N−1.
    pub c: Vec<State>,
    /// Diagonal state weights, k = 0..N.
    pub q_diag: Vec<State>,
    /// Linear state cost, k = 0..N.
    pub q: Vec<State>,
    /// Diagonal input weights, k = 0..N−1.
    pub r_diag: Vec<Input>,
    /// Linear input cost, k = 0..N−1.
    pub r: Vec<Input>,
    /// Input lower bound.
    pub u_lo: Input,
    /// Input upper bound.
    pub u_hi: Input,
    /// Rate limit per sample.
    pub du_max: Input,
    /// Soft rows: `soft[k−1][j]` for stage k = 1..N.
    pub soft: Vec<Vec<SoftRow>>,
    /// Exact-penalty weight `ρ`.
    pub slack_penalty: f64,
}

impl OcpQp {
    /// A zero instance with the given dimensions.
    pub fn new(dims: OcpQpDims) -> Self {
        let n = dims.horizon;
        let m = dims.soft_per_stage;
        Self {
            x0: State::zeros(),
            u_prev: Input::zeros(),
            a: vec![StateJacobian::identity(); n],
            b: vec![InputJacobian::zeros(); n],
            c: vec![State::zeros(); n],
            q_diag: vec![State::zeros(); n + 1],
            q: vec![State::zeros(); n + 1],
            r_diag: vec![Input::from_element(1.0); n],
            r: vec![Input::zeros(); n],
            u_lo: Input::from_element(-1.0),
            u_hi: Input::from_element(1.0),
            du_max: Input::from_element(1.0),
            soft: vec![vec![SoftRow::inactive(); m]; n],
            slack_penalty: 1.0,
            dims,
        }
    }

    /// True when every number in the instance is finite.
    pub fn is_finite(&self) -> bool {
        fn ok<'a>(mut it: impl Iterator<Item = &'a f64>) -> bool {
            it.all(|v| v.is_finite())
        }
        ok(self.x0.iter())
            && ok(self.u_prev.iter())
            && self.a.iter().all(|m| ok(m.iter()))
            && self.b.iter().all(|m| ok(m.iter()))
            && self.c.iter().all(|m| ok(m.iter()))
            && self.q_diag.iter().chain(&self.q).all(|m| ok(m.iter()))
            && self.r_diag.iter().chain(&self.r).all(|m| ok(m.iter()))
            && ok(self.u_lo.iter().chain(&self.u_hi).chain(&self.du_max))
            && self
                .soft
                .iter()
                .flatten()
                .all(|s| s.h.is_finite() && ok(s.g.iter()))
            && self.slack_penalty.is_finite()
    }
}

/// A QP solution with the multipliers the SQP needs for its convergence test.
#[derive(Debug, Clone)]
pub struct OcpQpSolution {
    /// `x₀..x_N`.
    pub x: Vec<State>,
    /// `u₀..u_{N−1}`.
    pub u: Vec<Input>,
    /// Slacks `s[k−1][j]`.
    pub slack: Vec<Vec<f64>>,
    /// Multipliers of the dynamics rows `xₖ₊₁ − Aₖxₖ − Bₖuₖ = cₖ`, k = 0..N−1, with the sign
    /// convention `∇f + Σ Jᵀ λ = 0`.
    pub dyn_multiplier: Vec<State>,
    /// Multipliers (≥ 0) of the soft rows written as `−gᵀx − s ≤ −h`.
    pub soft_multiplier: Vec<Vec<f64>>,
    /// Objective value.
    pub objective: f64,
}

impl OcpQpSolution {
    /// A zero solution with the given dimensions.
    pub fn new(dims: &OcpQpDims) -> Self {
        let n = dims.horizon;
        let m = dims.soft_per_stage;
        Self {
            x: vec![State::zeros(); n + 1],
            u: vec![Input::zeros(); n],
            slack: vec![vec![0.0; m]; n],
            dyn_multiplier: vec![State::zeros(); n],
            soft_multiplier: vec![vec![0.0; m]; n],
            objective: 0.0,
        }
    }

    /// True when every state and input is finite.
    pub fn is_finite(&self) -> bool {
        self.x
            .iter()
            .flatten()
            .chain(self.u.iter().flatten())
            .all(|v| v.is_finite())
    }

    /// `(‖λ‖₁ + ‖μ‖₁) / count`: the mean magnitude of the dynamics and soft rows' multipliers.
    pub fn mean_multiplier(&self) -> f64 {
        let (mut sum, mut count) = (0.0, 0usize);
        for y in &self.dyn_multiplier {
            sum += y.lp_norm(1);
            count += y.len();
        }
        for m in self.soft_multiplier.iter().flatten() {
            sum += m.abs();
            count += 1;
        }
        if count == 0 { 0.0 } else { sum / count as f64 }
    }

    /// `max(‖λ‖∞, ‖μ‖∞)`: the largest multiplier of the dynamics and soft rows.
    pub fn largest_multiplier(&self) -> f64 {
        let dyn_max = self
            .dyn_multiplier
            .iter()
            .fold(0.0_f64, |a, y| a.max(y.amax()));
        let soft_max = self
            .soft_multiplier
            .iter()
            .flatten()
            .fold(0.0_f64, |a, &m| a.max(m.abs()));
        dyn_max.max(soft_max)
    }

    /// The largest slack.
    pub fn max_slack(&self) -> f64 {
        self.slack.iter().flatten().fold(0.0, |a, &s| a.max(s))
    }
}

/// What a successful QP solve reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpStats {
    /// Interior-point iterations.
    pub iterations: u32,
    /// True when the solver met only its reduced ("almost solved") tolerances.
    pub reduced_accuracy: bool,
}

/// Why a QP was not solved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum QpError {
    /// The instance holds NaN or infinity; nothing was attempted.
    #[error("QP data is not finite")]
    NonFiniteData,
    /// The solver proved the instance infeasible (should not happen with soft constraints).
    #[error("QP is infeasible ({0})")]
    Infeasible(String),
    /// The iteration or time limit ended the solve.
    #[error("QP iteration/time limit reached ({0})")]
    Limit(String),
    /// Numerical trouble (ill-conditioning, lack of progress).
    #[error("QP numerical failure ({0})")]
    Numerical(String),
    /// The backend could not be set up.
    #[error("QP setup failed: {0}")]
    Setup(String),
}

/// A QP solver for [`OcpQp`] instances of fixed dimensions.
pub trait QpBackend: Send {
    /// Short name for telemetry and benchmarks.
    fn name(&self) -> &'static str;
    /// Solves `qp`, writing into `out`. Must not allocate once warmed up.
    fn solve(&mut self, qp: &OcpQp, out: &mut OcpQpSolution) -> Result<QpStats, QpError>;
    /// The next solve starts cold even if it continues the last one (a backend that warm
    /// starts from its last solution must not, when the caller moved the linearisation
    /// elsewhere, e.g. to another side of an obstacle). Nothing to do for a backend that
    /// always starts cold.
    fn start_cold_next(&mut self) {}
}

const _: () = assert!(NU == 4);
