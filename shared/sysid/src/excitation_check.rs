//! Persistence of excitation, checked on the identification data before anything is fitted:
//! data that does not excite every channel gives a model that is noise in the directions it
//! misses (a multisine on three channels and the position hold alone on the fourth fits a
//! DMDc model 490–590 % off), so it is refused with the channel named instead of being fitted.
//!
//! Both model families regress on the velocities and commands; the check is on the data matrix
//! DMDc decomposes, `Ω = [μ_k; u_k]` (8 × m, `k = 0..m−1`, `m = n − 1` snapshots), and on each
//! command row of it. The noise level is the one DMDc's `auto` rank uses: from the full-rank
//! one-step residual of the discrete fit, per velocity channel
//! `σ̂_i² = ‖R_i‖²/(m (1 + ‖A_d,i‖²))` and pooled `σ̂² = mean_i σ̂_i²` (an upper estimate: it
//! includes model error). `λ*(β)`, `β = 8/m`, is the Gavish–Donoho coefficient of
//! [`crate::rank`] (1.43 for m = 999): a direction of `Ω` whose singular value is below
//! `λ*(β) √m σ̂` cannot be told from white noise of level `σ̂`.
//!
//! 1. **Energy per command channel.** `σ_c = (1/m Σ_k (u_c,k − ū_c)²)^½`. The command
//!    `u_c = μ_c,ref` drives the velocity `μ_c` with unit steady-state gain, so it moves `μ_c` by
//!    about `σ_c` at most, and the centred row it adds to `Ω` has norm `√m σ_c`. The channel is
//!    flat when `σ_c ≤ τ_c = max(λ*(β) σ̂_c, m ε S_c)`: at or below the Gavish–Donoho threshold
//!    of the noise on the velocity it commands, or at the rounding level of its own values
//!    (`S_c = max(max_k |u_c,k|, U_c)`, `U_c` the input bound when known; the computed mean of
//!    `m` equal values is off by at most `m ε S_c`, so a channel held constant computes as a
//!    `σ_c` below that).
//! 2. **Rank and condition of `Ω`** (singular values `s₁ ≥ … ≥ s₈`, left singular vectors
//!    `U`, condition `κ = s₁/s₈`):
//!    * numerically, every `s_i` above the floor `max(8, m) ε s₁` (the one [`crate::rank`]
//!      drops) and `κ ≤ ε^{−½} = 2²⁶ ≈ 6.7·10⁷`: the least-squares solution's relative error
//!      is bounded by `ε (2κ/cos θ + κ² tan θ)` (`θ` the angle between the targets and their
//!      fit; Golub & Van Loan, *Matrix Computations*, Thm 5.3.1), with noise `tan θ` is not
//!      small, and at `κ ≥ ε^{−½}` the bound leaves no digit of `[A B]`;
//!    * statistically, every `s_i > τ = λ*(β) √m σ̂`: a direction below it is noise by the
//!      rule DMDc's own `auto` rank applies, so `[A B]` would be made up there. This is the
//!      stricter test: on the paper's plant with its noise, ω_ref at 1.5–10 σ̂ passes (1) but
//!      not (2), and fits 13–22 % off against 6 % with the full multisine.
//!
//!    A failure names the missing direction: the rows of `Ω` (`μ_l … ω`, `μ_l,ref … ω_ref`)
//!    with the largest weight `w_i = (Σ_{j weak} U_ij²)^½` in the subspace of the failing
//!    singular values (`Σ_i w_i²` is its dimension), those with `w_i² ≥ 0.1`.
//!
//! The thresholds are relative to the noise and to machine precision, not a fraction of the
//! input bound: on the paper's plant a channel held by the weak position hold alone varies by
//! 0.4–0.8 % of its bound with the paper's noise (`σ_c ≈ 1.0–1.4 σ̂_c`; refused) and by
//! 0.02–0.2 % without noise (where it identifies exactly, and passes). The 100 s excitation and
//! closed-loop flights in `deploy/scenarios` (`sysid-*`, `mismatch-*`, `paper-*`, `clear`) have
//! `σ_c ≥ 15 σ̂_c` and `s₈ ≥ 2.5 τ`; a window of them keeps less (20 s: `s₈ ≈ 1.3 τ`; 10 s, too
//! short for the multisine's 0.01 Hz harmonics, is refused). The bound only scales the
//! rounding floor and the figure reported.

use crate::Dataset;
use crate::dmdc::{noise_variances, sorted_svd, stack};
use crate::rank::{gavish_donoho_lambda, gavish_donoho_threshold};
use std::fmt::{self, Write as _};

