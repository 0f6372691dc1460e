//! Mehrotra's predictor–corrector on the stage QP, with every Newton step solved by the
//! Riccati recursion of [`super::factor`]: the loop and the workspace here; the starting points
//! ([`start`]), the residuals and stopping test ([`residuals`]), the Newton step ([`newton`])
//! and iterative refinement ([`refine`]) beside it.
//!
//! With inequality rows `C w − d − t = 0`, `t ≥ 0`, multipliers `λ ≥ 0`, dynamics rows
//! `E w = e` with multipliers `y`, the residuals are
//! ```text
//! r_d = H w + h + Eᵀ y − Cᵀ λ,   r_e = E w − e,   r_p = C w − d − t,   r_c = t ∘ λ − σ μ
//! ```
//! and the Newton step eliminates `Δt = C Δw + r_p`, `Δλ = −(r_c + λ ∘ Δt) / t`, leaving
//! ```text
//! (H + Cᵀ Σ C) Δw + Eᵀ Δy = −(r_d + Cᵀ γ),   E Δw = −r_e,   Σ = λ / t,  γ = (r_c + λ ∘ r_p) / t
//! ```
//! an LQ problem once each slack `s` is eliminated from its two rows
//! (`σ₁, σ₂` the weights of `gᵀx + s − h ≥ 0` and `s ≥ 0`, `g̃ₛ` the slack's gradient):
//! ```text
//! Δs = −(σ₁ gᵀΔx + g̃ₛ) / (σ₁ + σ₂),   Qx += σ₁σ₂/(σ₁+σ₂) g gᵀ,   g̃x −= σ₁ g̃ₛ/(σ₁+σ₂) g
//! ```
//! The predictor solves with `r_c = t ∘ λ`; the corrector with
//! `r_c = t ∘ λ + Δt_aff ∘ Δλ_aff − σ μ`, `σ = (μ_aff / μ)³`, on the same factorisation.
//!
//! **Stopping test**, relative to the data and the iterate (so it neither stalls on long
//! horizons nor passes early on small ones): `‖(r_e, r_p)‖∞ ≤ ε·max(1, ‖x̂, c, bounds, h, w‖∞)`,
//! `‖r_d‖∞ ≤ ε·max(1, ‖h‖∞, ‖Hw‖∞, ‖Eᵀy‖∞, ‖Cᵀλ‖∞)` and `tᵀλ ≤ ε·max(1, |f|)`.

mod newton;
mod refine;
mod residuals;
mod start;

use residuals::Measures;

use super::factor::{DynamicsShape, NotPositiveDefinite, Riccati, StageHessian};
use super::rows::Rows;
use crate::ocp_qp::{OcpQp, QpError, QpStats};
use hexa_model::{Input, State};

/// A step shorter than this makes no progress.
const MIN_STEP: f64 = 1e-12;

/// Primal and dual variables (also used for a direction).
pub(super) struct Iterate {
    /// `x₀..x_N`.
    pub x: Vec<State>,
    /// `u₀..u_{N−1}`.
    pub u: Vec<Input>,
    /// Slacks at `(k−1)·m + j`.
    pub s: Vec<f64>,
    /// Dynamics multipliers `y₀..y_{N−1}` (`∇f + Eᵀy − Cᵀλ = 0`).
    pub y: Vec<State>,
    /// Row slacks `t = C w − d` at a solution.
    pub t: Vec<f64>,
    /// Row multipliers `λ ≥ 0`.
    pub lam: Vec<f64>,
}

impl Iterate {
    fn new(n: usize, m: usize, rows: usize) -> Self {
        Self {
            x: vec![State::zeros(); n + 1],
            u: vec![Input::zeros(); n],
            s: vec![0.0; n * m],
            y: vec![State::zeros(); n],
            t: vec![0.0; rows],
            lam: vec![0.0; rows],
        }
    }

    fn empty() -> Self {
        Self {
            x: Vec::new(),
            u: Vec::new(),
            s: Vec::new(),
            y: Vec::new(),
            t: Vec::new(),
            lam: Vec::new(),
        }
    }
}

