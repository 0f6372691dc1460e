//! DMDc (paper eqs. 31–35, Algorithm 1): `Χ' ≈ Φ Ω` with `Ω = [Χ; Γ]` the stacked velocities
//! and commands, `Φ = Χ' V̄ Σ̄⁻¹ Ūᵀ` from the truncated SVD `Ω ≈ Ū Σ̄ V̄ᵀ`, split as
//! `[Ā B̄] = [Χ' V̄ Σ̄⁻¹ Ū₁ᵀ, Χ' V̄ Σ̄⁻¹ Ū₂ᵀ]`.
//!
//! The paper's `Χ'` is the acceleration `μ̇`. Two ways to get it from sampled data:
//! * [`Derivative::Zoh`] (default): no differentiation at all. With the command held between
//!   samples, `μ_{k+1} = A_d μ_k + B_d u_k` exactly, where
//!   `[[A_d, B_d], [0, I]] = exp([[A, B], [0, 0]] Δt)`; DMDc fits `[A_d B_d]` on
//!   `Χ' = [μ_1 … μ_s]`, and `[A B]` is read off the matrix logarithm of the augmented matrix.
//! * [`Derivative::Filter`]: the paper's `λ/(s+λ)` filtering (see `filter`): both sides
//!   filtered, `Χ' = s F μ = λ(μ − F μ)`, `Ω = [F μ; F u]`; exact in continuous time for a
//!   linear plant, with the error of the first-order-hold reconstruction between samples.
//!
//! The noise level for the optimal hard threshold is estimated from the full-rank one-step
//! residual of the discrete fit, `σ̂² = mean_i ‖R_i‖²/(m (1 + ‖A_d,i‖²))` (row `i` of the residual
//! holds the noise at `k+1` and `A_d,i` times that at `k`); it includes any model error, so it is
//! an upper estimate and the threshold errs towards keeping fewer directions only when the
//! model is poor. Through the filter, white noise shrinks by `√((1 − e)/(1 + e))`, `e = exp(−λΔt)`.

use crate::filter::{check_lambda, filtered_derivative, lowpass_foh, lowpass_zoh, settle_time_s};
use crate::logm::logm;
use crate::rank::{RankSelection, gavish_donoho_threshold, select_rank};
use crate::{Dataset, SysidError};
use hexa_model::DmdcDynamics;
use nalgebra::{DMatrix, Matrix4};
use std::fmt;

/// How the acceleration `Χ'` is obtained.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Derivative {
    /// Exact zero-order-hold discretisation and the matrix logarithm.
    #[default]
    Zoh,
    /// The paper's `λ/(s+λ)` filter on both sides.
    Filter {
        /// `λ` \[1/s\] (the paper: 1).
        lambda: f64,
    },
}

impl fmt::Display for Derivative {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Zoh => write!(f, "zoh (discrete fit + matrix logarithm)"),
            Self::Filter { lambda } => write!(f, "filter λ/(s+λ), λ = {lambda} 1/s"),
        }
    }
}

/// DMDc options.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DmdcOptions {
    /// SVD truncation.
    pub rank: RankSelection,
    /// Where the acceleration comes from.
    pub derivative: Derivative,
    /// Instrumental variables (zoh only): `Φ = Χ' Zᵀ (Ω Zᵀ)⁺` with the instruments
    /// `Z = [μ_{k−1}; u_k]`, whose noise is independent of that in `Ω = [μ_k; u_k]`; this
    /// removes the bias white measurement noise gives least squares (it shrinks the
    /// poorly excited directions, e.g. the fast poles under rate-limited inputs). The
    /// pseudo-inverse is truncated to the rank chosen on `Ω`.
    pub instrument: bool,
}

impl DmdcOptions {
    /// Checks the options' domains (before any data is read, if the caller wishes).
    pub fn validate(&self) -> Result<(), SysidError> {
        match self.derivative {
            Derivative::Zoh => Ok(()),
            Derivative::Filter { lambda } => check_lambda(lambda),
        }
    }
}

