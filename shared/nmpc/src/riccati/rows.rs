//! The inequality rows of the stage QP as one flat array `r(w) = C w − d ≥ 0`, and the products
//! with `C` and `Cᵀ` the interior-point method needs.
//!
//! Order: for each stage `k = 0..N−1` four blocks of `NU` input rows
//! ```text
//! uₖ − u_lo ≥ 0,   u_hi − uₖ ≥ 0,   uₖ − uₖ₋₁ + du ≥ 0,   du − uₖ + uₖ₋₁ ≥ 0     (u₋₁ = u_prev)
//! ```
//! then for each stage `k = 1..N` and soft row `j` the pair
//! `gₖⱼᵀ xₖ + sₖⱼ − hₖⱼ ≥ 0` and `sₖⱼ ≥ 0`.

use crate::ocp_qp::OcpQp;
use hexa_model::{Input, NU, State};

/// Input-row blocks of one stage.
pub(super) const BOX_LO: usize = 0;
/// `u_hi − u ≥ 0`.
pub(super) const BOX_HI: usize = 1;
/// `u − u_prev + du ≥ 0`.
pub(super) const RATE_LO: usize = 2;
/// `du − u + u_prev ≥ 0`.
pub(super) const RATE_HI: usize = 3;
/// Input rows per stage.
pub(super) const INPUT_ROWS: usize = 4 * NU;
// `eval` and `add_transpose` split a stage's rows into the four blocks in this order.
const _: () = assert!(BOX_LO == 0 && BOX_HI == 1 && RATE_LO == 2 && RATE_HI == 3);

/// Row indexing and the soft rows' data expanded to full state vectors.
pub(super) struct Rows {
    n: usize,
    m: usize,
    soft_columns: Vec<usize>,
    /// `gₖⱼ` on the whole state, at `(k−1)·m + j`.
    pub g: Vec<State>,
    /// `hₖⱼ`, at `(k−1)·m + j`.
    pub h: Vec<f64>,
}

impl Rows {
    pub(super) fn new(n: usize, m: usize, soft_columns: &[usize]) -> Self {
        Self {
            n,
            m,
            soft_columns: soft_columns.to_vec(),
            g: vec![State::zeros(); n * m],
            h: vec![0.0; n * m],
        }
    }

    /// The state components the soft rows act on.
    pub(super) fn soft_columns(&self) -> &[usize] {
        &self.soft_columns
    }

    /// Every soft slot `idx = (k−1)·m + j` with its stage `k = 1..N` (no division per row).
    pub(super) fn slots(&self) -> impl Iterator<Item = (usize, usize)> + use<> {
        let m = self.m;
        (1..=self.n).flat_map(move |k| ((k - 1) * m..k * m).map(move |idx| (idx, k)))
    }

    /// `gᵀx` of soft slot `idx` (`g` is zero off the soft columns, so the whole-state product
    /// is the soft columns' one, and vectorises where an indexed loop does not).
    pub(super) fn g_dot(&self, idx: usize, x: &State) -> f64 {
        self.g[idx].dot(x)
    }

    /// `out += scale · g` of soft slot `idx` (zero off the soft columns).
    pub(super) fn add_g(&self, idx: usize, scale: f64, out: &mut State) {
        out.axpy(scale, &self.g[idx], 1.0);
    }

    /// All rows.
    pub(super) fn count(&self) -> usize {
        INPUT_ROWS * self.n + 2 * self.n * self.m
    }

    /// Row of input component `i` in block `block` of stage `k`.
    pub(super) fn input(k: usize, block: usize, i: usize) -> usize {
        INPUT_ROWS * k + NU * block + i
    }

    /// First of the pair of soft slot `idx = (k−1)·m + j`.
    pub(super) fn soft(&self, idx: usize) -> usize {
        INPUT_ROWS * self.n + 2 * idx
    }

    /// Copies the soft rows of `qp` onto whole-state vectors.
    pub(super) fn load(&mut self, qp: &OcpQp) {
        for k in 0..self.n {
            for j in 0..self.m {
                let row = &qp.soft[k][j];
                let idx = k * self.m + j;
                let mut g = State::zeros();
                for (c, &col) in self.soft_columns.iter().enumerate() {
                    g[col] = row.g[c];
                }
                self.g[idx] = g;
                self.h[idx] = row.h;
            }
        }
    }

    /// `out = C w − d` (`affine`) or `out = C w` (a direction, where `Δu₋₁ = 0`).
    pub(super) fn eval(
        &self,
        qp: &OcpQp,
        w: (&[State], &[Input], &[f64]),
        affine: bool,
        out: &mut [f64],
    ) {
        let (x, u, s) = w;
        let one = if affine { 1.0 } else { 0.0 };
        let (inputs, soft) = out.split_at_mut(INPUT_ROWS * self.n);
        let (lo, hi, du) = (qp.u_lo * one, qp.u_hi * one, qp.du_max * one);
        let mut prev = qp.u_prev * one;
        for (rows, uk) in inputs.chunks_exact_mut(INPUT_ROWS).zip(u) {
            let (boxes, rates) = rows.split_at_mut(2 * NU);
            let (box_lo, box_hi) = boxes.split_at_mut(NU);
            let (rate_lo, rate_hi) = rates.split_at_mut(NU);
            for i in 0..NU {
                let d = uk[i] - prev[i];
                box_lo[i] = uk[i] - lo[i];
                box_hi[i] = hi[i] - uk[i];
                rate_lo[i] = d + du[i];
                rate_hi[i] = du[i] - d;
            }
            prev = *uk;
        }
        let m = self.m;
        for (k, xk) in x.iter().enumerate().skip(1).take(self.n) {
            let range = (k - 1) * m..k * m;
            let pairs = soft[2 * range.start..2 * range.end].chunks_exact_mut(2);
            for (((pair, g), h), sk) in pairs
                .zip(&self.g[range.clone()])
                .zip(&self.h[range.clone()])
                .zip(&s[range])
            {
                pair[0] = g.dot(xk) + sk - one * h;
                pair[1] = *sk;
            }
        }
    }

    /// `(gx, gu, gs) += Cᵀ v`; a rate row's term on `uₖ₋₁` goes to `gu[k−1]`.
    pub(super) fn add_transpose(
        &self,
        v: &[f64],
        gx: &mut [State],
        gu: &mut [Input],
        gs: &mut [f64],
    ) {
        let (inputs, soft) = v.split_at(INPUT_ROWS * self.n);
        for (k, rows) in inputs.chunks_exact(INPUT_ROWS).enumerate() {
            let (boxes, rates) = rows.split_at(2 * NU);
            let (box_lo, box_hi) = boxes.split_at(NU);
            let (rate_lo, rate_hi) = rates.split_at(NU);
            let mut back = Input::zeros();
            for i in 0..NU {
                let (lo, hi) = (rate_lo[i], rate_hi[i]);
                gu[k][i] += box_lo[i] - box_hi[i] + lo - hi;
                back[i] = hi - lo;
            }
            if k > 0 {
                gu[k - 1] += back;
            }
        }
        let m = self.m;
        for k in 1..=self.n {
            let range = (k - 1) * m..k * m;
            let pairs = soft[2 * range.start..2 * range.end].chunks_exact(2);
            let gxk = &mut gx[k];
            for ((pair, g), gsk) in pairs.zip(&self.g[range.clone()]).zip(&mut gs[range]) {
                gxk.axpy(pair[0], g, 1.0);
                *gsk += pair[0] + pair[1];
            }
        }
    }
}
