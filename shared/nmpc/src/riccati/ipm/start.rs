//! Starting points: a cold start from the data, and a warm start from the last solution.

use super::Ipm;
use crate::ocp_qp::OcpQp;
use crate::riccati::rows::{BOX_HI, BOX_LO, RATE_HI, RATE_LO, Rows};
use hexa_model::{NU, State};

/// Least row slack and multiplier of a warm start.
const WARM_FLOOR: f64 = 1e-6;

impl Ipm {
    /// Inputs at `u_prev` within the bounds, states rolled out (so `r_e = 0`), slacks that
    /// meet their rows, then row slacks pushed off the boundary (input rows by `du`, soft rows
    /// by 1) and positive multipliers.
    pub(super) fn initialise(&mut self, qp: &OcpQp) {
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
        for (idx, k) in self.rows.slots() {
            let short = self.rows.h[idx] - self.rows.g_dot(idx, &it.x[k]);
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

    /// The last solution with the states rolled out through the new dynamics, its row slacks
    /// and multipliers lifted so every product `tᵢλᵢ` is at least `μ_w` (the smaller of the
    /// pair moves: an active row keeps its multiplier, an inactive one its slack).
    pub(super) fn initialise_warm(&mut self, qp: &OcpQp) {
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
}
