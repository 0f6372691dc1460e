//! The residuals of the KKT conditions, the objective, and the scales of the stopping test.

use super::{Ipm, Iterate};
use crate::ocp_qp::OcpQp;
use hexa_model::{Input, State};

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
    /// All three tests pass at tolerance `tol`.
    pub(super) fn within(&self, tol: f64) -> bool {
        self.primal <= tol * self.primal_scale
            && self.dual <= tol * self.dual_scale
            && self.gap <= tol * self.objective.abs().max(1.0)
    }

    /// The worst of the three tests' ratios (≤ tol ⇔ `within(tol)`).
    pub(super) fn score(&self) -> f64 {
        (self.primal / self.primal_scale)
            .max(self.dual / self.dual_scale)
            .max(self.gap / self.objective.abs().max(1.0))
    }

    /// No residual is infinite or NaN (the returned solution is checked separately).
    pub(super) fn is_finite(&self) -> bool {
        self.primal.is_finite() && self.dual.is_finite() && self.gap.is_finite()
    }
}

impl Ipm {
    /// All residuals at the current iterate, and the scales they are judged against. The
    /// scales need a pass over the iterate, made only once the gap is within `loosest` (they
    /// only loosen the test, and before that it fails on the gap anyway).
    pub(super) fn residuals(&mut self, qp: &OcpQp, loosest: f64) -> Measures {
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
            let ax = self.shape.a_v(&qp.a[k], &it.x[k]) + qp.b[k] * it.u[k];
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
                ety -= self.shape.at_v(&qp.a[k], &it.y[k]);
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
    pub(super) fn data_scales(&mut self, qp: &OcpQp) {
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
