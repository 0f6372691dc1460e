//! Fourth-order Runge–Kutta over a zero-order-hold interval, with the exact Jacobians of the
//! discrete map.
//!
//! One substep of length `h` from `x` with `u` and `d` held:
//! `k₁ = f(x)`, `k₂ = f(x + h/2 k₁)`, `k₃ = f(x + h/2 k₂)`, `k₄ = f(x + h k₃)`,
//! `x⁺ = x + h/6 (k₁ + 2k₂ + 2k₃ + k₄)`.
//! Differentiating each stage gives `∂kᵢ/∂x = Fₓ(xᵢ)(I + cᵢ h ∂kᵢ₋₁/∂x)` and
//! `∂kᵢ/∂u = Fₓ(xᵢ) cᵢ h ∂kᵢ₋₁/∂u + Fᵤ(xᵢ)`; substeps chain as `Φ = Φ₂Φ₁`, `Γ = Φ₂Γ₁ + Γ₂`.

use crate::{Disturbance, Input, InputJacobian, State, StateJacobian, VehicleModel};

/// An RK4 integrator for an interval `dt` split in `substeps` equal steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rk4 {
    dt: f64,
    substeps: usize,
}

/// `∂x⁺/∂x` and `∂x⁺/∂u` of one discrete step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepJacobians {
    /// `∂x⁺/∂x`.
    pub a: StateJacobian,
    /// `∂x⁺/∂u`.
    pub b: InputJacobian,
}

impl Rk4 {
    /// An integrator over `dt` seconds in `substeps ≥ 1` steps; `None` for a non-positive or
    /// non-finite `dt` or zero substeps.
    pub fn new(dt: f64, substeps: usize) -> Option<Self> {
        (dt.is_finite() && dt > 0.0 && substeps >= 1).then_some(Self { dt, substeps })
    }

    /// The interval length.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The number of substeps.
    pub fn substeps(&self) -> usize {
        self.substeps
    }

    /// `x(t + dt)` with `u` and `d` held over the interval.
    pub fn step(&self, model: &VehicleModel, x: &State, u: &Input, d: &Disturbance) -> State {
        let h = self.dt / self.substeps as f64;
        let mut x = *x;
        for _ in 0..self.substeps {
            x = substep(model, &x, u, d, h);
        }
        x
    }

    /// `x(t + dt)` and the Jacobians of the discrete map at `(x, u)`.
    pub fn step_with_jacobians(
        &self,
        model: &VehicleModel,
        x: &State,
        u: &Input,
        d: &Disturbance,
    ) -> (State, StepJacobians) {
        let h = self.dt / self.substeps as f64;
        let mut x = *x;
        let mut phi = StateJacobian::identity();
        let mut gamma = InputJacobian::zeros();
        for _ in 0..self.substeps {
            let (next, j) = substep_with_jacobians(model, &x, u, d, h);
            gamma = j.a * gamma + j.b;
            phi = j.a * phi;
            x = next;
        }
        (x, StepJacobians { a: phi, b: gamma })
    }
}

fn substep(model: &VehicleModel, x: &State, u: &Input, d: &Disturbance, h: f64) -> State {
    let k1 = model.derivative(x, u, d);
    let k2 = model.derivative(&(x + k1 * (0.5 * h)), u, d);
    let k3 = model.derivative(&(x + k2 * (0.5 * h)), u, d);
    let k4 = model.derivative(&(x + k3 * h), u, d);
    x + (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0)
}

fn substep_with_jacobians(
    model: &VehicleModel,
    x: &State,
    u: &Input,
    d: &Disturbance,
    h: f64,
) -> (State, StepJacobians) {
    let eye = StateJacobian::identity();

    let k1 = model.derivative(x, u, d);
    let (fx1, fu1) = model.jacobians(x, u);
    let (k1x, k1u) = (fx1, fu1);

    let x2 = x + k1 * (0.5 * h);
    let k2 = model.derivative(&x2, u, d);
    let (fx2, fu2) = model.jacobians(&x2, u);
    let k2x = fx2 * (eye + k1x * (0.5 * h));
    let k2u = fx2 * k1u * (0.5 * h) + fu2;

    let x3 = x + k2 * (0.5 * h);
    let k3 = model.derivative(&x3, u, d);
    let (fx3, fu3) = model.jacobians(&x3, u);
    let k3x = fx3 * (eye + k2x * (0.5 * h));
    let k3u = fx3 * k2u * (0.5 * h) + fu3;

    let x4 = x + k3 * h;
    let k4 = model.derivative(&x4, u, d);
    let (fx4, fu4) = model.jacobians(&x4, u);
    let k4x = fx4 * (eye + k3x * h);
    let k4u = fx4 * k3u * h + fu4;

    let next = x + (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0);
    let a = eye + (k1x + (k2x + k3x) * 2.0 + k4x) * (h / 6.0);
    let b = (k1u + (k2u + k3u) * 2.0 + k4u) * (h / 6.0);
    (next, StepJacobians { a, b })
}
