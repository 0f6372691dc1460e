//! Reference trajectories: sums of sinusoids per axis, or timed waypoints.

use nalgebra::Vector4;
use serde::{Deserialize, Serialize};

/// One axis as `offset + Σ amplitude · sin(omega · t + phase)`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SineSum {
    /// Constant term.
    #[serde(default)]
    pub offset: f64,
    /// Sinusoidal terms.
    #[serde(default)]
    pub terms: Vec<SineTerm>,
}

/// `amplitude · sin(omega · t + phase)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SineTerm {
    /// Amplitude (m or rad).
    pub amplitude: f64,
    /// Angular frequency \[rad/s\].
    pub omega: f64,
    /// Phase \[rad\].
    #[serde(default)]
    pub phase: f64,
}

impl SineSum {
    fn at(&self, t: f64) -> f64 {
        self.offset
            + self
                .terms
                .iter()
                .map(|s| s.amplitude * (s.omega * t + s.phase).sin())
                .sum::<f64>()
    }

    fn numbers(&self) -> impl Iterator<Item = f64> + '_ {
        std::iter::once(self.offset).chain(
            self.terms
                .iter()
                .flat_map(|s| [s.amplitude, s.omega, s.phase]),
        )
    }
}

/// A pose the reference passes at `t_s`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Waypoint {
    /// Time \[s\].
    pub t_s: f64,
    /// Pose `[x, y, z, ψ]` \[m, rad\].
    pub pose: [f64; 4],
}

/// A reference trajectory for the controlled point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Reference {
    /// Each axis a sum of sinusoids (the paper's Table 6 reference).
    Sinusoids {
        /// x \[m\].
        x: SineSum,
        /// y \[m\].
        y: SineSum,
        /// z \[m\].
        z: SineSum,
        /// ψ \[rad\].
        #[serde(default)]
        yaw: SineSum,
    },
    /// Linear interpolation between timed waypoints; held before the first and after the last.
    Waypoints {
        /// Waypoints in increasing time.
        points: Vec<Waypoint>,
    },
}

impl Reference {
    /// The reference pose at `t`.
    pub fn pose_at(&self, t: f64) -> Vector4<f64> {
        match self {
            Reference::Sinusoids { x, y, z, yaw } => {
                Vector4::new(x.at(t), y.at(t), z.at(t), yaw.at(t))
            }
            Reference::Waypoints { points } => {
                let first = &points[0];
                if t <= first.t_s {
                    return Vector4::from(first.pose);
                }
                for w in points.windows(2) {
                    if t <= w[1].t_s {
                        let a = Vector4::from(w[0].pose);
                        let b = Vector4::from(w[1].pose);
                        let s = (t - w[0].t_s) / (w[1].t_s - w[0].t_s);
                        return a + (b - a) * s;
                    }
                }
                Vector4::from(points[points.len() - 1].pose)
            }
        }
    }

    /// Checks the reference; the error names the offending part.
    pub fn validate(&self) -> Result<(), String> {
        match self {
            Reference::Sinusoids { x, y, z, yaw } => {
                for (name, axis) in [("x", x), ("y", y), ("z", z), ("yaw", yaw)] {
                    if !axis.numbers().all(f64::is_finite) {
                        return Err(format!("reference.{name}: values must be finite"));
                    }
                }
                Ok(())
            }
            Reference::Waypoints { points } => {
                if points.is_empty() {
                    return Err("reference.points: at least one waypoint is needed".into());
                }
                if !points
                    .iter()
                    .all(|p| p.t_s.is_finite() && p.pose.iter().all(|v| v.is_finite()))
                {
                    return Err("reference.points: values must be finite".into());
                }
                if points.windows(2).any(|w| w[1].t_s <= w[0].t_s) {
                    return Err("reference.points: times must increase strictly".into());
                }
                Ok(())
            }
        }
    }
}
