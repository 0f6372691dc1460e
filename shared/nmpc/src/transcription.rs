//! The QP of one SQP iteration: the tracking costs and bounds (constant within a tick) and the
//! dynamics linearised at the current iterate,
//! `xₖ₊₁ ≈ Aₖ xₖ + Bₖ uₖ + cₖ` with `Aₖ = ∂F/∂x`, `Bₖ = ∂F/∂u` (exact RK4 Jacobians) and
//! `cₖ = F(x̄ₖ, ūₖ) − Aₖ x̄ₖ − Bₖ ūₖ`. The obstacle rows come from
//! [`ObstacleConstraints::linearised_rows`](crate::obstacles::ObstacleConstraints).

use crate::controller::{Pose, TickInput};
use crate::ocp_qp::OcpQp;
use crate::settings::NmpcSettings;
use hexa_model::{Disturbance, Input, Rk4, State, VehicleModel, wrap_angle};

/// Writes the quadratic costs, the bounds, `x̂` and `u_prev`, and the reference poses the
/// costs track into `ref_pose` (`ref_pose[0]` is the measured pose; yaw is unwrapped along the
/// horizon from the measured yaw, so the cost never asks for a turn the long way round).
pub(crate) fn write_costs(
    qp: &mut OcpQp,
    s: &NmpcSettings,
    input: &TickInput<'_>,
    ref_pose: &mut [Pose],
) {
    let n = s.horizon;
    qp.x0 = input.state;
    qp.u_prev = input.last_command;
    qp.u_hi = s.input_max();
    qp.u_lo = -s.input_max();
    qp.du_max = s.input_rate_max();
    qp.slack_penalty = s.slack_penalty;
    let mut prev_psi = input.state[3];
    ref_pose[0] = Pose::new(input.state[0], input.state[1], input.state[2], prev_psi);
    for k in 1..=n {
        let mut p = input.reference[k - 1];
        p[3] = prev_psi + wrap_angle(p[3] - prev_psi);
        prev_psi = p[3];
        ref_pose[k] = p;
    }
    qp.q_diag[0] = State::zeros();
    qp.q[0] = State::zeros();
    for k in 1..=n {
        let w = if k == n {
            &s.terminal_pose_weight
        } else {
            &s.pose_weight
        };
        let mut qd = State::zeros();
        let mut ql = State::zeros();
        for i in 0..4 {
            qd[i] = w[i];
            ql[i] = -w[i] * ref_pose[k][i];
        }
        qp.q_diag[k] = qd;
        qp.q[k] = ql;
    }
    let r = Input::from_column_slice(&s.input_weight);
    for k in 0..n {
        qp.r_diag[k] = r;
        qp.r[k] = Input::zeros();
    }
}

/// Linearises the dynamics with the disturbance `d` at `(x, u)` into `qp`'s `Aₖ, Bₖ, cₖ`;
/// returns the largest defect `‖F(xₖ, uₖ, d) − xₖ₊₁‖∞`.
pub(crate) fn linearise_dynamics(
    qp: &mut OcpQp,
    model: &VehicleModel,
    rk: &Rk4,
    d: &Disturbance,
    x: &[State],
    u: &[Input],
) -> f64 {
    let mut defect: f64 = 0.0;
    for k in 0..u.len() {
        let (next, j) = rk.step_with_jacobians(model, &x[k], &u[k], d);
        qp.a[k] = j.a;
        qp.b[k] = j.b;
        qp.c[k] = next - j.a * x[k] - j.b * u[k];
        defect = defect.max((next - x[k + 1]).amax());
    }
    defect
}
