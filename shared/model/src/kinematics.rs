//! Differential kinematics of the controlled point, paper eq. 3.

use nalgebra::{Matrix4, Vector4};
use serde::{Deserialize, Serialize};

/// `η̇ = J(ψ) μ` with
/// `J = [[cψ, −sψ, 0, −(d_x sψ + d_y cψ)], [sψ, cψ, 0, d_x cψ − d_y sψ], [0,0,1,0], [0,0,0,1]]`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Kinematics {
    /// Forward offset of the controlled point from the centre of mass \[m\].
    #[serde(default)]
    pub dx: f64,
    /// Lateral offset of the controlled point from the centre of mass \[m\].
    #[serde(default)]
    pub dy: f64,
}

impl Kinematics {
    /// The matrix `J(ψ)`.
    pub fn jacobian(&self, psi: f64) -> Matrix4<f64> {
        let (s, c) = psi.sin_cos();
        Matrix4::new(
            c,
            -s,
            0.0,
            -(self.dx * s + self.dy * c),
            s,
            c,
            0.0,
            self.dx * c - self.dy * s,
            0.0,
            0.0,
            1.0,
            0.0,
            0.0,
            0.0,
            0.0,
            1.0,
        )
    }

    /// `η̇ = J(ψ) μ`.
    pub fn pose_rate(&self, psi: f64, mu: &Vector4<f64>) -> Vector4<f64> {
        self.jacobian(psi) * mu
    }

    /// `∂(J(ψ) μ)/∂ψ`.
    pub fn pose_rate_d_psi(&self, psi: f64, mu: &Vector4<f64>) -> Vector4<f64> {
        let (s, c) = psi.sin_cos();
        let (ml, mm, w) = (mu[0], mu[1], mu[3]);
        Vector4::new(
            -s * ml - c * mm - (self.dx * c - self.dy * s) * w,
            c * ml - s * mm + (-self.dx * s - self.dy * c) * w,
            0.0,
            0.0,
        )
    }
}