/// The command channels `u = [μ_l,ref, μ_m,ref, μ_n,ref, ω_ref]`.
pub const COMMAND_NAMES: [&str; 4] = ["μ_l,ref", "μ_m,ref", "μ_n,ref", "ω_ref"];
/// The velocity channels `μ = [μ_l, μ_m, μ_n, ω]`.
pub const VELOCITY_NAMES: [&str; 4] = ["μ_l", "μ_m", "μ_n", "ω"];
const UNITS: [&str; 4] = ["m/s", "m/s", "m/s", "rad/s"];

/// The largest condition number of `Ω` accepted, `ε^{−½}`.
pub const MAX_CONDITION: f64 = 67_108_864.0; // 2^26 = 1/√(2^−52)

/// A row of `Ω` is named in a failure when it carries this much of the weak subspace (`w_i²`).
const NAMED_WEIGHT_SQ: f64 = 0.1;

/// What the check knows beyond the data.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ExcitationOptions {
    /// The command bounds `|u_c| ≤ U_c`, when known (a flight's scenario): scales the rounding
    /// floor and the figures reported.
    pub input_max: Option<[f64; 4]>,
}

/// The excitation of one command channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelExcitation {
    /// 0..4: `u[index]`.
    pub index: usize,
    /// `σ_c`: the RMS of the command's deviation from its mean.
    pub std: f64,
    /// `σ̂_c`: the noise on the velocity it commands.
    pub noise_std: f64,
    /// `τ_c = max(λ* σ̂_c, m ε S_c)`: `σ_c` must exceed it.
    pub threshold: f64,
    /// `m ε S_c`, the rounding floor.
    pub floor: f64,
    /// `U_c`, when known.
    pub bound: Option<f64>,
}

impl ChannelExcitation {
    /// `u[c] (name)`.
    pub fn name(&self) -> String {
        format!("u[{}] ({})", self.index, COMMAND_NAMES[self.index])
    }

    /// True when `σ_c > τ_c`.
    pub fn excited(&self) -> bool {
        self.std > self.threshold
    }

    /// `σ_c / σ̂_c` (infinite without noise).
    pub fn snr(&self) -> f64 {
        if self.noise_std > 0.0 {
            self.std / self.noise_std
        } else {
            f64::INFINITY
        }
    }

    /// The figures without the name: `σ = 0 m/s ≤ 8.26e-3 m/s (1.43 × the velocity noise
    /// σ̂ = 5.77e-3 m/s on μ_n), 0.00 % of its bound 1 m/s`.
    pub fn figures(&self) -> String {
        let unit = UNITS[self.index];
        let mut s = format!(
            "σ = {} {unit} {} {} {unit}",
            sci(self.std),
            if self.excited() { ">" } else { "≤" },
            sci(self.threshold),
        );
        if self.threshold > self.floor {
            let _ = write!(
                s,
                " ({:.2} × the velocity noise σ̂ = {} {unit} on {})",
                self.threshold / self.noise_std,
                sci(self.noise_std),
                VELOCITY_NAMES[self.index]
            );
        } else {
            s.push_str(" (the rounding level of its values)");
        }
        if let Some(b) = self.bound {
            let _ = write!(s, ", {:.2} % of its bound {b} {unit}", 100.0 * self.std / b);
        }
        s
    }
}

impl fmt::Display for ChannelExcitation {
    /// `u[2] (μ_n,ref): ` and the [`figures`](Self::figures).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.name(), self.figures())
    }
}

/// `0`, or three significant digits in scientific notation.
fn sci(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else {
        format!("{v:.2e}")
    }
}

/// The figures of the check.
#[derive(Debug, Clone, PartialEq)]
pub struct ExcitationReport {
    /// The data's origin.
    pub origin: String,
    /// Each command channel.
    pub channels: [ChannelExcitation; 4],
    /// Singular values of `Ω = [μ; u]`, descending.
    pub singular_values: Vec<f64>,
    /// The left singular vectors of `Ω` (8 × 8, column `j` belongs to `singular_values[j]`).
    pub directions: nalgebra::DMatrix<f64>,
    /// Singular values above the numerical floor `max(8, m) ε s₁`.
    pub numerical_rank: usize,
    /// `s₁/s₈` (infinite when `s₈ = 0`).
    pub condition: f64,
    /// Pooled velocity noise `σ̂`.
    pub noise_std: f64,
    /// `τ = λ*(β) √m σ̂`.
    pub noise_threshold: f64,
    /// Singular values above `τ` (and the numerical floor).
    pub rank_above_noise: usize,
    /// Snapshots `m`.
    pub snapshots: usize,
}

