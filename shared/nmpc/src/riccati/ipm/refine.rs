//! Iterative refinement of a Newton direction on the same factorisation.

use super::{Ipm, Iterate};
use crate::ocp_qp::OcpQp;
use hexa_model::{Input, State};

impl Ipm {
    /// One step of iterative refinement (when enabled): the residual of the full Newton
    /// system at `d` becomes the right-hand side of a correction on the same factorisation.
    /// It restores the dual residual once `t` of the active rows nears rounding level.
    pub(super) fn refine(&mut self, qp: &OcpQp, d: &mut Iterate) {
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
    pub(super) fn swap_rhs(&mut self) {
        let r = &mut self.refinement;
        std::mem::swap(&mut self.rd_x, &mut r.x);
        std::mem::swap(&mut self.rd_u, &mut r.u);
        std::mem::swap(&mut self.rd_s, &mut r.s);
        std::mem::swap(&mut self.re, &mut r.e);
        std::mem::swap(&mut self.rp, &mut r.p);
        std::mem::swap(&mut self.rc, &mut r.c);
    }
}