/// The interior-point method's whole workspace, allocated once for fixed dimensions.
pub(super) struct Ipm {
    n: usize,
    m: usize,
    rows: Rows,
    /// The current iterate (the solution after a successful solve).
    pub it: Iterate,
    aff: Iterate,
    dir: Iterate,
    rp: Vec<f64>,
    rc: Vec<f64>,
    gamma: Vec<f64>,
    sigma: Vec<f64>,
    rd_x: Vec<State>,
    rd_u: Vec<Input>,
    rd_s: Vec<f64>,
    re: Vec<State>,
    gx: Vec<State>,
    gu: Vec<Input>,
    gs: Vec<f64>,
    chat: Vec<State>,
    hess: Vec<StageHessian>,
    riccati: Riccati,
    refinement: Refinement,
    /// The best iterate within the reduced tolerance so far, its score and objective.
    best: Iterate,
    best_score: f64,
    best_objective: f64,
    /// How the products with `Aₖ` are formed for the QP being solved.
    shape: DynamicsShape,
    inv_t: Vec<f64>,
    inv_lam: Vec<f64>,
    /// `(x̂, u_prev)` of the last solved QP: a QP with the same pair is the next SQP iteration
    /// of the same tick, warm-started from that solution.
    last: Option<(State, Input)>,
    primal_data_scale: f64,
    dual_data_scale: f64,
    /// Iterations of the current (or last) call of `iterate`.
    iterations: u32,
}

/// Buffers for one step of iterative refinement: the Newton system's residual at a computed
/// direction, and the correction.
struct Refinement {
    enabled: bool,
    x: Vec<State>,
    u: Vec<Input>,
    s: Vec<f64>,
    e: Vec<State>,
    p: Vec<f64>,
    c: Vec<f64>,
    correction: Iterate,
}

impl Ipm {
    pub(super) fn new(n: usize, m: usize, soft_columns: &[usize]) -> Self {
        let rows = Rows::new(n, m, soft_columns);
        let nr = rows.count();
        Self {
            n,
            m,
            it: Iterate::new(n, m, nr),
            aff: Iterate::new(n, m, nr),
            dir: Iterate::new(n, m, nr),
            rp: vec![0.0; nr],
            rc: vec![0.0; nr],
            gamma: vec![0.0; nr],
            sigma: vec![0.0; nr],
            rd_x: vec![State::zeros(); n + 1],
            rd_u: vec![Input::zeros(); n],
            rd_s: vec![0.0; n * m],
            re: vec![State::zeros(); n],
            gx: vec![State::zeros(); n + 1],
            gu: vec![Input::zeros(); n],
            gs: vec![0.0; n * m],
            chat: vec![State::zeros(); n],
            hess: vec![StageHessian::zero(); n + 1],
            riccati: Riccati::new(n),
            shape: DynamicsShape::Dense,
            best: Iterate::new(n, m, nr),
            best_score: f64::INFINITY,
            best_objective: 0.0,
            refinement: Refinement {
                enabled: false,
                x: vec![State::zeros(); n + 1],
                u: vec![Input::zeros(); n],
                s: vec![0.0; n * m],
                e: vec![State::zeros(); n],
                p: vec![0.0; nr],
                c: vec![0.0; nr],
                correction: Iterate::new(n, m, nr),
            },
            inv_t: vec![0.0; nr],
            inv_lam: vec![0.0; nr],
            last: None,
            primal_data_scale: 1.0,
            dual_data_scale: 1.0,
            iterations: 0,
            rows,
        }
    }

    /// The next solve starts cold whatever the last one was.
    pub(super) fn start_cold_next(&mut self) {
        self.last = None;
    }

    /// Index of the first row of soft slot `idx` (its multiplier is the soft row's).
    pub(super) fn soft_row(&self, idx: usize) -> usize {
        self.rows.soft(idx)
    }

    /// Runs the method from a fresh starting point; on success `self.it` holds the solution.
    pub(super) fn solve(
        &mut self,
        qp: &OcpQp,
        tolerance: f64,
        max_iterations: u32,
        refine: bool,
    ) -> Result<(QpStats, f64), QpError> {
        self.refinement.enabled = refine;
        self.rows.load(qp);
        self.shape = DynamicsShape::of(&qp.a);
        self.riccati.set_shape(self.shape);
        self.data_scales(qp);
        let warm = self
            .last
            .is_some_and(|(x0, u_prev)| x0 == qp.x0 && u_prev == qp.u_prev);
        self.last = None;
        let result = if warm {
            self.initialise_warm(qp);
            match self.iterate(qp, tolerance, max_iterations) {
                Ok(done) => Ok(done),
                Err(_) => {
                    // The warm attempt's iterations are spent too: they are counted.
                    let spent = self.iterations;
                    self.initialise(qp);
                    self.iterate(qp, tolerance, max_iterations)
                        .map(|(stats, objective)| {
                            let stats = QpStats {
                                iterations: stats.iterations + spent,
                                ..stats
                            };
                            (stats, objective)
                        })
                }
            }
        } else {
            self.initialise(qp);
            self.iterate(qp, tolerance, max_iterations)
        };
        if result.is_ok() {
            self.last = Some((qp.x0, qp.u_prev));
        }
        result
    }

