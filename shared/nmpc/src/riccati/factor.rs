//! The Newton step of the interior-point method as an equality-constrained LQ problem, solved
//! by a backward Riccati recursion and a forward substitution on fixed-size blocks.
//!
//! The value function of stage `k` is a quadratic in the augmented state `zₖ = (xₖ, vₖ)` with
//! `vₖ = uₖ₋₁` (the previous input, so the rate rows' barrier coupling of `uₖ` and `uₖ₋₁` is a
//! stage term):
//! ```text
//! Vₖ(z) = ½ zᵀ Pₖ z + pₖᵀ z,   Pₖ = [Pxx Pxv; Pvx Pvv]   (8×8, 8×4, 4×4 blocks)
//! ```
//! Stage `k` has the Hessian `Qx` on `x`, `diag(ru)` on `u` and `½ (u − v)ᵀ diag(dv) (u − v)`
//! on `(u, v)` (the rate rows' barrier), and
//! `zₖ₊₁ = (Aₖxₖ + Bₖuₖ + ĉₖ, uₖ)`. Linear terms on `v` are carried on `uₖ₋₁` instead (any split
//! between the two copies of one variable gives the same step). With `M = Pxx B + Pxv`:
//! ```text
//! Huu = diag(ru + dv) + Bᵀ M + Pxvᵀ B + Pvv = L Lᵀ       Hux = Mᵀ A      Huv = −diag(dv)
//! W = L⁻¹ [Hux Huv]                                     w = L⁻¹ (gu + Bᵀ(Pxx ĉ + px) + Pxvᵀ ĉ + pv)
//! Pₖ = [Qx + Aᵀ Pxx A, 0; 0, diag(dv)] − Wᵀ W            pₖ = [gx + Aᵀ(Pxx ĉ + px); 0] − Wᵀ w
//! Δuₖ = −L⁻ᵀ (W zₖ + w),   Δyₖ = −(Pxx Δxₖ₊₁ + Pxv Δvₖ₊₁ + px)   (costate of the dynamics row)
//! ```
//! (`Pvv` is evaluated as `diag(dv) Huu⁻¹ (Huu − diag(dv))`, which equals
//! `diag(dv) − WvᵀWv` without its cancellation.) The matrix pass depends only on the barrier
//! weights, so the predictor and the corrector share it; each right-hand side costs one vector
//! pass. Products with `Aₖ` go through [`DynamicsShape`]; `Huu` is factorised by [`Chol4`].

use super::chol4::Chol4;
pub(super) use super::dynamics_shape::DynamicsShape;
use hexa_model::{Input, InputJacobian, NU, NX, State, StateJacobian};
use nalgebra::SMatrix;

type Mat4 = SMatrix<f64, NU, NU>;
type Mat48 = SMatrix<f64, NU, NX>;
type Mat84 = SMatrix<f64, NX, NU>;
type Mat8 = SMatrix<f64, NX, NX>;

/// The Hessian of one stage's Newton subproblem (barrier terms included).
#[derive(Debug, Clone, Copy)]
pub(super) struct StageHessian {
    /// State block `Qx` (diagonal cost plus the soft rows' `σ g gᵀ`).
    pub qx: Mat8,
    /// Input diagonal: cost and box barriers of this stage (the rate barriers are `dv`, kept
    /// apart so `Huu − diag(dv)` needs no subtraction).
    pub ru: Input,
    /// Rate barrier weights coupling `uₖ` with `uₖ₋₁` (zero at stage 0, where `u₋₁` is data).
    pub dv: Input,
}

impl StageHessian {
    pub(super) fn zero() -> Self {
        Self {
            qx: Mat8::zeros(),
            ru: Input::zeros(),
            dv: Input::zeros(),
        }
    }
}

/// The gradient and the dynamics offset of one Newton subproblem.
pub(super) struct Rhs<'a> {
    /// Gradient on `x₀..x_N` (`x₀` unused: it is fixed).
    pub gx: &'a [State],
    /// Gradient on `u₀..u_{N−1}`.
    pub gu: &'a [Input],
    /// `Δxₖ₊₁ = AΔxₖ + BΔuₖ + ĉₖ`.
    pub chat: &'a [State],
}

/// Where a Newton direction is written.
pub(super) struct Step<'a> {
    /// `Δx₀..Δx_N` (`Δx₀` is read: the fixed initial offset).
    pub dx: &'a mut [State],
    /// `Δu₀..Δu_{N−1}`.
    pub du: &'a mut [Input],
    /// `Δy₀..Δy_{N−1}`, the dynamics multipliers' step (`None`: not wanted, e.g. for the
    /// predictor, which only needs `Δt` and `Δλ`).
    pub dy: Option<&'a mut [State]>,
}

/// The factorisation was not positive definite at this stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct NotPositiveDefinite {
    /// The stage `k`.
    pub stage: usize,
}

/// Preallocated factors of the Riccati recursion for a horizon `N`.
pub(super) struct Riccati {
    l: Vec<Chol4>,
    wx: Vec<Mat48>,
    wv: Vec<Mat4>,
    pxx: Vec<Mat8>,
    pxv: Vec<Mat84>,
    px: Vec<State>,
    pv: Vec<Input>,
    w: Vec<Input>,
    pvv: Vec<Mat4>,
    shape: DynamicsShape,
}

impl Riccati {
    pub(super) fn new(n: usize) -> Self {
        Self {
            l: vec![Chol4::zeros(); n],
            wx: vec![Mat48::zeros(); n],
            wv: vec![Mat4::zeros(); n],
            pxx: vec![Mat8::zeros(); n + 1],
            pxv: vec![Mat84::zeros(); n + 1],
            px: vec![State::zeros(); n + 1],
            pv: vec![Input::zeros(); n + 1],
            w: vec![Input::zeros(); n],
            pvv: vec![Mat4::zeros(); n + 1],
            shape: DynamicsShape::Dense,
        }
    }

