//! The full continuous-time vehicle model `ẋ = f(x, u, d)`.

use crate::{Disturbance, Dynamics, Input, InputJacobian, Kinematics, State, StateJacobian};
use nalgebra::Vector4;

/// Kinematics and velocity dynamics together: `ẋ = [J(ψ) μ; f(μ, u) + d]`.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleModel {
    /// Human-readable name (from the model file).
    pub name: String,
    /// The pose kinematics.
    pub kinematics: Kinematics,
    /// The velocity dynamics.
    pub dynamics: Dynamics,
}

impl VehicleModel {
    /// `ẋ = f(x, u, d)`.
    pub fn derivative(&self, x: &State, u: &Input, d: &Disturbance) -> State {
        let mu = mu_of(x);
        let eta_dot = self.kinematics.pose_rate(x[3], &mu);
        let mu_dot = self.dynamics.accel(&mu, u) + d;
        let mut out = State::zeros();
        out.fixed_rows_mut::<4>(0).copy_from(&eta_dot);
        out.fixed_rows_mut::<4>(4).copy_from(&mu_dot);
        out
    }

    /// `(∂f/∂x, ∂f/∂u)`; the disturbance enters additively, so it does not change them.
    pub fn jacobians(&self, x: &State, u: &Input) -> (StateJacobian, InputJacobian) {
        let mu = mu_of(x);
        let psi = x[3];
        let mut fx = StateJacobian::zeros();
        let mut fu = InputJacobian::zeros();
        fx.fixed_view_mut::<4, 1>(0, 3)
            .copy_from(&self.kinematics.pose_rate_d_psi(psi, &mu));
        fx.fixed_view_mut::<4, 4>(0, 4)
            .copy_from(&self.kinematics.jacobian(psi));
        let (dmu, du) = self.dynamics.accel_jacobians(&mu, u);
        fx.fixed_view_mut::<4, 4>(4, 4).copy_from(&dmu);
        fu.fixed_view_mut::<4, 4>(4, 0).copy_from(&du);
        (fx, fu)
    }
}

fn mu_of(x: &State) -> Vector4<f64> {
    x.fixed_rows::<4>(4).into_owned()
}
