//! Mehrotra's predictor–corrector on the stage QP, with every Newton step solved by the
//! Riccati recursion of [`super::factor`].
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

use super::factor::{DynamicsShape, NotPositiveDefinite, Rhs, Riccati, StageHessian, Step};
use super::rows::{BOX_HI, BOX_LO, RATE_HI, RATE_LO, Rows};
use crate::ocp_qp::{OcpQp, QpError, QpStats};
use hexa_model::{Input, NU, State};

/// Fraction of the step to the boundary taken by the corrector.
const FRACTION_TO_BOUNDARY: f64 = 0.995;
/// The wide neighbourhood of the central path: `tᵢλᵢ ≥ γ μ`.
const CENTRALITY: f64 = 1e-3;
/// Step shortenings tried to stay in it.
const CENTRALITY_BACKTRACKS: usize = 10;
/// Least row slack and multiplier of a warm start.
const WARM_FLOOR: f64 = 1e-6;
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

/// How close an iterate is to optimal, each against its own scale.
#[derive(Debug, Clone, Copy)]
pub(super) struct Measures {
    /// `‖(r_e, r_p)‖∞`.
    pub primal: f64,
    /// `‖r_d‖∞`.
    pub dual: f64,
    /// `tᵀλ`.
    pub gap: f64,
    primal_scale: f64,
    dual_scale: f64,
    /// The objective at the iterate.
    pub objective: f64,
}

impl Measures {
    fn within(&self, tol: f64) -> bool {
        self.primal <= tol * self.primal_scale
            && self.dual <= tol * self.dual_scale
            && self.gap <= tol * self.objective.abs().max(1.0)
    }