/// Why the data is refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExcitationError {
    /// Command channels that do not vary beyond the noise.
    #[error("data {origin}: {}", flat_text(channels))]
    FlatChannels {
        /// The data's origin.
        origin: String,
        /// The flat channels.
        channels: Vec<ChannelExcitation>,
    },
    /// `Ω` is rank-deficient or too ill-conditioned for least squares in double precision.
    #[error(
        "data {origin}: the regressor Ω = [μ; u] is numerically rank-deficient: rank {rank} of \
         8 above the rounding floor, condition number {condition:.3e} (least squares in double \
         precision needs at most {MAX_CONDITION:.2e}); the missing direction lies along \
         {along}{}",
        implicated_text(channels)
    )]
    RankDeficient {
        /// The data's origin.
        origin: String,
        /// Singular values above the numerical floor.
        rank: usize,
        /// `s₁/s₈`.
        condition: f64,
        /// The rows of `Ω` spanning the missing direction, with their weights, as text.
        along: String,
        /// The command channels among them.
        channels: Vec<usize>,
    },
    /// Some direction of `Ω` is below the noise threshold.
    #[error(
        "data {origin}: only {rank} of the 8 directions of the regressor Ω = [μ; u] stand \
         above the noise threshold τ = {threshold:.3e} (Gavish–Donoho, velocity noise σ̂ = \
         {noise_std:.2e}); the weakest, s₈ = {smallest:.3e} (condition number \
         {condition:.1}), lies along {along}{}",
        implicated_text(channels)
    )]
    BelowNoise {
        /// The data's origin.
        origin: String,
        /// Singular values above `τ`.
        rank: usize,
        /// `s₈`.
        smallest: f64,
        /// `τ`.
        threshold: f64,
        /// `σ̂`.
        noise_std: f64,
        /// `s₁/s₈`.
        condition: f64,
        /// The rows of `Ω` spanning the weak directions, with their weights, as text.
        along: String,
        /// The command channels among them.
        channels: Vec<usize>,
    },
}

fn flat_text(channels: &[ChannelExcitation]) -> String {
    match channels {
        [c] => format!(
            "command channel {} is not excited: {}",
            c.name(),
            c.figures()
        ),
        _ => {
            let names: Vec<String> = channels.iter().map(ChannelExcitation::name).collect();
            let each: Vec<String> = channels.iter().map(ToString::to_string).collect();
            format!(
                "command channels {} are not excited: {}",
                names.join(", "),
                each.join("; ")
            )
        }
    }
}

fn implicated_text(channels: &[usize]) -> String {
    match channels {
        [] => ": the velocities, not the commands, lack a direction".into(),
        [c] => format!(
            ": command channel u[{c}] ({}) is not excited enough",
            COMMAND_NAMES[*c]
        ),
        _ => {
            let names: Vec<String> = channels
                .iter()
                .map(|c| format!("u[{c}] ({})", COMMAND_NAMES[*c]))
                .collect();
            format!(
                ": command channels {} are not excited independently enough",
                names.join(", ")
            )
        }
    }
}

/// The name of row `i` of `Ω`.
fn row_name(i: usize) -> &'static str {
    if i < 4 {
        VELOCITY_NAMES[i]
    } else {
        COMMAND_NAMES[i - 4]
    }
}

impl ExcitationReport {
    /// `λ*(8/m)`.
    pub fn lambda(&self) -> f64 {
        gavish_donoho_lambda(8.0 / self.snapshots.max(8) as f64)
    }

    /// The weight `w_i` of each row of `Ω` in the subspace of the singular values from
    /// `first` on, descending, with the row index.
    pub fn weak_rows(&self, first: usize) -> Vec<(usize, f64)> {
        let d = &self.directions;
        let mut w: Vec<(usize, f64)> = (0..d.nrows())
            .map(|i| {
                let s: f64 = (first..d.ncols()).map(|j| d[(i, j)].powi(2)).sum();
                (i, s.sqrt())
            })
            .collect();
        w.sort_by(|a, b| b.1.total_cmp(&a.1));
        w
    }

    /// The rows named for the weak subspace from `first` on, as text, and the command channels
    /// among them.
    fn describe_weak(&self, first: usize) -> (String, Vec<usize>) {
        let rows = self.weak_rows(first);
        let mut named: Vec<(usize, f64)> = rows
            .iter()
            .copied()
            .filter(|(_, w)| w * w >= NAMED_WEIGHT_SQ)
            .collect();
        if named.is_empty() {
            named = rows.into_iter().take(2).collect();
        }
        let text: Vec<String> = named
            .iter()
            .map(|(i, w)| format!("{} ({w:.2})", row_name(*i)))
            .collect();
        let mut channels: Vec<usize> = named
            .iter()
            .filter(|(i, _)| *i >= 4)
            .map(|(i, _)| i - 4)
            .collect();
        channels.sort_unstable();
        let mut along = text.join(", ");
        // A velocity and its own command together: the response follows the command so
        // closely that A's and B's terms for it cannot be told apart.
        for &c in &channels {
            if named.iter().any(|(i, _)| *i == c) {
                let _ = write!(
                    along,
                    " ({} follows {} within the noise: its A and B terms are not told apart)",
                    VELOCITY_NAMES[c], COMMAND_NAMES[c]
                );
            }
        }
        (along, channels)
    }

