//! System identification of the velocity dynamics from flight data (Recalde et al. 2022,
//! Section 3): the two model families of the paper fitted from sampled velocities `μ_k` and held
//! commands `u_k = μ_ref,k`, their validation, and excitation signals to fly for the data.
//!
//! * DMDc ([`identify_dmdc`], paper eqs. 31–35, Algorithm 1): `μ̇ ≈ [A B] Ω`, `Ω = [μ; u]`,
//!   `Φ = Χ' V̄ Σ̄⁻¹ Ūᵀ` from the SVD of `Ω` truncated to `r̄` singular values chosen by
//!   [`RankSelection`] — a fixed rank, an energy fraction `Σ_{i≤r}σᵢ²/Σσᵢ²`, or the Gavish–Donoho
//!   optimal hard threshold `λ*(β)√m σ̂`. `Χ'` is either exact (zero-order-hold discrete fit
//!   `μ_{k+1} = A_d μ_k + B_d u_k` and `[A B] = log([[A_d, B_d], [0, I]])/Δt`) or the paper's
//!   `λ/(s+λ)`-filtered derivative `λ(μ − Fμ)` against `[Fμ; Fu]`.
//! * Euler–Lagrange ([`identify_el`], eq. 25): `F u = F Θ(μ̇, μ) ζ`, linear in `ζ₁..ζ₁₉` with
//!   `a`, `b` given, by least squares per channel (bounded by Clarabel when asked), reporting
//!   which parameters the data cannot identify instead of printing noise.
//! * Validation ([`validate()`]): the model simulated from the measured commands against the
//!   measured velocities, `ISE_i = Σ (μ_i − μ̂_i)² Δt` (the paper's Fig. 6).
//! * Excitation ([`Excitation`]): multisine or PRBS per channel within the input bounds and rate
//!   limits, with a weak position hold.
//! * Excitation check ([`check_excitation`]), before fitting: every command channel must vary
//!   beyond the velocity noise, and `Ω = [μ; u]` must have full numerical rank, a condition
//!   number below `ε^{−½}` and every singular value above the noise threshold; a failure names
//!   the channel.
//!
//! Pure numerics: no files, no transport; `hexa sysid` reads logs and writes model files.

#![warn(missing_docs)]

mod data;
pub mod dmdc;
pub mod el;
pub mod excitation;
pub mod excitation_check;
pub mod filter;
pub mod logm;
pub mod rank;
pub mod validate;

pub use data::{CSV_COLUMNS, Dataset};
pub use dmdc::{Derivative, DmdcFit, DmdcOptions, dead_time_scan, identify_dmdc};
pub use el::{ElFit, ElOptions, ElParam, Identifiability, ZetaBound, identify_el};
pub use excitation::{Excitation, ExcitationSpec, InputLimits, SignalKind};
pub use excitation_check::{
    ChannelExcitation, ExcitationError, ExcitationOptions, ExcitationReport, check_excitation,
    excitation_report,
};
pub use rank::RankSelection;
pub use validate::{Validation, simulate, validate};

/// Why an identification could not be done.
#[derive(Debug, thiserror::Error)]
pub enum SysidError {
    /// The data is unusable; `origin` names the file (and line).
    #[error("data {origin}: {reason}")]
    Data {
        /// File, or file:line.
        origin: String,
        /// What is wrong.
        reason: String,
    },
    /// An option is out of its domain.
    #[error("option --{option}: {reason}")]
    Option {
        /// The option.
        option: String,
        /// What is wrong.
        reason: String,
    },
    /// The discrete-time fit has no continuous-time counterpart.
    #[error("DMDc: {reason}")]
    Conversion {
        /// Why.
        reason: String,
    },
    /// The fitted model cannot be used (e.g. a singular inertia matrix).
    #[error("model: {0}")]
    Model(String),
    /// The bounded least-squares QP failed.
    #[error("Clarabel: {0}")]
    Solver(String),
}
