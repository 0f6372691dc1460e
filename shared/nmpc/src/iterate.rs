//! An SQP iterate: states `x₀..x_N`, inputs `u₀..u_{N−1}` and the obstacle slacks `s₁..s_N`.

use crate::ocp_qp::OcpQpSolution;
use hexa_model::{Input, State};

/// One point `z = (x, u, s)` of the SQP.
#[derive(Debug, Clone)]
pub(crate) struct Iterate {
    /// States `x₀..x_N`.
    pub x: Vec<State>,
    /// Inputs `u₀..u_{N−1}`.
    pub u: Vec<Input>,
    /// Slacks `s[k−1][j]` of stage `k` (1..N) and obstacle slot `j`.
    pub s: Vec<Vec<f64>>,
}

impl Iterate {
    /// Zeros for a horizon of `n` samples and `slots` obstacle slots.
    pub fn zeros(n: usize, slots: usize) -> Self {
        Self {
            x: vec![State::zeros(); n + 1],
            u: vec![Input::zeros(); n],
            s: vec![vec![0.0; slots]; n],
        }
    }

    /// `self = from + α (qp − from)`: the point a step of length `alpha` along the QP's
    /// solution reaches.
    pub fn step_between(&mut self, from: &Iterate, qp: &OcpQpSolution, alpha: f64) {
        for (t, (g, q)) in self.x.iter_mut().zip(from.x.iter().zip(&qp.x)) {
            *t = g + (q - g) * alpha;
        }
        for (t, (g, q)) in self.u.iter_mut().zip(from.u.iter().zip(&qp.u)) {
            *t = g + (q - g) * alpha;
        }
        for (t, (g, q)) in self.s.iter_mut().zip(from.s.iter().zip(&qp.slack)) {
            for ((ti, gi), qi) in t.iter_mut().zip(g).zip(q) {
                *ti = gi + (qi - gi) * alpha;
            }
        }
    }
}
