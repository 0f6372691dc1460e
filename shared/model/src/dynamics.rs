//! The velocity dynamics `μ̇ = f(μ, u)`: DMDc (linear) or reduced Euler–Lagrange (nonlinear).

use nalgebra::{Matrix4, Vector4};

/// `μ̇ = A μ + B u`, the model identified by DMDc (paper eqs. 30–36, Tables 2–3).
#[derive(Debug, Clone, PartialEq)]
pub struct DmdcDynamics {
    /// State matrix `A`.
    pub a: Matrix4<f64>,
    /// Input matrix `B`.
    pub b: Matrix4<f64>,
}

/// `u = H μ̇ + C(μ) μ` (paper eqs. 23–24, A1–A2) with parameters `ζ₁..ζ₁₉` and the geometric
/// parameters `a`, `b`:
///
/// `H = [[ζ1,0,0,ζ2],[0,ζ3,0,ζ4],[0,0,ζ5,0],[b ζ6, a ζ7, 0, ζ8(a²+b²)+ζ9]]`,
/// `C = [[ζ10, ω ζ11, 0, a ω ζ12],[ω ζ13, ζ14, 0, b ω ζ15],[0,0,ζ16,0],[a ω ζ17, b ω ζ18, 0, ζ19]]`.
#[derive(Debug, Clone, PartialEq)]
pub struct EulerLagrangeDynamics {
    /// `ζ₁..ζ₁₉` (index 0 is `ζ₁`).
    pub zeta: [f64; 19],
    /// Geometric parameter `a` \[m\].
    pub a: f64,
    /// Geometric parameter `b` \[m\].
    pub b: f64,
    h_inv: Matrix4<f64>,
}

impl EulerLagrangeDynamics {
    /// Builds the model; `None` if `H(ζ, a, b)` is singular.
    pub fn new(zeta: [f64; 19], a: f64, b: f64) -> Option<Self> {
        let h = Self::inertia(&zeta, a, b);
        let h_inv = h.try_inverse()?;
        Some(Self { zeta, a, b, h_inv })
    }

    /// The inertia matrix `H(ζ, a, b)`.
    pub fn inertia(z: &[f64; 19], a: f64, b: f64) -> Matrix4<f64> {
        Matrix4::new(
            z[0],
            0.0,
            0.0,
            z[1],
            0.0,
            z[2],
            0.0,
            z[3],
            0.0,
            0.0,
            z[4],
            0.0,
            b * z[5],
            a * z[6],
            0.0,
            z[7] * (a * a + b * b) + z[8],
        )
    }

    /// `H⁻¹`, computed once.
    pub fn inertia_inverse(&self) -> &Matrix4<f64> {
        &self.h_inv
    }

    /// `C(ζ, μ) μ`.
    fn coriolis_times_mu(&self, mu: &Vector4<f64>) -> Vector4<f64> {
        let z = &self.zeta;
        let (l, m, n, w) = (mu[0], mu[1], mu[2], mu[3]);
        Vector4::new(
            z[9] * l + w * z[10] * m + self.a * w * z[11] * w,
            w * z[12] * l + z[13] * m + self.b * w * z[14] * w,
            z[15] * n,
            self.a * w * z[16] * l + self.b * w * z[17] * m + z[18] * w,
        )
    }

    /// `∂(C(ζ, μ) μ)/∂μ`.
    fn coriolis_times_mu_d_mu(&self, mu: &Vector4<f64>) -> Matrix4<f64> {
        let z = &self.zeta;
        let (a, b) = (self.a, self.b);
        let (l, m, w) = (mu[0], mu[1], mu[3]);
        Matrix4::new(
            z[9],
            w * z[10],
            0.0,
            z[10] * m + 2.0 * a * z[11] * w,
            w * z[12],
            z[13],
            0.0,
            z[12] * l + 2.0 * b * z[14] * w,
            0.0,
            0.0,
            z[15],
            0.0,
            a * z[16] * w,
            b * z[17] * w,
            0.0,
            a * z[16] * l + b * z[17] * m + z[18],
        )
    }
}

/// The two model families of the paper.
#[derive(Debug, Clone, PartialEq)]
pub enum Dynamics {
    /// Linear, from dynamic mode decomposition with control.
    Dmdc(DmdcDynamics),
    /// Nonlinear, from the Euler–Lagrange formulation.
    EulerLagrange(EulerLagrangeDynamics),
}

impl Dynamics {
    /// `μ̇ = f(μ, u)`.
    pub fn accel(&self, mu: &Vector4<f64>, u: &Vector4<f64>) -> Vector4<f64> {
        match self {
            Dynamics::Dmdc(m) => m.a * mu + m.b * u,
            Dynamics::EulerLagrange(m) => m.h_inv * (u - m.coriolis_times_mu(mu)),
        }
    }

    /// `(∂f/∂μ, ∂f/∂u)` at `(μ, u)`.
    pub fn accel_jacobians(
        &self,
        mu: &Vector4<f64>,
        _u: &Vector4<f64>,
    ) -> (Matrix4<f64>, Matrix4<f64>) {
        match self {
            Dynamics::Dmdc(m) => (m.a, m.b),
            Dynamics::EulerLagrange(m) => (-(m.h_inv * m.coriolis_times_mu_d_mu(mu)), m.h_inv),
        }
    }
}