/// A DMDc fit.
#[derive(Debug, Clone, PartialEq)]
pub struct DmdcFit {
    /// `A`.
    pub a: Matrix4<f64>,
    /// `B`.
    pub b: Matrix4<f64>,
    /// Singular values of `Ω`, descending.
    pub singular_values: Vec<f64>,
    /// The kept rank `r̄`.
    pub rank: usize,
    /// Estimated noise standard deviation on the velocity samples.
    pub noise_std: f64,
    /// The hard threshold applied (for `auto`), in `Ω`'s units.
    pub threshold: Option<f64>,
    /// Snapshots used.
    pub snapshots: usize,
    /// The options used.
    pub options: DmdcOptions,
}

impl DmdcFit {
    /// The fit as model dynamics.
    pub fn dynamics(&self) -> DmdcDynamics {
        DmdcDynamics {
            a: self.a,
            b: self.b,
        }
    }

    /// `‖[A B] − [A₀ B₀]‖_F / ‖[A₀ B₀]‖_F`.
    pub fn relative_error(&self, truth: &DmdcDynamics) -> f64 {
        let d = (self.a - truth.a).norm_squared() + (self.b - truth.b).norm_squared();
        let t = truth.a.norm_squared() + truth.b.norm_squared();
        (d / t).sqrt()
    }
}

/// `Φ = Χ' V̄ Σ̄⁻¹ Ūᵀ` (eq. 34) with the SVD of `Ω` truncated to `rank`; also the singular values.
fn dmd_solve(target: &DMatrix<f64>, omega: &DMatrix<f64>, rank: usize) -> DMatrix<f64> {
    let (u, s, vt) = sorted_svd(omega);
    let r = rank.min(s.len());
    let u_r = u.columns(0, r);
    let v_r = vt.rows(0, r).transpose();
    let sinv = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
        r,
        s.iter().take(r).map(|v| 1.0 / v),
    ));
    target * v_r * sinv * u_r.transpose()
}

/// The SVD of `Ω` with singular values in descending order.
pub(crate) fn sorted_svd(omega: &DMatrix<f64>) -> (DMatrix<f64>, Vec<f64>, DMatrix<f64>) {
    let svd = omega.clone().svd(true, true);
    let (Some(u), Some(vt)) = (svd.u, svd.v_t) else {
        unreachable!("the SVD was asked for both singular-vector sets")
    };
    let mut order: Vec<usize> = (0..svd.singular_values.len()).collect();
    order.sort_by(|&i, &j| svd.singular_values[j].total_cmp(&svd.singular_values[i]));
    let s: Vec<f64> = order.iter().map(|&i| svd.singular_values[i]).collect();
    let u = DMatrix::from_columns(&order.iter().map(|&i| u.column(i)).collect::<Vec<_>>());
    let vt = DMatrix::from_rows(&order.iter().map(|&i| vt.row(i)).collect::<Vec<_>>());
    (u, s, vt)
}

pub(crate) fn stack(
    rows: &[&[nalgebra::Vector4<f64>]],
    range: std::ops::Range<usize>,
) -> DMatrix<f64> {
    let m = range.len();
    let mut out = DMatrix::zeros(4 * rows.len(), m);
    for (g, sig) in rows.iter().enumerate() {
        for (c, k) in range.clone().enumerate() {
            for i in 0..4 {
                out[(4 * g + i, c)] = sig[k][i];
            }
        }
    }
    out
}

