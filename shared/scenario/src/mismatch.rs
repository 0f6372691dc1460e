//! `[plant.mismatch]`: dynamics the plant has and no model file describes, so identification
//! and the controller are tried against a vehicle they were not built from.
//!
//! The plant integrates `ẋ = [J(ψ) μ; f(μ, u_a) − c ∘ μ ∘ |μ| + d]` with the actuator state
//! `u̇_a = (u_delayed − u_a)/τ` (a first-order lag behind the command dead time
//! `[plant] command_delay_s`), `c` the quadratic drag per channel and `d` the wind.

use serde::{Deserialize, Serialize};

/// Unmodelled plant dynamics; the default adds none.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MismatchSpec {
    /// Time constant `τ` of the first-order actuator lag \[s\] (0: none).
    pub actuator_lag_s: f64,
    /// Quadratic drag `c` per channel `[μ_l, μ_m, μ_n, ω]`: `μ̇_i −= c_i μ_i |μ_i|` \[1/m, 1/rad\].
    pub quadratic_drag: [f64; 4],
}

impl MismatchSpec {
    /// True when it changes nothing.
    pub fn is_none(&self) -> bool {
        self.actuator_lag_s == 0.0 && self.quadratic_drag.iter().all(|c| *c == 0.0)
    }

    /// Checks the values; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.actuator_lag_s.is_finite() && (0.0..=5.0).contains(&self.actuator_lag_s)) {
            return Err("plant.mismatch.actuator_lag_s: must be in [0, 5] s".into());
        }
        if !self
            .quadratic_drag
            .iter()
            .all(|c| c.is_finite() && *c >= 0.0)
        {
            return Err("plant.mismatch.quadratic_drag: entries must be finite and ≥ 0".into());
        }
        Ok(())
    }
}
