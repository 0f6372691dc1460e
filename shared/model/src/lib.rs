//! Hexacopter models of the paper (Recalde et al., Sensors 2022, 22, 4712), as pure functions.
//!
//! State `x = [η; μ] ∈ R⁸`: `η = [x, y, z, ψ]` is the pose of the controlled point in the
//! inertial frame, `μ = [μ_l, μ_m, μ_n, ω]` the body-frame maneuverability velocities.
//! Input `u = μ_ref ∈ R⁴`, the velocity references an autopilot accepts.
//!
//! * Kinematics (eq. 3): `η̇ = J(ψ) μ` with the offsets `(d_x, d_y)` of the controlled point
//!   from the centre of mass ([`Kinematics`]).
//! * Dynamics ([`Dynamics`]): the DMDc model `μ̇ = A μ + B u` (Tables 2–3) or the reduced
//!   Euler–Lagrange model `u = H μ̇ + C(μ) μ` (eqs. 23–24, Table 1), i.e. `μ̇ = H⁻¹ (u − C(μ) μ)`.
//!   A plant may add a body-frame acceleration disturbance `d` (wind): `μ̇ = f(μ, u) + d`.
//! * Discretisation ([`Rk4`]): classic fourth-order Runge–Kutta over a zero-order-hold interval,
//!   split in equal substeps, with the exact Jacobians `∂x⁺/∂x`, `∂x⁺/∂u` of the discrete map
//!   obtained by differentiating every RK4 stage (not by finite differences).
//! * Model files ([`ModelFile`]): TOML, see `deploy/models/paper-dmd.toml`.
//! * Angles: [`wrap_angle`] into `(−π, π]`, for every yaw difference.

mod angle;
mod dynamics;
mod file;
mod kinematics;
mod model;
mod pattern;
mod rk4;

pub use angle::wrap_angle;
pub use dynamics::{DmdcDynamics, Dynamics, EulerLagrangeDynamics};
pub use file::{ModelError, ModelFile};
pub use kinematics::Kinematics;
pub use model::VehicleModel;
pub use pattern::JacobianPattern;
pub use rk4::{Rk4, StepJacobians};

/// Number of states: pose `η` (4) and velocities `μ` (4).
pub const NX: usize = 8;
/// Number of inputs: the velocity references `μ_ref`.
pub const NU: usize = 4;

/// Full state `[x, y, z, ψ, μ_l, μ_m, μ_n, ω]`.
pub type State = nalgebra::SVector<f64, NX>;
/// Input `[μ_l,ref, μ_m,ref, μ_n,ref, ω_ref]`.
pub type Input = nalgebra::SVector<f64, NU>;
/// Body-frame acceleration disturbance added to `μ̇` (wind, gusts).
pub type Disturbance = nalgebra::SVector<f64, NU>;
/// `∂f/∂x` of the continuous dynamics, and `∂x⁺/∂x` of a discrete step.
pub type StateJacobian = nalgebra::SMatrix<f64, NX, NX>;
/// `∂f/∂u` of the continuous dynamics, and `∂x⁺/∂u` of a discrete step.
pub type InputJacobian = nalgebra::SMatrix<f64, NX, NU>;