/// Noise variance on each velocity channel `μ_i` from the full-rank one-step residual of the
/// discrete fit, `‖R_i‖²/(m (1 + ‖A_d,i‖²))`.
pub(crate) fn noise_variances(data: &Dataset) -> [f64; 4] {
    let n = data.len();
    let target = stack(&[&data.mu], 1..n);
    let omega = stack(&[&data.mu, &data.u], 0..n - 1);
    let (_, s, _) = sorted_svd(&omega);
    let full = select_rank(&s, 8, n - 1, RankSelection::Full, 0.0);
    let phi = dmd_solve(&target, &omega, full);
    let resid = &target - &phi * &omega;
    let m = (n - 1) as f64;
    let mut out = [0.0; 4];
    for (i, v) in out.iter_mut().enumerate() {
        let ad_row: f64 = (0..4).map(|j| phi[(i, j)].powi(2)).sum();
        *v = resid.row(i).norm_squared() / (m * (1.0 + ad_row));
    }
    out
}

/// Noise standard deviation on `μ`, pooled over the channels of [`noise_variances`].
pub(crate) fn noise_estimate(data: &Dataset) -> f64 {
    let mut acc = 0.0;
    for v in noise_variances(data) {
        acc += v;
    }
    (acc / 4.0).sqrt()
}

/// Identifies `μ̇ = A μ + B u` from `data`.
pub fn identify_dmdc(data: &Dataset, options: &DmdcOptions) -> Result<DmdcFit, SysidError> {
    options.validate()?;
    let n = data.len();
    let dt = data.dt();
    let noise_std = noise_estimate(data);
    let (target, omega, omega_noise) = match options.derivative {
        Derivative::Zoh => (
            stack(&[&data.mu], 1..n),
            stack(&[&data.mu, &data.u], 0..n - 1),
            noise_std,
        ),
        Derivative::Filter { lambda } => {
            let f = Filtered::new(data, lambda);
            let skip = ((settle_time_s(lambda) / dt).ceil() as usize).min(n);
            if n - skip < 20 {
                return Err(SysidError::Data {
                    origin: data.origin.clone(),
                    reason: format!(
                        "{:.1} s of data: the λ = {lambda} filter needs {:.1} s to settle plus \
                         2 s to fit",
                        n as f64 * dt,
                        settle_time_s(lambda)
                    ),
                });
            }
            let e = (-lambda * dt).exp();
            (
                stack(&[&f.mu_dot], skip..n),
                stack(&[&f.mu, &f.u], skip..n),
                noise_std * ((1.0 - e) / (1.0 + e)).sqrt(),
            )
        }
    };
    let m = omega.ncols();
    let (_, s, _) = sorted_svd(&omega);
    let rank = select_rank(&s, 8, m, options.rank, omega_noise);
    if rank == 0 {
        return Err(SysidError::Data {
            origin: data.origin.clone(),
            reason: "no singular value of the data matrix is above the threshold: the data \
                     carries no excitation"
                .into(),
        });
    }
    let phi = if options.instrument {
        if options.derivative != Derivative::Zoh {
            return Err(SysidError::Option {
                option: "instrument".into(),
                reason: "the lag-1 instrument needs white noise, which the filter correlates: \
                         use it with --derivative zoh"
                    .into(),
            });
        }
        let z = stack(&[&data.mu, &data.u], 0..n - 1);
        // Drop the first snapshot: its instrument would be μ_{−1}.
        let mut zi = z.clone();
        for c in 1..m {
            for i in 0..4 {
                zi[(i, c)] = z[(i, c - 1)];
            }
        }
        let cols = 1..m;
        let (x1, o1, z1) = (
            target.columns(1, cols.len()).into_owned(),
            omega.columns(1, cols.len()).into_owned(),
            zi.columns(1, cols.len()).into_owned(),
        );
        let cross = &o1 * z1.transpose();
        let (u, sv, vt) = sorted_svd(&cross);
        let r = rank.min(sv.len());
        let mut pinv = DMatrix::zeros(8, 8);
        for i in 0..r {
            pinv += vt.row(i).transpose() * u.column(i).transpose() / sv[i];
        }
        x1 * z1.transpose() * pinv
    } else {
        dmd_solve(&target, &omega, rank)
    };
    let (a, b) = match options.derivative {
        Derivative::Zoh => {
            let mut aug = DMatrix::<f64>::identity(8, 8);
            aug.view_mut((0, 0), (4, 8)).copy_from(&phi);
            let l = logm(&aug).ok_or_else(|| SysidError::Conversion {
                reason: format!(
                    "the discrete-time fit (rank {rank}) has an eigenvalue on the negative real \
                     axis or at 0, so it has no continuous-time counterpart: raise --rank or \
                     use --derivative filter"
                ),
            })? / dt;
            (
                Matrix4::from_fn(|i, j| l[(i, j)]),
                Matrix4::from_fn(|i, j| l[(i, j + 4)]),
            )
        }
        Derivative::Filter { .. } => (
            Matrix4::from_fn(|i, j| phi[(i, j)]),
            Matrix4::from_fn(|i, j| phi[(i, j + 4)]),
        ),
    };
    Ok(DmdcFit {
        a,
        b,
        threshold: matches!(options.rank, RankSelection::Auto)
            .then(|| gavish_donoho_threshold(8, m, omega_noise)),
        singular_values: s,
        rank,
        noise_std,
        snapshots: if options.instrument { m - 1 } else { m },
        options: *options,
    })
}

