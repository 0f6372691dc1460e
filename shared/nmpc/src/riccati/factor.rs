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
//! `diag(dv) − WvᵀWv` without its cancellation.) The matrix pass depends only on the barrier weights, so the predictor and the corrector share it; each
//! right-hand side costs one vector pass.

use hexa_model::{Input, InputJacobian, NU, NX, State, StateJacobian};
use nalgebra::SMatrix;

type Mat4 = SMatrix<f64, NU, NU>;
type Mat48 = SMatrix<f64, NU, NX>;
type Mat84 = SMatrix<f64, NX, NU>;
type Mat8 = SMatrix<f64, NX, NX>;

/// Leading state components no state depends on (the position: its columns of `Aₖ` are unit
/// vectors for the paper's models), and the rest.
const LEAD: usize = 3;
const REST: usize = NX - LEAD;

/// How the products with `Aₖ` are formed: the paper's models have `Aₖ = [I₃ X; 0 Y]`, which
/// halves `AᵀPA` (measured: ~20 % of the factorisation); any other `A` is used densely.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum DynamicsShape {
    /// No structure assumed.
    Dense,
    /// The first `LEAD` columns of every `Aₖ` are exactly unit vectors.
    LeadingIdentity,
}

impl DynamicsShape {
    /// The shape of these `Aₖ` (checked exactly, entry by entry).
    pub(super) fn of(a: &[StateJacobian]) -> Self {
        let unit = |ak: &StateJacobian| {
            (0..LEAD).all(|j| (0..NX).all(|i| ak[(i, j)] == if i == j { 1.0 } else { 0.0 }))
        };
        if a.iter().all(unit) {
            Self::LeadingIdentity
        } else {
            Self::Dense
        }
    }

    /// `Aᵀ P A` for a symmetric `P`.
    fn at_p_a(self, a: &StateJacobian, p: &Mat8) -> Mat8 {
        match self {
            Self::Dense => a.tr_mul(&(p * a)),
            Self::LeadingIdentity => {
                let ar = a.fixed_columns::<REST>(LEAD);
                let par = p * ar;
                let top = par.fixed_rows::<LEAD>(0);
                let mut out = Mat8::zeros();
                out.fixed_view_mut::<LEAD, LEAD>(0, 0)
                    .copy_from(&p.fixed_view::<LEAD, LEAD>(0, 0));
                out.fixed_view_mut::<LEAD, REST>(0, LEAD).copy_from(&top);
                out.fixed_view_mut::<REST, LEAD>(LEAD, 0)
                    .copy_from(&top.transpose());
                // arᵀ (P ar), symmetric: the lower triangle, mirrored.
                for j in 0..REST {
                    for i in j..REST {
                        let v = ar.column(i).dot(&par.column(j));
                        out[(LEAD + i, LEAD + j)] = v;
                        out[(LEAD + j, LEAD + i)] = v;
                    }
                }
                out
            }
        }
    }

    /// `Mᵀ A`.
    fn mt_a(self, m: &Mat84, a: &StateJacobian) -> Mat48 {
        match self {
            Self::Dense => m.tr_mul(a),
            Self::LeadingIdentity => {
                let mut out = Mat48::zeros();
                out.fixed_columns_mut::<LEAD>(0)
                    .copy_from(&m.fixed_rows::<LEAD>(0).transpose());
                out.fixed_columns_mut::<REST>(LEAD)
                    .copy_from(&m.tr_mul(&a.fixed_columns::<REST>(LEAD)));
                out
            }
        }
    }

    /// `Aᵀ v`.
    fn at_v(self, a: &StateJacobian, v: &State) -> State {
        match self {
            Self::Dense => a.tr_mul(v),
            Self::LeadingIdentity => {
                let mut out = State::zeros();
                out.fixed_rows_mut::<LEAD>(0)
                    .copy_from(&v.fixed_rows::<LEAD>(0));
                out.fixed_rows_mut::<REST>(LEAD)
                    .copy_from(&a.fixed_columns::<REST>(LEAD).tr_mul(v));
                out
            }
        }
    }

    /// `A v`.
    fn a_v(self, a: &StateJacobian, v: &State) -> State {
        match self {
            Self::Dense => a * v,
            Self::LeadingIdentity => {
                let mut out = a.fixed_columns::<REST>(LEAD) * v.fixed_rows::<REST>(LEAD);
                for i in 0..LEAD {
                    out[i] += v[i];
                }
                out
            }
        }
    }
}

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

/// A lower Cholesky factor `L` with the inverses of its diagonal (the triangular solves then
/// multiply instead of divide).
#[derive(Debug, Clone, Copy)]
struct Chol4 {
    l: Mat4,
    inv_diag: Input,
}

