//! A plan: inputs that meet the bounds and rate limits exactly, and the states the model
//! predicts for them.

use hexa_model::{Disturbance, Input, Rk4, State, VehicleModel};

/// The predicted trajectory `x₀..x_N` under `u₀..u_{N−1}` and the estimated disturbance,
/// starting at `t0_s`.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Time of `x₀` \[s\].
    pub t0_s: f64,
    /// Predicted states.
    pub x: Vec<State>,
    /// Inputs.
    pub u: Vec<Input>,
    /// The disturbance on `μ̇` the prediction assumed (held over the horizon).
    pub disturbance: Disturbance,
}

impl Plan {
    /// A plan of horizon `n` filled with zeros.
    pub fn zeros(n: usize) -> Self {
        Self {
            t0_s: 0.0,
            x: vec![State::zeros(); n + 1],
            u: vec![Input::zeros(); n],
            disturbance: Disturbance::zeros(),
        }
    }

    /// Re-computes the states from `x[0]` with the model and the plan's disturbance, so the
    /// dynamics hold to rounding.
    pub fn roll_out(&mut self, model: &VehicleModel, rk: &Rk4) {
        for k in 0..self.u.len() {
            self.x[k + 1] = rk.step(model, &self.x[k], &self.u[k], &self.disturbance);
        }
    }
}

/// Clamps each input into `[−u_max, u_max] ∩ [u_{k−1} − du, u_{k−1} + du]`, in order from
/// `u_prev`, so the bounds and rates hold exactly. When the two intervals do not meet (an
/// out-of-bounds `u_prev`), the bound wins. (The controller itself projects the last command
/// onto the bounds before a tick, so its plans always meet both.)
pub fn project_inputs(u: &mut [Input], u_prev: &Input, u_max: &Input, du_max: &Input) {
    let mut prev = *u_prev;
    for uk in u.iter_mut() {
        for i in 0..uk.len() {
            // `prev ± du` rounds; pull each end in by ulps until the rate holds exactly.
            let mut lo = (-u_max[i]).max(prev[i] - du_max[i]);
            while prev[i] - lo > du_max[i] {
                lo = next_up(lo);
            }
            let mut hi = u_max[i].min(prev[i] + du_max[i]);
            while hi - prev[i] > du_max[i] {
                hi = -next_up(-hi);
            }
            uk[i] = if lo <= hi {
                uk[i].clamp(lo, hi)
            } else {
                prev[i].clamp(-u_max[i], u_max[i])
            };
        }
        prev = *uk;
    }
}

/// The next representable number above a finite `x`.
fn next_up(x: f64) -> f64 {
    if x == 0.0 {
        f64::from_bits(1)
    } else if x > 0.0 {
        f64::from_bits(x.to_bits() + 1)
    } else {
        f64::from_bits(x.to_bits() - 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projected_rates_hold_exactly_despite_rounding() {
        // 0.1 + 0.05 rounds to 0.15000000000000002, whose step from 0.1 exceeds 0.05.
        let mut u = [Input::from_element(1.0), Input::from_element(-1.0)];
        let prev = Input::from_element(0.1);
        let du = Input::from_element(0.05);
        project_inputs(&mut u, &prev, &Input::from_element(1.0), &du);
        assert!((u[0] - prev).amax() <= 0.05);
        assert!((u[1] - u[0]).amax() <= 0.05);
        assert!(u[0][0] > 0.1499999999);
        assert_eq!(next_up(0.0), f64::from_bits(1));
        assert!(next_up(-1.0) > -1.0 && next_up(1.0) > 1.0);
    }
}
