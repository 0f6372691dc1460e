//! Validation (the paper's Fig. 6): simulate a model from the measured commands, starting at the
//! first measured velocity, and compare with the measured velocities. The model is integrated by
//! RK4 with the command held over each sample interval, in substeps of at most 5 ms (the paper's
//! Euler–Lagrange yaw channel has a 7 ms time constant).
//!
//! Integral square error per channel: `ISE_i = Σ_k (μ_i,k − μ̂_i,k)² Δt`; fit
//! `100 (1 − ‖μ_i − μ̂_i‖ / ‖μ_i − mean μ_i‖)` %.

use crate::Dataset;
use hexa_model::Dynamics;
use nalgebra::Vector4;

/// Measured against simulated velocities on one dataset.
#[derive(Debug, Clone, PartialEq)]
pub struct Validation {
    /// Sample times \[s\].
    pub t: Vec<f64>,
    /// Measured `μ`.
    pub measured: Vec<Vector4<f64>>,
    /// Simulated `μ̂`.
    pub simulated: Vec<Vector4<f64>>,
    /// ISE per channel `[μ_l, μ_m, μ_n, ω]`.
    pub ise: [f64; 4],
    /// Fit per channel \[%\].
    pub fit_percent: [f64; 4],
    /// False when the simulation diverged (non-finite); the figures are then ∞.
    pub finite: bool,
}

/// Simulates `dynamics` on `data`'s commands from its first velocity.
pub fn simulate(dynamics: &Dynamics, data: &Dataset) -> Vec<Vector4<f64>> {
    let dt = data.dt();
    let sub = (dt / 0.005).ceil().max(1.0) as usize;
    let h = dt / sub as f64;
    let f = |mu: &Vector4<f64>, u: &Vector4<f64>| dynamics.accel(mu, u);
    let mut mu = data.mu[0];
    let mut out = Vec::with_capacity(data.len());
    for k in 0..data.len() {
        out.push(mu);
        let u = data.u[k];
        for _ in 0..sub {
            let k1 = f(&mu, &u);
            let k2 = f(&(mu + k1 * (0.5 * h)), &u);
            let k3 = f(&(mu + k2 * (0.5 * h)), &u);
            let k4 = f(&(mu + k3 * h), &u);
            mu += (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0);
        }
        if mu.iter().any(|v| !v.is_finite() || v.abs() > 1e6) {
            mu = Vector4::repeat(f64::NAN);
        }
    }
    out
}

/// Simulates and scores `dynamics` on `data`.
pub fn validate(dynamics: &Dynamics, data: &Dataset) -> Validation {
    let sim = simulate(dynamics, data);
    let dt = data.dt();
    let finite = sim.iter().all(|v| v.iter().all(|x| x.is_finite()));
    let mut ise = [f64::INFINITY; 4];
    let mut fit = [f64::NEG_INFINITY; 4];
    if finite {
        for i in 0..4 {
            let n = data.len() as f64;
            let mean = data.mu.iter().map(|v| v[i]).sum::<f64>() / n;
            let e2: f64 = data
                .mu
                .iter()
                .zip(&sim)
                .map(|(m, s)| (m[i] - s[i]).powi(2))
                .sum();
            let v2: f64 = data.mu.iter().map(|m| (m[i] - mean).powi(2)).sum();
            ise[i] = e2 * dt;
            fit[i] = if v2 > 0.0 {
                100.0 * (1.0 - (e2 / v2).sqrt())
            } else {
                f64::NAN
            };
        }
    }
    Validation {
        t: data.t.clone(),
        measured: data.mu.clone(),
        simulated: sim,
        ise,
        fit_percent: fit,
        finite,
    }
}