    fn is_finite(&self) -> bool {
        self.primal.is_finite() && self.dual.is_finite() && self.gap.is_finite()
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
    inv_t: Vec<f64>,
    inv_lam: Vec<f64>,
    /// `(x̂, u_prev)` of the last solved QP: a QP with the same pair is the next SQP iteration
    /// of the same tick, warm-started from that solution.
    last: Option<(State, Input)>,
    primal_data_scale: f64,
    dual_data_scale: f64,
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
            rows,
        }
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
        self.riccati.set_shape(DynamicsShape::of(&qp.a));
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
                    self.initialise(qp);
                    self.iterate(qp, tolerance, max_iterations)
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
        loop {
            let measures = self.residuals(qp, reduced);
            if !measures.is_finite() {
                return Err(QpError::Numerical(format!(
                    "non-finite residuals after {iterations} iterations"
                )));
            }
            if measures.within(tolerance) {
                let stats = QpStats {
                    iterations,
                    reduced_accuracy: false,
                };
                return self.finite_solution(stats, measures.objective);
            }
            if iterations >= max_iterations {
                if measures.within(reduced) {
                    let stats = QpStats {
                        iterations,
                        reduced_accuracy: true,
                    };
                    return self.finite_solution(stats, measures.objective);
                }
                return Err(QpError::Limit(format!(
                    "{iterations} iterations: primal {:.1e}, dual {:.1e}, gap {:.1e}",
                    measures.primal, measures.dual, measures.gap
                )));
            }
            self.build_hessians(qp);
            // Near the solution `λ/t` spans more than f64 resolves; the iterate is then as good
            // as this precision allows, and it is returned when it meets the reduced tolerance.
            let reduced_stats = QpStats {
                iterations,
                reduced_accuracy: true,
            };
            if let Err(NotPositiveDefinite { stage }) =
                self.riccati.factorise(&qp.a, &qp.b, &self.hess)
            {
                if measures.within(reduced) {
                    return self.finite_solution(reduced_stats, measures.objective);
                }
                return Err(QpError::Numerical(format!(
                    "ill-conditioned: the Riccati factor lost positive definiteness at stage \
                     {stage} (iteration {iterations})"
                )));
            }
            let alpha = self.predictor_corrector(qp);
            if !(alpha.is_finite() && alpha >= MIN_STEP) {
                if measures.within(reduced) {
                    return self.finite_solution(reduced_stats, measures.objective);
                }
                return Err(QpError::Numerical(format!(
                    "no progress: step {alpha:.1e} at iteration {iterations}"
                )));
            }
            self.take_step(alpha);
            iterations += 1;
        }
    }

    /// Inputs at `u_prev` within the bounds, states rolled out (so `r_e = 0`), slacks that
    /// meet their rows, then row slacks pushed off the boundary (input rows by `du`, soft rows
    /// by 1) and positive multipliers.
    fn initialise(&mut self, qp: &OcpQp) {
        let u0 = qp
            .u_prev
            .zip_zip_map(&qp.u_lo, &qp.u_hi, |p, lo, hi| p.clamp(lo, hi));
        let it = &mut self.it;
        it.x[0] = qp.x0;
        for k in 0..self.n {
            it.u[k] = u0;
            it.x[k + 1] = qp.a[k] * it.x[k] + qp.b[k] * u0 + qp.c[k];
            it.y[k] = State::zeros();
        }
        for idx in 0..self.n * self.m {
            let k = idx / self.m + 1;
            let short = self.rows.h[idx] - self.rows.g[idx].dot(&it.x[k]);
            it.s[idx] = short.max(0.0) + 1.0;
        }
        self.rows.eval(qp, (&it.x, &it.u, &it.s), true, &mut it.t);
        // Input rows start at the complementarity `μ₀ = max(1, ρ)/10`, near the soft rows'
        // (which start dual feasible, `λ = ρ/2`, `t ≥ 1`): balanced products save about a third
        // of the iterations on the paper's QPs against `λ = 1`.
        let mu0 = 0.1 * qp.slack_penalty.max(1.0);
        for k in 0..self.n {
            for block in [BOX_LO, BOX_HI, RATE_LO, RATE_HI] {
                for i in 0..NU {
                    let r = Rows::input(k, block, i);
                    it.t[r] = it.t[r].max(qp.du_max[i]);
                    it.lam[r] = mu0 / it.t[r];
                }
            }
        }
        let half = 0.5 * qp.slack_penalty.max(1.0);
        for idx in 0..self.n * self.m {
            let r = self.rows.soft(idx);
            for row in [r, r + 1] {
                it.t[row] = it.t[row].max(1.0);
                it.lam[row] = half;
            }
        }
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

    /// The last solution with the states rolled out through the new dynamics, its row slacks
    /// and multipliers lifted so every product `tᵢλᵢ` is at least `μ_w` (the smaller of the
    /// pair moves: an active row keeps its multiplier, an inactive one its slack).
    fn initialise_warm(&mut self, qp: &OcpQp) {
        let it = &mut self.it;
        it.x[0] = qp.x0;
        for k in 0..self.n {
            it.x[k + 1] = qp.a[k] * it.x[k] + qp.b[k] * it.u[k] + qp.c[k];
        }
        for s in it.s.iter_mut() {
            *s = s.max(0.0);
        }
        // 1e-3 of the cold start's μ₀ (1e-1…1e-4 measured alike on paper-sim; 1e-3 was best).
        let mu_w = 1e-4 * qp.slack_penalty.max(1.0);
        self.rows.eval(qp, (&it.x, &it.u, &it.s), true, &mut it.t);
        for (t, lam) in it.t.iter_mut().zip(it.lam.iter_mut()) {
            *t = t.max(WARM_FLOOR);
            *lam = lam.max(WARM_FLOOR);
            if *t * *lam < mu_w {
                if *t < *lam {
                    *t = mu_w / *lam;
                } else {
                    *lam = mu_w / *t;
                }
            }
        }
    }

    /// All residuals at the current iterate, and the scales they are judged against. The
    /// scales need a pass over the iterate, made only once the gap is within `loosest` (they
    /// only loosen the test, and before that it fails on the gap anyway).
    fn residuals(&mut self, qp: &OcpQp, loosest: f64) -> Measures {
        let (n, m) = (self.n, self.m);
        let it = &self.it;
        self.rows
            .eval(qp, (&it.x, &it.u, &it.s), true, &mut self.rp);
        let mut primal: f64 = 0.0;
        let mut gap = 0.0;
        for ((rp, t), lam) in self.rp.iter_mut().zip(&it.t).zip(&it.lam) {
            *rp -= t;
            primal = primal.max(rp.abs());
            gap += t * lam;
        }
        let objective = objective(qp, it);
        let scaled = gap <= loosest * objective.abs().max(1.0);
        let mut primal_scale = self.primal_data_scale;
        for k in 0..n {
            let ax = qp.a[k] * it.x[k] + qp.b[k] * it.u[k];
            self.re[k] = it.x[k + 1] - ax - qp.c[k];
            primal = primal.max(self.re[k].amax());
            if scaled {
                primal_scale = primal_scale.max(ax.amax()).max(it.x[k + 1].amax());
            }
        }
        if scaled {
            primal_scale = primal_scale.max(it.s.iter().fold(0.0, |a, s| a.max(s.abs())));
        }

        self.gx.fill(State::zeros());
        self.gu.fill(Input::zeros());
        self.gs.fill(0.0);
        self.rows
            .add_transpose(&it.lam, &mut self.gx, &mut self.gu, &mut self.gs);
        let mut dual: f64 = 0.0;
        let mut dual_scale = self.dual_data_scale;
        for k in 1..=n {
            let qx = qp.q_diag[k].component_mul(&it.x[k]);
            let mut ety = it.y[k - 1];
            if k < n {
                ety -= qp.a[k].tr_mul(&it.y[k]);
            }
            self.rd_x[k] = qx + qp.q[k] + ety - self.gx[k];
            dual = dual.max(self.rd_x[k].amax());
            if scaled {
                dual_scale = dual_scale
                    .max(qx.amax())
                    .max(ety.amax())
                    .max(self.gx[k].amax());
            }
        }
        for k in 0..n {
            let ru = qp.r_diag[k].component_mul(&it.u[k]);
            let ety = qp.b[k].tr_mul(&it.y[k]);
            self.rd_u[k] = ru + qp.r[k] - ety - self.gu[k];
            dual = dual.max(self.rd_u[k].amax());
            if scaled {
                dual_scale = dual_scale
                    .max(ru.amax())
                    .max(ety.amax())
                    .max(self.gu[k].amax());
            }
        }
        for idx in 0..n * m {
            self.rd_s[idx] = qp.slack_penalty - self.gs[idx];
            dual = dual.max(self.rd_s[idx].abs());
            if scaled {
                dual_scale = dual_scale.max(self.gs[idx].abs());
            }
        }
        Measures {
            primal,
            dual,
            gap,
            primal_scale,
            dual_scale,
            objective,
        }
    }

    /// The parts of the scales that depend on the data only (once per solve).
    fn data_scales(&mut self, qp: &OcpQp) {
        let mut p = qp
            .x0
            .amax()
            .max(1.0)
            .max(qp.u_lo.amax())
            .max(qp.u_hi.amax())
            .max(qp.du_max.amax())
            .max(self.rows.h.iter().fold(0.0, |a, h| a.max(h.abs())));
        let mut d = qp.slack_penalty.abs().max(1.0);
        for k in 0..self.n {
            p = p.max(qp.c[k].amax());
            d = d.max(qp.r[k].amax());
        }
        for q in &qp.q {
            d = d.max(q.amax());
        }
        self.primal_data_scale = p;
        self.dual_data_scale = d;
    }

    /// `Σ = λ / t` and the stage Hessians of the Newton subproblem.
    fn build_hessians(&mut self, qp: &OcpQp) {
        let it = &self.it;
        for ((s, (inv, inv_lam)), (lam, t)) in self
            .sigma
            .iter_mut()
            .zip(self.inv_t.iter_mut().zip(self.inv_lam.iter_mut()))
            .zip(it.lam.iter().zip(&it.t))
        {
            *inv = 1.0 / t;
            *inv_lam = 1.0 / lam;
            *s = lam * *inv;
        }
        let sigma = &self.sigma;
        for k in 0..self.n {
            let mut ru = qp.r_diag[k];
            let mut dv = Input::zeros();
            for i in 0..NU {
                let boxes = sigma[Rows::input(k, BOX_LO, i)] + sigma[Rows::input(k, BOX_HI, i)];
                let rates = sigma[Rows::input(k, RATE_LO, i)] + sigma[Rows::input(k, RATE_HI, i)];
                ru[i] += boxes;
                if k > 0 {
                    dv[i] = rates;
                } else {
                    ru[i] += rates;
                }
            }
            self.hess[k].ru = ru;
            self.hess[k].dv = dv;
        }
        for k in 0..=self.n {
            self.hess[k].qx = nalgebra::SMatrix::from_diagonal(&qp.q_diag[k]);
        }
        for idx in 0..self.n * self.m {
            let k = idx / self.m + 1;
            let r = self.rows.soft(idx);
            let (s1, s2) = (sigma[r], sigma[r + 1]);
            let g = &self.rows.g[idx];
            let w = s1 * s2 / (s1 + s2);
            for &i in self.rows.soft_columns() {
                for &j in self.rows.soft_columns() {
                    self.hess[k].qx[(i, j)] += w * g[i] * g[j];
                }
            }
        }
    }

    /// The predictor and the corrector on the current factorisation; returns the step length
    /// and leaves the corrector direction in `self.dir`.
    fn predictor_corrector(&mut self, qp: &OcpQp) -> f64 {
        let nr = self.rc.len() as f64;
        for ((rc, t), lam) in self.rc.iter_mut().zip(&self.it.t).zip(&self.it.lam) {
            *rc = t * lam;
        }
        let mu = self.rc.iter().sum::<f64>() / nr;
        let mut aff = std::mem::replace(&mut self.aff, Iterate::empty());
        // The predictor only feeds μ_aff and the corrector's Δt∘Δλ: no Δy unless refined.
        let refine = self.refinement.enabled;
        self.direction(qp, &mut aff, refine);
        self.refine(qp, &mut aff);
        let alpha_aff = max_step(&aff, &self.inv_t, &self.inv_lam).min(1.0);
        let mu_aff = products(&self.it, &aff, alpha_aff).0 / nr;
        let target = (mu_aff / mu).powi(3) * mu;
        for ((rc, (t, lam)), (dt, dlam)) in self
            .rc
            .iter_mut()
            .zip(self.it.t.iter().zip(&self.it.lam))
            .zip(aff.t.iter().zip(&aff.lam))
        {
            *rc = t * lam + dt * dlam - target;
        }
        self.aff = aff;
        let mut dir = std::mem::replace(&mut self.dir, Iterate::empty());
        self.direction(qp, &mut dir, true);
        self.refine(qp, &mut dir);
        let mut alpha =
            (FRACTION_TO_BOUNDARY * max_step(&dir, &self.inv_t, &self.inv_lam)).min(1.0);
        // Stay in the wide neighbourhood tᵢλᵢ ≥ γ μ: a row whose product collapses far below
        // the others drives λ/t past what f64 can factorise.
        for _ in 0..CENTRALITY_BACKTRACKS {
            if self.is_central(&dir, alpha) {
                break;
            }
            alpha *= 0.8;
        }
        self.dir = dir;
        alpha
    }

    /// True when every product `(t + αΔt)ᵢ(λ + αΔλ)ᵢ ≥ γ μ(α)`.
    fn is_central(&self, d: &Iterate, alpha: f64) -> bool {
        let (sum, least) = products(&self.it, d, alpha);
        least >= CENTRALITY * sum / self.it.t.len() as f64
    }

    /// The Newton direction for the complementarity residual in `self.rc` (`Δy` only when
    /// `costate`).
    fn direction(&mut self, qp: &OcpQp, d: &mut Iterate, costate: bool) {
        let (n, m) = (self.n, self.m);
        let it = &self.it;
        for ((g, (rc, rp)), (lam, inv)) in self
            .gamma
            .iter_mut()
            .zip(self.rc.iter().zip(&self.rp))
            .zip(it.lam.iter().zip(&self.inv_t))
        {
            *g = (rc + lam * rp) * inv;
        }
        self.gx.copy_from_slice(&self.rd_x);
        self.gu.copy_from_slice(&self.rd_u);
        self.gs.copy_from_slice(&self.rd_s);
        self.rows
            .add_transpose(&self.gamma, &mut self.gx, &mut self.gu, &mut self.gs);
        for idx in 0..n * m {
            let k = idx / m + 1;
            let r = self.rows.soft(idx);
            let (s1, s2) = (self.sigma[r], self.sigma[r + 1]);
            self.gx[k] -= self.rows.g[idx] * (s1 * self.gs[idx] / (s1 + s2));
        }
        for k in 0..n {
            self.chat[k] = -self.re[k];
        }
        d.x[0] = State::zeros();
        self.riccati.solve(
            &qp.a,
            &qp.b,
            &Rhs {
                gx: &self.gx,
                gu: &self.gu,
                chat: &self.chat,
            },
            &mut Step {
                dx: &mut d.x,
                du: &mut d.u,
                dy: costate.then_some(&mut d.y[..]),
            },
        );
        for idx in 0..n * m {
            let k = idx / m + 1;
            let r = self.rows.soft(idx);
            let (s1, s2) = (self.sigma[r], self.sigma[r + 1]);
            d.s[idx] = -(s1 * self.rows.g[idx].dot(&d.x[k]) + self.gs[idx]) / (s1 + s2);
        }
        self.rows.eval(qp, (&d.x, &d.u, &d.s), false, &mut d.t);
        for ((dt, dlam), ((rp, rc), (lam, inv))) in d.t.iter_mut().zip(d.lam.iter_mut()).zip(
            self.rp
                .iter()
                .zip(&self.rc)
                .zip(it.lam.iter().zip(&self.inv_t)),
        ) {
            *dt += rp;
            *dlam = -(rc + lam * *dt) * inv;
        }
    }

    /// One step of iterative refinement (when enabled): the residual of the full Newton
    /// system at `d` becomes the right-hand side of a correction on the same factorisation.
    /// It restores the dual residual once `t` of the active rows nears rounding level.
    fn refine(&mut self, qp: &OcpQp, d: &mut Iterate) {
        if !self.refinement.enabled {
            return;
        }
        let (n, m) = (self.n, self.m);
        self.gx.fill(State::zeros());
        self.gu.fill(Input::zeros());
        self.gs.fill(0.0);
        self.rows
            .add_transpose(&d.lam, &mut self.gx, &mut self.gu, &mut self.gs);
        let r = &mut self.refinement;
        for k in 1..=n {
            let mut v =
                self.rd_x[k] + qp.q_diag[k].component_mul(&d.x[k]) + d.y[k - 1] - self.gx[k];
            if k < n {
                v -= qp.a[k].tr_mul(&d.y[k]);
            }
            r.x[k] = v;
        }
        for k in 0..n {
            r.u[k] = self.rd_u[k] + qp.r_diag[k].component_mul(&d.u[k])
                - qp.b[k].tr_mul(&d.y[k])
                - self.gu[k];
            r.e[k] = self.re[k] + d.x[k + 1] - qp.a[k] * d.x[k] - qp.b[k] * d.u[k];
        }
        for idx in 0..n * m {
            r.s[idx] = self.rd_s[idx] - self.gs[idx];
        }
        self.rows.eval(qp, (&d.x, &d.u, &d.s), false, &mut r.p);
        for i in 0..r.p.len() {
            r.p[i] += self.rp[i] - d.t[i];
            r.c[i] = self.rc[i] + self.it.lam[i] * d.t[i] + self.it.t[i] * d.lam[i];
        }
        self.swap_rhs();
        let mut c = std::mem::replace(&mut self.refinement.correction, Iterate::empty());
        self.direction(qp, &mut c, true);
        self.swap_rhs();
        for (v, dv) in d.x.iter_mut().zip(&c.x) {
            *v += dv;
        }
        for (v, dv) in d.u.iter_mut().zip(&c.u) {
            *v += dv;
        }
        for (v, dv) in d.y.iter_mut().zip(&c.y) {
            *v += dv;
        }
        for (v, dv) in d.s.iter_mut().zip(&c.s) {
            *v += dv;
        }
        for (v, dv) in d.t.iter_mut().zip(&c.t) {
            *v += dv;
        }
        for (v, dv) in d.lam.iter_mut().zip(&c.lam) {
            *v += dv;
        }
        self.refinement.correction = c;
    }

    /// Exchanges the Newton system's right-hand side with the refinement residual.
    fn swap_rhs(&mut self) {
        let r = &mut self.refinement;
        std::mem::swap(&mut self.rd_x, &mut r.x);
        std::mem::swap(&mut self.rd_u, &mut r.u);
        std::mem::swap(&mut self.rd_s, &mut r.s);
        std::mem::swap(&mut self.re, &mut r.e);
        std::mem::swap(&mut self.rp, &mut r.p);
        std::mem::swap(&mut self.rc, &mut r.c);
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

/// `Σᵢ (t + αΔt)ᵢ(λ + αΔλ)ᵢ` and the least of those products.
fn products(it: &Iterate, d: &Iterate, alpha: f64) -> (f64, f64) {
    let mut sum = 0.0;
    let mut least = f64::INFINITY;
    for ((t, lam), (dt, dlam)) in it.t.iter().zip(&it.lam).zip(d.t.iter().zip(&d.lam)) {
        let p = (t + alpha * dt) * (lam + alpha * dlam);
        sum += p;
        if p < least {
            least = p;
        }
    }
    (sum, least)
}

/// `½ xᵀQx + qᵀx + ½ uᵀRu + rᵀu + ρ Σ s` at `it`.
fn objective(qp: &OcpQp, it: &Iterate) -> f64 {
    let mut f = 0.0;
    for k in 1..it.x.len() {
        let x = &it.x[k];
        f += (0.5 * qp.q_diag[k].component_mul(x) + qp.q[k]).dot(x);
    }
    for (k, u) in it.u.iter().enumerate() {
        f += (0.5 * qp.r_diag[k].component_mul(u) + qp.r[k]).dot(u);
    }
    f + qp.slack_penalty * it.s.iter().sum::<f64>()
}

/// The largest `α` keeping `t + αΔt ≥ 0` and `λ + αΔλ ≥ 0` (infinite when nothing binds),
/// as `1 / maxᵢ(−Δvᵢ / vᵢ)` — a branch-free reduction (`inv_t`, `inv_lam` hold `1/t`, `1/λ`).
fn max_step(d: &Iterate, inv_t: &[f64], inv_lam: &[f64]) -> f64 {
    let mut worst: f64 = 0.0;
    for (dt, inv) in d.t.iter().zip(inv_t) {
        let r = -dt * inv;
        if r > worst {
            worst = r;
        }
    }
    for (dl, inv) in d.lam.iter().zip(inv_lam) {
        let r = -dl * inv;
        if r > worst {
            worst = r;
        }
    }
    if worst > 0.0 {
        1.0 / worst
    } else {
        f64::INFINITY
    }
}
