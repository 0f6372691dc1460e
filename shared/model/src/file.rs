//! Model files (TOML): kinematic offsets and one dynamics family.
//!
//! ```toml
//! name = "paper-dmd"
//! [kinematics]        # optional; offsets of the controlled point [m]
//! dx = 0.0
//! dy = 0.0
//! [dynamics]
//! kind = "dmdc"       # or "euler-lagrange" with `zeta = [19 values]`, `a`, `b`
//! a = [[...4 rows of 4...]]
//! b = [[...]]
//! ```

use crate::{DmdcDynamics, Dynamics, EulerLagrangeDynamics, Kinematics, VehicleModel};
use nalgebra::Matrix4;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Why a model file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The file could not be read.
    #[error("cannot read model file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The TOML does not match the schema (the message names the field).
    #[error("model file {path}: {message}")]
    Parse {
        /// The file (or `<inline>`).
        path: PathBuf,
        /// The parser's message, naming the offending key.
        message: String,
    },
    /// A value is out of its domain.
    #[error("model file {path}: field `{field}`: {reason}")]
    Invalid {
        /// The file (or `<inline>`).
        path: PathBuf,
        /// The offending field.
        field: String,
        /// What is wrong with it.
        reason: String,
    },
}

/// The serialised form of a [`VehicleModel`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelFile {
    /// Human-readable name.
    pub name: String,
    /// Offsets of the controlled point; zero when absent.
    #[serde(default)]
    pub kinematics: Kinematics,
    /// The dynamics family and its parameters.
    pub dynamics: DynamicsFile,
}

/// The dynamics section of a model file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum DynamicsFile {
    /// `μ̇ = A μ + B u`; `a` and `b` are 4×4, given as rows.
    Dmdc {
        /// `A`, row by row.
        a: [[f64; 4]; 4],
        /// `B`, row by row.
        b: [[f64; 4]; 4],
    },
    /// `u = H μ̇ + C(μ) μ` with `ζ₁..ζ₁₉` and geometric parameters `a`, `b` (default 0).
    EulerLagrange {
        /// `ζ₁..ζ₁₉`.
        zeta: [f64; 19],
        /// Geometric parameter `a` \[m\].
        #[serde(default)]
        a: f64,
        /// Geometric parameter `b` \[m\].
        #[serde(default)]
        b: f64,
    },
}

impl ModelFile {
    /// Reads and validates a model file.
    pub fn load(path: &Path) -> Result<VehicleModel, ModelError> {
        let text = std::fs::read_to_string(path).map_err(|source| ModelError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Parses and validates model-file text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &Path) -> Result<VehicleModel, ModelError> {
        let file: ModelFile = toml::from_str(text).map_err(|e| ModelError::Parse {
            path: origin.to_path_buf(),
            message: e.to_string(),
        })?;
        file.into_model(origin)
    }

    /// Validates and converts to a model.
    pub fn into_model(self, origin: &Path) -> Result<VehicleModel, ModelError> {
        let invalid = |field: &str, reason: &str| ModelError::Invalid {
            path: origin.to_path_buf(),
            field: field.to_string(),
            reason: reason.to_string(),
        };
        if !(self.kinematics.dx.is_finite() && self.kinematics.dy.is_finite()) {
            return Err(invalid("kinematics", "offsets must be finite"));
        }
        let dynamics = match self.dynamics {
            DynamicsFile::Dmdc { a, b } => {
                if a.iter().chain(b.iter()).flatten().any(|v| !v.is_finite()) {
                    return Err(invalid("dynamics.a / dynamics.b", "entries must be finite"));
                }
                Dynamics::Dmdc(DmdcDynamics {
                    a: rows_to_matrix(&a),
                    b: rows_to_matrix(&b),
                })
            }
            DynamicsFile::EulerLagrange { zeta, a, b } => {
                if zeta.iter().chain([&a, &b]).any(|v| !v.is_finite()) {
                    return Err(invalid("dynamics.zeta", "parameters must be finite"));
                }
                Dynamics::EulerLagrange(
                    EulerLagrangeDynamics::new(zeta, a, b)
                        .ok_or_else(|| invalid("dynamics.zeta", "H(ζ, a, b) is singular"))?,
                )
            }
        };
        Ok(VehicleModel {
            name: self.name,
            kinematics: self.kinematics,
            dynamics,
        })
    }

    /// The file form of a model (for writing identified models).
    pub fn from_model(model: &VehicleModel) -> Self {
        let dynamics = match &model.dynamics {
            Dynamics::Dmdc(m) => DynamicsFile::Dmdc {
                a: matrix_to_rows(&m.a),
                b: matrix_to_rows(&m.b),
            },
            Dynamics::EulerLagrange(m) => DynamicsFile::EulerLagrange {
                zeta: m.zeta,
                a: m.a,
                b: m.b,
            },
        };
        Self {
            name: model.name.clone(),
            kinematics: model.kinematics,
            dynamics,
        }
    }
}

fn rows_to_matrix(rows: &[[f64; 4]; 4]) -> Matrix4<f64> {
    Matrix4::from_fn(|i, j| rows[i][j])
}

fn matrix_to_rows(m: &Matrix4<f64>) -> [[f64; 4]; 4] {
    std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)]))
}