    /// Sets how the next factorisations and solves multiply by `Aₖ` (see [`DynamicsShape::of`]).
    pub(super) fn set_shape(&mut self, shape: DynamicsShape) {
        self.shape = shape;
    }

    /// The matrix pass: `L`, `W` and `P` for every stage.
    pub(super) fn factorise(
        &mut self,
        a: &[StateJacobian],
        b: &[InputJacobian],
        h: &[StageHessian],
    ) -> Result<(), NotPositiveDefinite> {
        let n = self.l.len();
        self.pxx[n] = h[n].qx;
        self.pxv[n] = Mat84::zeros();
        self.pvv[n] = Mat4::zeros();
        for k in (0..n).rev() {
            let (pxx, pxv, pvv) = (&self.pxx[k + 1], &self.pxv[k + 1], &self.pvv[k + 1]);
            let bk = &b[k];
            let ak = &a[k];
            let m = pxx * bk + pxv;
            // `rest` is Huu without the rate rows' barrier `diag(dv)` (for `Pvv` below).
            let mut rest = bk.tr_mul(&m) + pxv.tr_mul(bk) + pvv;
            for i in 0..NU {
                rest[(i, i)] += h[k].ru[i];
            }
            let mut huu = rest;
            for i in 0..NU {
                huu[(i, i)] += h[k].dv[i];
            }
            let l = Chol4::new(&huu).ok_or(NotPositiveDefinite { stage: k })?;
            let hux = self.shape.mt_a(&m, ak);
            let wx = l.solve_lower(&hux);
            let mut huv = Mat4::zeros();
            for i in 0..NU {
                huv[(i, i)] = -h[k].dv[i];
            }
            let wv = l.solve_lower(&huv);
            if k > 0 {
                let new_pxx = sym_update(&h[k].qx, &self.shape.at_p_a(ak, pxx), &wx);
                let new_pxv = -wx.tr_mul(&wv);
                // diag(dv) − WvᵀWv = D − D Huu⁻¹ D cancels catastrophically once a rate row is
                // active (D ≫ rest); the same matrix as D Huu⁻¹ (Huu − D) does not.
                let mut new_pvv = l.solve(&rest);
                for i in 0..NU {
                    for j in 0..NU {
                        new_pvv[(i, j)] *= h[k].dv[i];
                    }
                }
                symmetrise(&mut new_pvv);
                self.pxx[k] = new_pxx;
                self.pxv[k] = new_pxv;
                self.pvv[k] = new_pvv;
            }
            self.l[k] = l;
            self.wx[k] = wx;
            self.wv[k] = wv;
        }
        Ok(())
    }

    /// The vector pass and the forward substitution for one right-hand side.
    pub(super) fn solve(
        &mut self,
        a: &[StateJacobian],
        b: &[InputJacobian],
        rhs: &Rhs<'_>,
        step: &mut Step<'_>,
    ) {
        let n = self.l.len();
        self.px[n] = rhs.gx[n];
        self.pv[n] = Input::zeros();
        for k in (0..n).rev() {
            let (pxx, pxv) = (&self.pxx[k + 1], &self.pxv[k + 1]);
            let chat = &rhs.chat[k];
            let pc = pxx * chat + self.px[k + 1];
            let hu = rhs.gu[k] + b[k].tr_mul(&pc) + pxv.tr_mul(chat) + self.pv[k + 1];
            let w = self.l[k].solve_lower(&hu);
            if k > 0 {
                self.px[k] = rhs.gx[k] + self.shape.at_v(&a[k], &pc) - self.wx[k].tr_mul(&w);
                self.pv[k] = -self.wv[k].tr_mul(&w);
            }
            self.w[k] = w;
        }
        let mut dv = Input::zeros();
        for k in 0..n {
            let dx = step.dx[k];
            let v = self.wx[k] * dx + self.wv[k] * dv + self.w[k];
            let du = -self.l[k].solve_upper(&v);
            let next = self.shape.a_v(&a[k], &dx) + b[k] * du + rhs.chat[k];
            step.du[k] = du;
            step.dx[k + 1] = next;
            if let Some(dy) = step.dy.as_deref_mut() {
                dy[k] = -(self.pxx[k + 1] * next + self.pxv[k + 1] * du + self.px[k + 1]);
            }
            dv = du;
        }
    }
}

/// `Q + S − Wᵀ W` for symmetric `Q`, `S`, computed on the lower triangle and mirrored.
fn sym_update(q: &Mat8, s: &Mat8, w: &Mat48) -> Mat8 {
    let mut out = Mat8::zeros();
    for j in 0..NX {
        let wj = w.column(j);
        for i in j..NX {
            let v = q[(i, j)] + 0.5 * (s[(i, j)] + s[(j, i)]) - w.column(i).dot(&wj);
            out[(i, j)] = v;
            out[(j, i)] = v;
        }
    }
    out
}

fn symmetrise<const D: usize>(m: &mut SMatrix<f64, D, D>) {
    for i in 0..D {
        for j in 0..i {
            let v = 0.5 * (m[(i, j)] + m[(j, i)]);
            m[(i, j)] = v;
            m[(j, i)] = v;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_symmetric_update_equals_the_dense_one() {
        let q = Mat8::from_fn(|i, j| ((i + 2 * j) % 7) as f64 - 2.0);
        let p = q * q.transpose();
        let w = Mat48::from_fn(|i, j| (i * j) as f64 * 0.1 - 0.3);
        let expected = p + p - w.transpose() * w;
        assert!((sym_update(&p, &p, &w) - expected).amax() < 1e-12);
    }
}