    /// The check: `Ok` when every channel is excited and `Ω` is well determined.
    pub fn check(&self) -> Result<(), ExcitationError> {
        let flat: Vec<ChannelExcitation> = self
            .channels
            .iter()
            .filter(|c| !c.excited())
            .copied()
            .collect();
        if !flat.is_empty() {
            return Err(ExcitationError::FlatChannels {
                origin: self.origin.clone(),
                channels: flat,
            });
        }
        let n = self.singular_values.len();
        if self.numerical_rank < n || self.condition > MAX_CONDITION {
            let (along, channels) = self.describe_weak(self.numerical_rank.min(n - 1));
            return Err(ExcitationError::RankDeficient {
                origin: self.origin.clone(),
                rank: self.numerical_rank,
                condition: self.condition,
                along,
                channels,
            });
        }
        if self.rank_above_noise < n {
            let (along, channels) = self.describe_weak(self.rank_above_noise);
            return Err(ExcitationError::BelowNoise {
                origin: self.origin.clone(),
                rank: self.rank_above_noise,
                smallest: self.singular_values[n - 1],
                threshold: self.noise_threshold,
                noise_std: self.noise_std,
                condition: self.condition,
                along,
                channels,
            });
        }
        Ok(())
    }

    /// Two lines of figures for a report.
    pub fn summary(&self) -> String {
        let mut s = format!(
            "excitation: command σ / velocity noise σ̂ (must exceed λ* = {:.2}):",
            self.lambda()
        );
        for c in &self.channels {
            let r = c.snr();
            if r < 1e3 {
                let _ = write!(s, " {} {r:.1}", COMMAND_NAMES[c.index]);
            } else {
                let _ = write!(s, " {} {r:.0e}", COMMAND_NAMES[c.index]);
            }
        }
        let n = self.singular_values.len();
        let _ = write!(
            s,
            "\n  Ω = [μ; u]: {} of {n} singular values above the noise threshold τ = {:.3e} \
             (s₈ = {:.3e}), condition number {:.1}",
            self.rank_above_noise,
            self.noise_threshold,
            self.singular_values[n - 1],
            self.condition
        );
        s
    }
}

/// The figures of the excitation check on `data` (see the module doc).
pub fn excitation_report(data: &Dataset, options: &ExcitationOptions) -> ExcitationReport {
    let n = data.len();
    let m = n - 1;
    let lambda = gavish_donoho_lambda(8.0 / m.max(8) as f64);
    let noise = noise_variances(data).map(f64::sqrt);
    let channels: [ChannelExcitation; 4] = std::array::from_fn(|c| {
        let u: Vec<f64> = data.u[..m].iter().map(|v| v[c]).collect();
        let mean = u.iter().sum::<f64>() / m as f64;
        let std = (u.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / m as f64).sqrt();
        let bound = options.input_max.map(|b| b[c]);
        let scale = u
            .iter()
            .fold(bound.unwrap_or(0.0), |acc, v| acc.max(v.abs()));
        let floor = m as f64 * f64::EPSILON * scale;
        ChannelExcitation {
            index: c,
            std,
            noise_std: noise[c],
            threshold: (lambda * noise[c]).max(floor),
            floor,
            bound,
        }
    });
    let omega = stack(&[&data.mu, &data.u], 0..m);
    let (directions, s, _) = sorted_svd(&omega);
    let s1 = s.first().copied().unwrap_or(0.0);
    let floor = m.max(8) as f64 * f64::EPSILON * s1;
    let numerical_rank = s.iter().take_while(|&&v| v > floor).count();
    let pooled = (noise.iter().map(|v| v * v).sum::<f64>() / 4.0).sqrt();
    let tau = gavish_donoho_threshold(8, m, pooled);
    let rank_above_noise = s.iter().take_while(|&&v| v > floor && v > tau).count();
    let last = s.last().copied().unwrap_or(0.0);
    ExcitationReport {
        origin: data.origin.clone(),
        channels,
        condition: if last > 0.0 { s1 / last } else { f64::INFINITY },
        singular_values: s,
        directions,
        numerical_rank,
        noise_std: pooled,
        noise_threshold: tau,
        rank_above_noise,
        snapshots: m,
    }
}

/// The excitation check on `data`: the figures when it passes, what is missing when not.
pub fn check_excitation(
    data: &Dataset,
    options: &ExcitationOptions,
) -> Result<ExcitationReport, ExcitationError> {
    let report = excitation_report(data, options);
    report.check()?;
    Ok(report)
}
