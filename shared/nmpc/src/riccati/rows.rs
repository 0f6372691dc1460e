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

    /// `gᵀx` of soft slot `idx`, over the soft columns only.
    pub(super) fn g_dot(&self, idx: usize, x: &State) -> f64 {
        let g = &self.g[idx];
        self.soft_columns.iter().map(|&c| g[c] * x[c]).sum()
    }

    /// `out += scale · g` of soft slot `idx`, over the soft columns only.
    pub(super) fn add_g(&self, idx: usize, scale: f64, out: &mut State) {
        let g = &self.g[idx];
        for &c in &self.soft_columns {
            out[c] += scale * g[c];
        }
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
        for k in 0..self.n {
            let prev = if k == 0 { qp.u_prev * one } else { u[k - 1] };
            for i in 0..NU {
                let d = u[k][i] - prev[i];
                out[Self::input(k, BOX_LO, i)] = u[k][i] - one * qp.u_lo[i];
                out[Self::input(k, BOX_HI, i)] = one * qp.u_hi[i] - u[k][i];
                out[Self::input(k, RATE_LO, i)] = d + one * qp.du_max[i];
                out[Self::input(k, RATE_HI, i)] = one * qp.du_max[i] - d;
            }
        }
        for (idx, k) in self.slots() {
            let r = self.soft(idx);
            out[r] = self.g_dot(idx, &x[k]) + s[idx] - one * self.h[idx];
            out[r + 1] = s[idx];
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
        for k in 0..self.n {
            for i in 0..NU {
                let lo = v[Self::input(k, RATE_LO, i)];
                let hi = v[Self::input(k, RATE_HI, i)];
                gu[k][i] += v[Self::input(k, BOX_LO, i)] - v[Self::input(k, BOX_HI, i)] + lo - hi;
                if k > 0 {
                    gu[k - 1][i] += hi - lo;
                }
            }
        }
        for (idx, k) in self.slots() {
            let r = self.soft(idx);
            self.add_g(idx, v[r], &mut gx[k]);
            gs[idx] += v[r] + v[r + 1];
        }
    }
}
