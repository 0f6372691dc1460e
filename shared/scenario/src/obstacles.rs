//! Scenario obstacles: spheres that are static, move at constant velocity, or move with a
//! sinusoidal velocity `v = a cos(ω t)` along one axis (so `p(t) = p(0) + (a/ω) sin(ω t)`).

use hexa_nmpc::ObstacleEstimate;
use serde::{Deserialize, Serialize};

/// An axis of the inertial frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    /// x.
    X,
    /// y.
    Y,
    /// z.
    Z,
}

impl Axis {
    fn index(self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Y => 1,
            Axis::Z => 2,
        }
    }
}

/// How an obstacle moves.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Motion {
    /// It does not move.
    #[default]
    Static,
    /// `p(t) = p(0) + v t`.
    ConstantVelocity {
        /// Velocity \[m/s\].
        velocity: [f64; 3],
    },
    /// Velocity `amplitude · cos(omega · t)` along `axis`.
    Sinusoidal {
        /// The axis it moves along.
        axis: Axis,
        /// Velocity amplitude \[m/s\].
        amplitude: f64,
        /// Angular frequency \[rad/s\] (> 0).
        omega: f64,
    },
}

/// One obstacle of a scenario.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleSpec {
    /// Identifier.
    pub id: u32,
    /// Centre at t = 0 \[m\].
    pub position: [f64; 3],
    /// Radius `r_i` \[m\].
    #[serde(default)]
    pub radius: f64,
    /// Motion law.
    #[serde(default)]
    pub motion: Motion,
}

impl ObstacleSpec {
    /// Position and velocity at `t`.
    pub fn state_at(&self, t: f64) -> ([f64; 3], [f64; 3]) {
        let mut p = self.position;
        let mut v = [0.0; 3];
        match self.motion {
            Motion::Static => {}
            Motion::ConstantVelocity { velocity } => {
                for (pi, vi) in p.iter_mut().zip(velocity) {
                    *pi += vi * t;
                }
                v = velocity;
            }
            Motion::Sinusoidal {
                axis,
                amplitude,
                omega,
            } => {
                let i = axis.index();
                p[i] += amplitude / omega * (omega * t).sin();
                v[i] = amplitude * (omega * t).cos();
            }
        }
        (p, v)
    }

    /// What a perfect sensor reports at `t`.
    pub fn estimate_at(&self, t: f64) -> ObstacleEstimate {
        let (position, velocity) = self.state_at(t);
        ObstacleEstimate {
            id: self.id,
            position,
            velocity,
            acceleration: [0.0; 3],
            radius: self.radius,
            stamp_s: Some(t),
        }
    }

    /// Checks the values; the error names the field.
    pub fn validate(&self, index: usize) -> Result<(), String> {
        let at = |f: &str| format!("obstacles[{index}].{f}");
        if !self.position.iter().all(|v| v.is_finite()) {
            return Err(format!("{}: must be finite", at("position")));
        }
        if !(self.radius.is_finite() && self.radius >= 0.0) {
            return Err(format!("{}: must be finite and ≥ 0", at("radius")));
        }
        match self.motion {
            Motion::Static => Ok(()),
            Motion::ConstantVelocity { velocity } => {
                if velocity.iter().all(|v| v.is_finite()) {
                    Ok(())
                } else {
                    Err(format!("{}: must be finite", at("motion.velocity")))
                }
            }
            Motion::Sinusoidal {
                amplitude, omega, ..
            } => {
                if !amplitude.is_finite() {
                    Err(format!("{}: must be finite", at("motion.amplitude")))
                } else if !(omega.is_finite() && omega > 0.0) {
                    Err(format!("{}: must be finite and > 0", at("motion.omega")))
                } else {
                    Ok(())
                }
            }
        }
    }
}

/// `count` static obstacles near (not on) a reference path, from a fixed seed: each sits
/// 0.7–2.7 m from the reference at a random time in 2–30 s, radius 0.1–0.4 m, ids from
/// `first_id`. For stress runs and benchmarks.
pub fn random_field(
    reference: &crate::Reference,
    count: usize,
    seed: u64,
    first_id: u32,
) -> Vec<ObstacleSpec> {
    let mut state = seed;
    let mut next = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..count)
        .map(|i| {
            let t = 2.0 + next() * 28.0;
            let r = reference.pose_at(t);
            let (theta, phi) = (next() * std::f64::consts::TAU, (next() - 0.5) * 2.0);
            let offset = 0.7 + next() * 2.0;
            ObstacleSpec {
                id: first_id + i as u32,
                position: [
                    r[0] + offset * theta.cos() * phi.cos(),
                    r[1] + offset * theta.sin() * phi.cos(),
                    r[2] + offset * phi.sin() * 0.5,
                ],
                radius: 0.1 + 0.3 * next(),
                motion: Motion::Static,
            }
        })
        .collect()
}
