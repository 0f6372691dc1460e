//! When an SQP tick has converged: the KKT conditions of the nonlinear problem at the new
//! iterate, measured with the last QP's multipliers, so no confirming extra QP is needed.
//!
//! * primal: the largest dynamics defect and obstacle shortfall beyond the slack
//!   ≤ `primal_tolerance`;
//! * dual: the QP's stationarity holds with the Jacobians it was built from, so the
//!   nonlinear problem's Lagrangian gradient at the new iterate is `‖(J_old − J_new)ᵀ y‖∞`,
//!   tested against `dual_tolerance · s_d` with IPOPT's scaling
//!   `s_d = max(s_max, ‖y‖₁ / m) / s_max`, `s_max = 100`: the *mean* multiplier, so the few
//!   multipliers an active slack pins at the penalty weight cannot stretch the test (a
//!   scaling by `‖y‖∞` let residuals of 6–9 pass as converged once a slack was active);
//! * the obstacles in the slots did not change at the new iterate (else the QP solved was
//!   not this iterate's), and the ones without a slot are cleared there (in the primal
//!   residual);
//! * and the step was a full one (only then does the QP's stationarity carry over).

use crate::obstacles::ObstacleConstraints;
use crate::ocp_qp::{OcpQp, OcpQpSolution, SoftRow};
use crate::settings::NmpcSettings;
use hexa_model::{InputJacobian, State, StateJacobian};

/// The Jacobians the last QP was built from, kept when the QP is re-linearised at the new
/// iterate.
pub(crate) struct PreviousJacobians {
    a: Vec<StateJacobian>,
    b: Vec<InputJacobian>,
    soft: Vec<Vec<SoftRow>>,
}

impl PreviousJacobians {
    /// Storage shaped like `qp`'s.
    pub(crate) fn like(qp: &OcpQp) -> Self {
        Self {
            a: qp.a.clone(),
            b: qp.b.clone(),
            soft: qp.soft.clone(),
        }
    }

    /// Keeps `qp`'s Jacobians (about to be overwritten by a new linearisation).
    pub(crate) fn keep(&mut self, qp: &mut OcpQp) {
        std::mem::swap(&mut self.a, &mut qp.a);
        std::mem::swap(&mut self.b, &mut qp.b);
        std::mem::swap(&mut self.soft, &mut qp.soft);
    }

    /// `‖(J_old − J_new)ᵀ y‖∞` with the new Jacobians in `qp` and the multipliers of `sol`;
    /// `obstacles` are the soft rows in use.
    pub(crate) fn dual_residual(
        &self,
        qp: &OcpQp,
        sol: &OcpQpSolution,
        obstacles: &ObstacleConstraints,
    ) -> f64 {
        let n = qp.a.len();
        // Rows x_{k+1} − A x_k − B u_k = c have Jacobian blocks −A, −B; soft rows −gᵀx.
        let soft_term = |k: usize| -> State {
            let mut acc = State::zeros();
            for j in 0..obstacles.len() {
                let mu = sol.soft_multiplier[k - 1][j];
                acc -= (qp.soft[k - 1][j].g - self.soft[k - 1][j].g) * mu;
            }
            acc
        };
        let mut worst: f64 = 0.0;
        for k in 0..n {
            let y = &sol.dyn_multiplier[k];
            let mut gx = (self.a[k] - qp.a[k]).transpose() * y;
            if k >= 1 {
                gx += soft_term(k);
            }
            let gu = (self.b[k] - qp.b[k]).transpose() * y;
            worst = worst.max(gx.amax()).max(gu.amax());
        }
        worst.max(soft_term(n).amax())
    }
}

/// The KKT residuals of an iterate.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Residuals {
    /// Constraint residual.
    pub primal: f64,
    /// Lagrangian-gradient residual.
    pub dual: f64,
}

/// IPOPT's `s_max`.
const S_MAX: f64 = 100.0;

/// True when the iterate reached by a step of length `alpha` with these residuals solves the
/// nonlinear problem to the settings' tolerances (`slots_changed`: the slots were re-given
/// at the new iterate).
pub(crate) fn converged(
    alpha: f64,
    r: Residuals,
    slots_changed: bool,
    sol: &OcpQpSolution,
    settings: &NmpcSettings,
) -> bool {
    let dual_scale = sol.mean_multiplier().max(S_MAX) / S_MAX;
    alpha == 1.0
        && !slots_changed
        && r.primal <= settings.primal_tolerance
        && r.dual <= settings.dual_tolerance * dual_scale
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ocp_qp::{OcpQpDims, OcpQpSolution};
    use hexa_model::JacobianPattern;

    #[test]
    fn penalty_multipliers_on_a_few_slacks_cannot_stretch_the_dual_test() {
        let dims = OcpQpDims {
            horizon: 20,
            soft_per_stage: 4,
            soft_columns: vec![0, 1, 2],
            jacobian_pattern: JacobianPattern::dense(),
        };
        let mut sol = OcpQpSolution::new(&dims);
        for y in &mut sol.dyn_multiplier {
            y.fill(0.5);
        }
        // Three active slacks hold multipliers at the penalty weight.
        for k in 5..8 {
            sol.soft_multiplier[k][0] = 1000.0;
        }
        let settings = NmpcSettings::default();
        let r = Residuals {
            primal: 0.0,
            dual: 6.35,
        };
        assert!(!converged(1.0, r, false, &sol, &settings));
        // What the test accepts stays near the tolerance itself.
        let small = Residuals {
            primal: 0.0,
            dual: 0.5 * settings.dual_tolerance,
        };
        assert!(converged(1.0, small, false, &sol, &settings));
        assert!(
            !converged(1.0, small, true, &sol, &settings),
            "slots changed"
        );
        assert!(
            !converged(0.5, small, false, &sol, &settings),
            "partial step"
        );
    }
}
