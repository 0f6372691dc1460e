//! Measurement noise and wind, as specified in a scenario (the random processes live in
//! `hexa-sim`, seeded from the scenario).

use serde::{Deserialize, Serialize};

/// A noise distribution for one group of states.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Noise {
    /// No noise.
    #[default]
    None,
    /// Uniform on `[−half_width, half_width]` (the paper's ±0.05 / ±0.01).
    Uniform {
        /// Half width of the interval.
        half_width: f64,
    },
    /// Gaussian with mean 0 and standard deviation `std`.
    Gaussian {
        /// Standard deviation.
        std: f64,
    },
}

impl Noise {
    fn validate(&self, field: &str) -> Result<(), String> {
        let v = match *self {
            Noise::None => return Ok(()),
            Noise::Uniform { half_width } => half_width,
            Noise::Gaussian { std } => std,
        };
        if v.is_finite() && v >= 0.0 {
            Ok(())
        } else {
            Err(format!("noise.{field}: the width must be finite and ≥ 0"))
        }
    }
}

/// Measurement noise per state group; the plant's own state stays noise-free.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseSpec {
    /// On x, y, z \[m\].
    pub position: Noise,
    /// On ψ \[rad\].
    pub yaw: Noise,
    /// On μ_l, μ_m, μ_n \[m/s\].
    pub velocity: Noise,
    /// On ω \[rad/s\].
    pub yaw_rate: Noise,
}

impl NoiseSpec {
    /// The paper's: uniform ±0.05 on the pose (m, rad), ±0.01 on the velocities.
    pub fn paper() -> Self {
        let u = |half_width| Noise::Uniform { half_width };
        Self {
            position: u(0.05),
            yaw: u(0.05),
            velocity: u(0.01),
            yaw_rate: u(0.01),
        }
    }

    /// Checks every group.
    pub fn validate(&self) -> Result<(), String> {
        self.position.validate("position")?;
        self.yaw.validate("yaw")?;
        self.velocity.validate("velocity")?;
        self.yaw_rate.validate("yaw_rate")
    }

    /// True when no group has noise.
    pub fn is_none(&self) -> bool {
        [self.position, self.yaw, self.velocity, self.yaw_rate]
            .iter()
            .all(|n| *n == Noise::None)
    }
}

/// Wind: a mean velocity plus gusts (a first-order Gauss–Markov process per axis).
///
/// It acts on the vehicle as a body-frame acceleration `d = k Rᵀ(ψ) w(t)` added to `μ̇`, where
/// `k = coupling_per_s` is the part of the wind's drag the autopilot's velocity loop does not
/// reject. Gusts `g` follow `dg = −g/τ dt + σ √(2/τ) dW`, stationary standard deviation `σ`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WindSpec {
    /// Mean wind in the inertial frame \[m/s\].
    pub mean_velocity: [f64; 3],
    /// Gust standard deviation per axis \[m/s\].
    pub gust_std: f64,
    /// Gust correlation time `τ` \[s\].
    pub gust_time_constant_s: f64,
    /// Coupling `k` from wind velocity to body acceleration \[1/s\].
    pub coupling_per_s: f64,
}

impl Default for WindSpec {
    fn default() -> Self {
        Self {
            mean_velocity: [0.0; 3],
            gust_std: 0.0,
            gust_time_constant_s: 2.0,
            coupling_per_s: 0.1,
        }
    }
}

impl WindSpec {
    /// Checks the values.
    pub fn validate(&self) -> Result<(), String> {
        if !self.mean_velocity.iter().all(|v| v.is_finite()) {
            return Err("wind.mean_velocity: must be finite".into());
        }
        if !(self.gust_std.is_finite() && self.gust_std >= 0.0) {
            return Err("wind.gust_std: must be finite and ≥ 0".into());
        }
        if !(self.gust_time_constant_s.is_finite() && self.gust_time_constant_s > 0.0) {
            return Err("wind.gust_time_constant_s: must be finite and > 0".into());
        }
        if !(self.coupling_per_s.is_finite() && self.coupling_per_s >= 0.0) {
            return Err("wind.coupling_per_s: must be finite and ≥ 0".into());
        }
        Ok(())
    }
}
