//! An extended Kalman filter on the controller's own model, cleaning the measured state
//! before the NMPC sees it.
//!
//! Predict with the applied command over one sample: `x⁻ = F(x̂, u)`, `P⁻ = A P Aᵀ + Q`
//! (`A = ∂F/∂x`, the exact RK4 Jacobian). Update with the full-state measurement `z`:
//! `K = P⁻ (P⁻ + R)⁻¹`, `x̂ = x⁻ + K (z − x⁻)` (yaw residual wrapped), `P = (I − K) P⁻`.
//! `Q` and `R` are diagonal, given as standard deviations per state group. A measurement more
//! than `gate_sigma` standard deviations off re-initialises the filter on it (a reset or a
//! teleport is believed rather than averaged away).

use hexa_model::{Disturbance, Input, Rk4, State, StateJacobian, VehicleModel, wrap_angle};
use serde::{Deserialize, Serialize};

/// Standard deviations per state group.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroupStd {
    /// x, y, z \[m\].
    pub position: f64,
    /// ψ \[rad\].
    pub yaw: f64,
    /// μ_l, μ_m, μ_n \[m/s\].
    pub velocity: f64,
    /// ω \[rad/s\].
    pub yaw_rate: f64,
}

impl GroupStd {
    fn variances(&self) -> State {
        let g = [self.position, self.yaw, self.velocity, self.yaw_rate];
        State::from_fn(|i, _| {
            let s = g[match i {
                0..=2 => 0,
                3 => 1,
                4..=6 => 2,
                _ => 3,
            }];
            s * s
        })
    }

    fn is_valid(&self) -> bool {
        [self.position, self.yaw, self.velocity, self.yaw_rate]
            .iter()
            .all(|v| v.is_finite() && *v > 0.0)
    }
}

/// Estimator settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorSettings {
    /// Use the filter (otherwise the measurement goes straight to the NMPC).
    pub enabled: bool,
    /// Measurement noise (for the paper's uniform ±0.05 / ±0.01: half width / √3).
    pub measurement_std: GroupStd,
    /// Process noise per sample: model error and unmodelled disturbances.
    pub process_std: GroupStd,
    /// Innovation gate in standard deviations; beyond it the filter restarts on the measurement.
    pub gate_sigma: f64,
}

impl Default for EstimatorSettings {
    fn default() -> Self {
        Self {
            enabled: true,
            measurement_std: GroupStd {
                position: 0.03,
                yaw: 0.03,
                velocity: 0.006,
                yaw_rate: 0.006,
            },
            process_std: GroupStd {
                position: 0.005,
                yaw: 0.005,
                velocity: 0.01,
                yaw_rate: 0.01,
            },
            gate_sigma: 20.0,
        }
    }
}

impl EstimatorSettings {
    /// Checks the values; the error names the field.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        if !self.measurement_std.is_valid() {
            return Err(("estimator.measurement_std", "must be finite and > 0".into()));
        }
        if !self.process_std.is_valid() {
            return Err(("estimator.process_std", "must be finite and > 0".into()));
        }
        if !(self.gate_sigma.is_finite() && self.gate_sigma > 0.0) {
            return Err(("estimator.gate_sigma", "must be finite and > 0".into()));
        }
        Ok(())
    }
}

/// The filter.
#[derive(Debug, Clone)]
pub struct StateEstimator {
    settings: EstimatorSettings,
    q: State,
    r: State,
    x: State,
    p: StateJacobian,
    t_s: f64,
    initialised: bool,
}

impl StateEstimator {
    /// A filter that initialises on its first measurement.
    pub fn new(settings: EstimatorSettings) -> Self {
        Self {
            q: settings.process_std.variances(),
            r: settings.measurement_std.variances(),
            settings,
            x: State::zeros(),
            p: StateJacobian::identity(),
            t_s: 0.0,
            initialised: false,
        }
    }

    /// Forgets the estimate.
    pub fn reset(&mut self) {
        self.initialised = false;
    }

    /// Fuses the measurement `z` taken at `t_s`, given the command `u` applied since the last
    /// call; returns the estimate. `rk` integrates one sample of the model.
    pub fn update(
        &mut self,
        model: &VehicleModel,
        rk: &Rk4,
        t_s: f64,
        z: &State,
        u: &Input,
    ) -> State {
        if !self.settings.enabled {
            return *z;
        }
        let samples = ((t_s - self.t_s) / rk.dt()).round();
        if !self.initialised || !(1.0..=10.0).contains(&samples) {
            return self.restart(t_s, z);
        }
        // Predict (once per elapsed sample, with the same held command).
        let d = Disturbance::zeros();
        for _ in 0..samples as usize {
            let (next, j) = rk.step_with_jacobians(model, &self.x, u, &d);
            self.x = next;
            self.p = j.a * self.p * j.a.transpose() + StateJacobian::from_diagonal(&self.q);
        }
        // Update.
        let mut innovation = z - self.x;
        innovation[3] = wrap_angle(innovation[3]);
        let s = self.p + StateJacobian::from_diagonal(&self.r);
        let Some(s_inv) = s.try_inverse() else {
            return self.restart(t_s, z);
        };
        let nis = (innovation.transpose() * s_inv * innovation)[0];
        if !nis.is_finite() || nis.sqrt() > self.settings.gate_sigma * (8f64).sqrt() {
            return self.restart(t_s, z);
        }
        let k = self.p * s_inv;
        self.x += k * innovation;
        let i_k = StateJacobian::identity() - k;
        // Joseph form keeps P symmetric and positive definite.
        self.p = i_k * self.p * i_k.transpose()
            + k * StateJacobian::from_diagonal(&self.r) * k.transpose();
        self.t_s = t_s;
        if self.x.iter().all(|v| v.is_finite()) {
            self.x
        } else {
            self.restart(t_s, z)
        }
    }

    fn restart(&mut self, t_s: f64, z: &State) -> State {
        self.x = *z;
        self.p = StateJacobian::from_diagonal(&self.r);
        self.t_s = t_s;
        self.initialised = true;
        *z
    }
}