impl Chol4 {
    fn zeros() -> Self {
        Self {
            l: Mat4::zeros(),
            inv_diag: Input::zeros(),
        }
    }

    /// The factor of a symmetric 4×4 matrix, or `None` when a pivot is not positive.
    fn new(a: &Mat4) -> Option<Self> {
        let mut l = Mat4::zeros();
        let mut inv_diag = Input::zeros();
        for j in 0..NU {
            let mut d = a[(j, j)];
            for p in 0..j {
                d -= l[(j, p)] * l[(j, p)];
            }
            if !d.is_finite() || d <= 0.0 {
                return None;
            }
            let d = d.sqrt();
            let inv = 1.0 / d;
            l[(j, j)] = d;
            inv_diag[j] = inv;
            for i in j + 1..NU {
                let mut v = a[(i, j)];
                for p in 0..j {
                    v -= l[(i, p)] * l[(j, p)];
                }
                l[(i, j)] = v * inv;
            }
        }
        Some(Self { l, inv_diag })
    }

    /// `X = L⁻¹ B`.
    fn solve_lower<const C: usize>(&self, b: &SMatrix<f64, NU, C>) -> SMatrix<f64, NU, C> {
        let l = &self.l;
        let mut x = *b;
        for c in 0..C {
            for i in 0..NU {
                let mut v = x[(i, c)];
                for p in 0..i {
                    v -= l[(i, p)] * x[(p, c)];
                }
                x[(i, c)] = v * self.inv_diag[i];
            }
        }
        x
    }

    /// `X = L⁻ᵀ B`.
    fn solve_upper<const C: usize>(&self, b: &SMatrix<f64, NU, C>) -> SMatrix<f64, NU, C> {
        let l = &self.l;
        let mut x = *b;
        for c in 0..C {
            for i in (0..NU).rev() {
                let mut v = x[(i, c)];
                for p in i + 1..NU {
                    v -= l[(p, i)] * x[(p, c)];
                }
                x[(i, c)] = v * self.inv_diag[i];
            }
        }
        x
    }

    /// `X = (L Lᵀ)⁻¹ B`.
    fn solve<const C: usize>(&self, b: &SMatrix<f64, NU, C>) -> SMatrix<f64, NU, C> {
        self.solve_upper(&self.solve_lower(b))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn structured_products_equal_the_dense_ones() {
        let mut a = StateJacobian::from_fn(|i, j| ((i * 7 + j * 3) % 5) as f64 * 0.3 - 0.4);
        for j in 0..LEAD {
            for i in 0..NX {
                a[(i, j)] = if i == j { 1.0 } else { 0.0 };
            }
        }
        assert_eq!(DynamicsShape::of(&[a]), DynamicsShape::LeadingIdentity);
        let q = Mat8::from_fn(|i, j| ((i + 2 * j) % 7) as f64 - 2.0);
        let p = q * q.transpose();
        let m = Mat84::from_fn(|i, j| (i as f64 - j as f64) * 0.25);
        let v = State::from_fn(|i, _| i as f64 - 3.5);
        let (d, s) = (DynamicsShape::Dense, DynamicsShape::LeadingIdentity);
        assert!((d.at_p_a(&a, &p) - s.at_p_a(&a, &p)).amax() < 1e-12);
        let w = Mat48::from_fn(|i, j| (i * j) as f64 * 0.1 - 0.3);
        let expected = p + p - w.transpose() * w;
        assert!((sym_update(&p, &p, &w) - expected).amax() < 1e-12);
        assert!((d.mt_a(&m, &a) - s.mt_a(&m, &a)).amax() < 1e-12);
        assert!((d.at_v(&a, &v) - s.at_v(&a, &v)).amax() < 1e-12);
        assert!((d.a_v(&a, &v) - s.a_v(&a, &v)).amax() < 1e-12);
        a[(4, 1)] = 1e-300;
        assert_eq!(DynamicsShape::of(&[a]), DynamicsShape::Dense);
    }

    #[test]
    fn cholesky_reproduces_the_matrix_and_refuses_indefinite_ones() {
        let m = Mat4::from_fn(|i, j| if i == j { 4.0 + i as f64 } else { 0.5 });
        let c = Chol4::new(&m).expect("positive definite");
        assert!((c.l * c.l.transpose() - m).amax() < 1e-14);
        let v = Input::new(1.0, -2.0, 0.5, 3.0);
        assert!((m * c.solve(&v) - v).amax() < 1e-13);
        assert!((c.l * c.solve_lower(&v) - v).amax() < 1e-13);
        assert!((c.l.transpose() * c.solve_upper(&v) - v).amax() < 1e-13);
        let mut bad = m;
        bad[(2, 2)] = -1.0;
        assert!(Chol4::new(&bad).is_none());
    }
}