    /// The predictor–corrector iterations from the starting point in `self.it`.
    fn iterate(
        &mut self,
        qp: &OcpQp,
        tolerance: f64,
        max_iterations: u32,
    ) -> Result<(QpStats, f64), QpError> {
        let reduced = tolerance.sqrt().min(1e-4).max(tolerance);
        let mut iterations = 0;
        self.iterations = 0;
        self.best_score = f64::INFINITY;
        loop {
            let measures = self.residuals(qp, reduced);
            if !measures.is_finite() {
                return self.best_or(
                    iterations,
                    QpError::Numerical(format!(
                        "non-finite residuals after {iterations} iterations"
                    )),
                );
            }
            if measures.within(tolerance) {
                let stats = QpStats {
                    iterations,
                    reduced_accuracy: false,
                };
                return self.finite_solution(stats, measures.objective);
            }
            // Near the solution `λ/t` spans more than f64 resolves and a step can make the dual
            // residual worse; the best iterate within the reduced tolerance is kept, and returned
            // (as `reduced_accuracy`) if the method stops short of the tolerance.
            if measures.within(reduced) && measures.score() < self.best_score {
                self.keep_best(&measures);
            }
            if iterations >= max_iterations {
                return self.best_or(
                    iterations,
                    QpError::Limit(format!(
                        "{iterations} iterations: primal {:.1e}, dual {:.1e}, gap {:.1e}",
                        measures.primal, measures.dual, measures.gap
                    )),
                );
            }
            self.build_hessians(qp);
            if let Err(NotPositiveDefinite { stage }) =
                self.riccati.factorise(&qp.a, &qp.b, &self.hess)
            {
                return self.best_or(
                    iterations,
                    QpError::Numerical(format!(
                        "ill-conditioned: the Riccati factor lost positive definiteness at stage \
                         {stage} (iteration {iterations}; primal {:.1e}, dual {:.1e}, gap {:.1e})",
                        measures.primal, measures.dual, measures.gap
                    )),
                );
            }
            let alpha = self.predictor_corrector(qp);
            if !(alpha.is_finite() && alpha >= MIN_STEP) {
                return self.best_or(
                    iterations,
                    QpError::Numerical(format!(
                        "no progress: step {alpha:.1e} at iteration {iterations}"
                    )),
                );
            }
            self.take_step(alpha);
            iterations += 1;
            self.iterations = iterations;
        }
    }

    /// Copies the iterate as the best one within the reduced tolerance.
    fn keep_best(&mut self, measures: &Measures) {
        let (b, it) = (&mut self.best, &self.it);
        b.x.copy_from_slice(&it.x);
        b.u.copy_from_slice(&it.u);
        b.s.copy_from_slice(&it.s);
        b.y.copy_from_slice(&it.y);
        b.t.copy_from_slice(&it.t);
        b.lam.copy_from_slice(&it.lam);
        self.best_score = measures.score();
        self.best_objective = measures.objective;
    }

    /// The best iterate within the reduced tolerance as a `reduced_accuracy` solution, or
    /// `error` when there is none.
    fn best_or(&mut self, iterations: u32, error: QpError) -> Result<(QpStats, f64), QpError> {
        if !self.best_score.is_finite() {
            return Err(error);
        }
        std::mem::swap(&mut self.it, &mut self.best);
        let stats = QpStats {
            iterations,
            reduced_accuracy: true,
        };
        self.finite_solution(stats, self.best_objective)
    }

    /// The solution in `self.it`, unless any of it is not finite (the residual norms ignore a
    /// NaN, so this is checked once at the end).
    fn finite_solution(&self, stats: QpStats, objective: f64) -> Result<(QpStats, f64), QpError> {
        let it = &self.it;
        let finite =
            it.x.iter()
                .chain(&it.y)
                .all(|v| v.iter().all(|e| e.is_finite()))
                && it.u.iter().all(|v| v.iter().all(|e| e.is_finite()))
                && it.s.iter().chain(&it.lam).all(|e| e.is_finite())
                && objective.is_finite();
        if finite {
            Ok((stats, objective))
        } else {
            Err(QpError::Numerical("the solution is not finite".into()))
        }
    }

    fn take_step(&mut self, alpha: f64) {
        let (it, d) = (&mut self.it, &self.dir);
        for (x, dx) in it.x.iter_mut().zip(&d.x) {
            *x += dx * alpha;
        }
        for (u, du) in it.u.iter_mut().zip(&d.u) {
            *u += du * alpha;
        }
        for (y, dy) in it.y.iter_mut().zip(&d.y) {
            *y += dy * alpha;
        }
        for (s, ds) in it.s.iter_mut().zip(&d.s) {
            *s += alpha * ds;
        }
        for (t, dt) in it.t.iter_mut().zip(&d.t) {
            *t += alpha * dt;
        }
        for (lam, dlam) in it.lam.iter_mut().zip(&d.lam) {
            *lam += alpha * dlam;
        }
    }
}