/// The filtered signals of a dataset (velocities with a first-order hold, commands with a
/// zero-order hold) and the filtered accelerations.
#[derive(Debug, Clone)]
pub struct Filtered {
    /// `F μ`.
    pub mu: Vec<nalgebra::Vector4<f64>>,
    /// `s F μ = λ (μ − F μ)`.
    pub mu_dot: Vec<nalgebra::Vector4<f64>>,
    /// `F u`.
    pub u: Vec<nalgebra::Vector4<f64>>,
}

impl Filtered {
    /// Filters `data` with `λ/(s+λ)`.
    pub fn new(data: &Dataset, lambda: f64) -> Self {
        let dt = data.dt();
        let n = data.len();
        let mut mu = vec![nalgebra::Vector4::zeros(); n];
        let mut mu_dot = mu.clone();
        let mut u = mu.clone();
        for i in 0..4 {
            let x: Vec<f64> = data.mu.iter().map(|v| v[i]).collect();
            let fx = lowpass_foh(&x, lambda, dt);
            let dx = filtered_derivative(&x, &fx, lambda);
            let c: Vec<f64> = data.u.iter().map(|v| v[i]).collect();
            let fc = lowpass_zoh(&c, lambda, dt);
            for k in 0..n {
                mu[k][i] = fx[k];
                mu_dot[k][i] = dx[k];
                u[k][i] = fc[k];
            }
        }
        Self { mu, mu_dot, u }
    }
}

/// One-step residual RMS of the full-rank discrete fit `μ_{k+1} = A_d μ_k + B_d u_{k−d}` for
/// each input shift `d = 0..=max_shift` samples, on the same snapshots for every `d`. A dead
/// time between command and response shows as the minimum at `d > 0`; model files have no
/// delay, so this is a diagnostic (the fit itself uses `d = 0`).
pub fn dead_time_scan(data: &Dataset, max_shift: usize) -> Vec<(usize, f64)> {
    let n = data.len();
    let max_shift = max_shift.min(n.saturating_sub(22));
    let m = n - 1 - max_shift;
    (0..=max_shift)
        .map(|d| {
            let mut omega = DMatrix::zeros(8, m);
            let mut target = DMatrix::zeros(4, m);
            for c in 0..m {
                let k = c + max_shift;
                for i in 0..4 {
                    omega[(i, c)] = data.mu[k][i];
                    omega[(4 + i, c)] = data.u[k - d][i];
                    target[(i, c)] = data.mu[k + 1][i];
                }
            }
            let (_, s, _) = sorted_svd(&omega);
            let r = select_rank(&s, 8, m, RankSelection::Full, 0.0);
            let phi = dmd_solve(&target, &omega, r);
            let resid = &target - phi * &omega;
            (d, (resid.norm_squared() / (4 * m) as f64).sqrt())
        })
        .collect()
}
