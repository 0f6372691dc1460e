//! One Newton step: the barrier Hessians, the predictor and the corrector on one factorisation,
//! the step length (fraction to the boundary, centrality safeguard).

use super::{Ipm, Iterate};
use crate::ocp_qp::OcpQp;
use crate::riccati::factor::{Rhs, Step};
use crate::riccati::rows::{BOX_HI, BOX_LO, RATE_HI, RATE_LO, Rows};
use hexa_model::{Input, NU, State};

/// Fraction of the step to the boundary taken by the corrector.
const FRACTION_TO_BOUNDARY: f64 = 0.995;
/// The wide neighbourhood of the central path: `tᵢλᵢ ≥ γ μ`.
const CENTRALITY: f64 = 1e-3;
/// Step shortenings tried to stay in it.
const CENTRALITY_BACKTRACKS: usize = 10;

impl Ipm {
    /// `Σ = λ / t` and the stage Hessians of the Newton subproblem.
    pub(super) fn build_hessians(&mut self, qp: &OcpQp) {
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
        for (idx, k) in self.rows.slots() {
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
    pub(super) fn predictor_corrector(&mut self, qp: &OcpQp) -> f64 {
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
    pub(super) fn is_central(&self, d: &Iterate, alpha: f64) -> bool {
        let (sum, least) = products(&self.it, d, alpha);
        least >= CENTRALITY * sum / self.it.t.len() as f64
    }

    /// The Newton direction for the complementarity residual in `self.rc` (`Δy` only when
    /// `costate`).
    pub(super) fn direction(&mut self, qp: &OcpQp, d: &mut Iterate, costate: bool) {
        let n = self.n;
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
        for (idx, k) in self.rows.slots() {
            let r = self.rows.soft(idx);
            let (s1, s2) = (self.sigma[r], self.sigma[r + 1]);
            self.rows
                .add_g(idx, -s1 * self.gs[idx] / (s1 + s2), &mut self.gx[k]);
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
        for (idx, k) in self.rows.slots() {
            let r = self.rows.soft(idx);
            let (s1, s2) = (self.sigma[r], self.sigma[r + 1]);
            d.s[idx] = -(s1 * self.rows.g_dot(idx, &d.x[k]) + self.gs[idx]) / (s1 + s2);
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
