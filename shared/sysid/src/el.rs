//! The Euler–Lagrange fit (paper eq. 25): `u = Θ(μ̇, μ) ζ`, linear in `ζ₁..ζ₁₉` with `a`, `b`
//! given. Row by row (each command channel involves its own parameters):
//!
//! * `u_l = ζ1 μ̇_l + ζ2 ω̇ + ζ10 μ_l + ζ11 ω μ_m + ζ12 a ω²`
//! * `u_m = ζ3 μ̇_m + ζ4 ω̇ + ζ13 ω μ_l + ζ14 μ_m + ζ15 b ω²`
//! * `u_n = ζ5 μ̇_n + ζ16 μ_n`
//! * `u_ω = ζ6 b μ̇_l + ζ7 a μ̇_m + ζ8 (a² + b²) ω̇ + ζ9 ω̇ + ζ17 a ω μ_l + ζ18 b ω μ_m + ζ19 ω`
//!
//! As in the paper every signal is filtered by `λ/(s+λ)` (λ = 1 by default) and `μ̇` is the
//! filtered derivative `λ(μ − F μ)`; since `Θ ζ` is linear in `ζ`, `F u = (F Θ) ζ` holds column
//! by column. Each channel is solved by least squares on unit-scaled columns, by a truncated
//! SVD (minimum-norm), or — when bounds are given — as a bound-constrained QP by Clarabel.
//!
//! Identifiability is decided from the data, not assumed: a parameter whose regressor column is
//! zero (multiplied by `a` or `b` = 0, or a signal never excited) is reported as not
//! identifiable and set to 0 (within its bounds); columns that are linearly dependent (e.g.
//! `ζ8` and `ζ9` when `a² + b² ≠ 0`: only `(a² + b²) ζ8 + ζ9` is seen) are reported as a
//! combination. Standard errors are the nominal least-squares ones (`σ̂² (ΘᵀΘ)⁻¹`); the filter
//! correlates the residuals, so they are optimistic.

use crate::dmdc::Filtered;
use crate::filter::{lowpass_foh, settle_time_s};
use crate::{Dataset, SysidError};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use hexa_model::EulerLagrangeDynamics;
use nalgebra::{DMatrix, DVector};

/// Bounds on one parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZetaBound {
    /// Parameter number, 1..=19.
    pub index: usize,
    /// Lower bound (may be −∞).
    pub lo: f64,
    /// Upper bound (may be +∞).
    pub hi: f64,
}

impl std::str::FromStr for ZetaBound {
    type Err = SysidError;

    /// `I:LO:HI`, either bound may be empty (unbounded): `1:0.1:`, `19::2`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = |reason: &str| SysidError::Option {
            option: "zeta-bound".into(),
            reason: format!("`{s}`: {reason} (expected I:LO:HI, e.g. 1:0.1: or 19::2)"),
        };
        let parts: Vec<&str> = s.split(':').collect();
        let [i, lo, hi] = parts.as_slice() else {
            return Err(bad("three fields separated by `:`"));
        };
        let index: usize = i.parse().map_err(|_| bad("I must be 1..19"))?;
        let num = |v: &str, inf: f64| -> Result<f64, SysidError> {
            if v.is_empty() {
                Ok(inf)
            } else {
                v.parse().map_err(|_| bad("bounds must be numbers"))
            }
        };
        let b = ZetaBound {
            index,
            lo: num(lo, f64::NEG_INFINITY)?,
            hi: num(hi, f64::INFINITY)?,
        };
        if !(1..=19).contains(&index) {
            return Err(bad("I must be 1..19"));
        }
        if b.lo.is_nan() || b.hi.is_nan() || b.lo > b.hi {
            return Err(bad("LO must not exceed HI"));
        }
        Ok(b)
    }
}

/// Euler–Lagrange fit options.
#[derive(Debug, Clone, PartialEq)]
pub struct ElOptions {
    /// Geometric parameter `a` \[m\] (given, not fitted).
    pub a: f64,
    /// Geometric parameter `b` \[m\] (given, not fitted).
    pub b: f64,
    /// Filter `λ` \[1/s\].
    pub lambda: f64,
    /// Bounds; when any is given the fit is a QP solved by Clarabel.
    pub bounds: Vec<ZetaBound>,
}

impl ElOptions {
    /// Checks the options' domains (before any data is read, if the caller wishes).
    pub fn validate(&self) -> Result<(), SysidError> {
        crate::filter::check_lambda(self.lambda)?;
        if !(self.a.is_finite() && self.b.is_finite()) {
            return Err(SysidError::Option {
                option: "a/b".into(),
                reason: "must be finite".into(),
            });
        }
        Ok(())
    }
}

impl Default for ElOptions {
    fn default() -> Self {
        Self {
            a: 0.0,
            b: 0.0,
            lambda: 1.0,
            bounds: Vec::new(),
        }
    }
}

/// What the data says about one parameter.
#[derive(Debug, Clone, PartialEq)]
pub enum Identifiability {
    /// Estimated.
    Identified,
    /// Its regressor is zero in this data; `reason` says why.
    NotIdentifiable {
        /// E.g. "multiplied by a = 0".
        reason: String,
    },
    /// Only a combination with these parameters (numbers 1..19) is identifiable.
    Combination {
        /// The other parameters in the combination.
        with: Vec<usize>,
    },
}

/// One fitted parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct ElParam {
    /// Number 1..=19.
    pub index: usize,
    /// The regressor it multiplies, as text.
    pub regressor: &'static str,
    /// The estimate (0 or the bound nearest 0 when not identifiable).
    pub value: f64,
    /// Nominal standard error, for identified parameters.
    pub std_err: Option<f64>,
    /// Identifiability.
    pub status: Identifiability,
    /// True when the estimate sits on a bound.
    pub at_bound: bool,
}

/// An Euler–Lagrange fit.
#[derive(Debug, Clone, PartialEq)]
pub struct ElFit {
    /// `ζ₁..ζ₁₉`.
    pub zeta: [f64; 19],
    /// `a` used.
    pub a: f64,
    /// `b` used.
    pub b: f64,
    /// Per-parameter report, in order 1..19.
    pub params: Vec<ElParam>,
    /// RMS equation error `F u − F Θ ζ` per channel.
    pub residual_rms: [f64; 4],
    /// Samples per channel used.
    pub samples: usize,
    /// Whether Clarabel solved a bounded problem.
    pub bounded: bool,
}

impl ElFit {
    /// The fit as model dynamics; `None` when `H(ζ, a, b)` is singular.
    pub fn dynamics(&self) -> Option<EulerLagrangeDynamics> {
        EulerLagrangeDynamics::new(self.zeta, self.a, self.b)
    }
}

/// Channel of each parameter (0-based index → 0..4) and its regressor's name.
const LAYOUT: [(usize, &str); 19] = [
    (0, "μ̇_l"),
    (0, "ω̇"),
    (1, "μ̇_m"),
    (1, "ω̇"),
    (2, "μ̇_n"),
    (3, "b μ̇_l"),
    (3, "a μ̇_m"),
    (3, "(a²+b²) ω̇"),
    (3, "ω̇"),
    (0, "μ_l"),
    (0, "ω μ_m"),
    (0, "a ω²"),
    (1, "ω μ_l"),
    (1, "μ_m"),
    (1, "b ω²"),
    (2, "μ_n"),
    (3, "a ω μ_l"),
    (3, "b ω μ_m"),
    (3, "ω"),
];

/// The geometric factor multiplying parameter `j` (0-based), with its name.
fn factor(j: usize, a: f64, b: f64) -> Option<(&'static str, f64)> {
    match j + 1 {
        6 | 15 | 18 => Some(("b", b)),
        7 | 12 | 17 => Some(("a", a)),
        8 => Some(("a² + b²", a * a + b * b)),
        _ => None,
    }
}

/// The filtered regressor columns (19, each over the samples) and the filtered commands.
fn regressors(data: &Dataset, o: &ElOptions) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let (dt, lam) = (data.dt(), o.lambda);
    let f = Filtered::new(data, lam);
    let n = data.len();
    let prod = |g: &dyn Fn(&nalgebra::Vector4<f64>) -> f64| {
        let x: Vec<f64> = data.mu.iter().map(g).collect();
        lowpass_foh(&x, lam, dt)
    };
    let wm = prod(&|v| v[3] * v[1]);
    let wl = prod(&|v| v[3] * v[0]);
    let w2 = prod(&|v| v[3] * v[3]);
    let (a, b) = (o.a, o.b);
    let col = |g: &dyn Fn(usize) -> f64| (0..n).map(g).collect::<Vec<f64>>();
    let d = |i: usize| col(&|k| f.mu_dot[k][i]);
    let s = |i: usize| col(&|k| f.mu[k][i]);
    let scale = |v: &[f64], c: f64| v.iter().map(|x| x * c).collect::<Vec<f64>>();
    let cols = vec![
        d(0),
        d(3),
        d(1),
        d(3),
        d(2),
        scale(&d(0), b),
        scale(&d(1), a),
        scale(&d(3), a * a + b * b),
        d(3),
        s(0),
        wm.clone(),
        scale(&w2, a),
        wl.clone(),
        s(1),
        scale(&w2, b),
        s(2),
        scale(&wl, a),
        scale(&wm, b),
        s(3),
    ];
    let us = (0..4).map(|i| col(&|k| f.u[k][i])).collect();
    (cols, us)
}

/// Identifies `ζ` from `data` with `a`, `b` given.
pub fn identify_el(data: &Dataset, o: &ElOptions) -> Result<ElFit, SysidError> {
    o.validate()?;
    let n = data.len();
    let skip = ((settle_time_s(o.lambda) / data.dt()).ceil() as usize).min(n);
    if n - skip < 20 {
        return Err(SysidError::Data {
            origin: data.origin.clone(),
            reason: format!(
                "too short: the λ = {} filter needs {:.1} s to settle plus 2 s to fit",
                o.lambda,
                settle_time_s(o.lambda)
            ),
        });
    }
    let (cols, us) = regressors(data, o);
    let m = n - skip;
    let mut zeta = [0.0; 19];
    let mut params: Vec<Option<ElParam>> = vec![None; 19];
    let mut residual_rms = [0.0; 4];
    for ch in 0..4 {
        let idx: Vec<usize> = (0..19).filter(|&j| LAYOUT[j].0 == ch).collect();
        let y = DVector::from_iterator(m, us[ch][skip..].iter().copied());
        let norms: Vec<f64> = idx
            .iter()
            .map(|&j| cols[j][skip..].iter().map(|v| v * v).sum::<f64>().sqrt())
            .collect();
        let cmax = norms.iter().copied().fold(0.0, f64::max);
        let live: Vec<usize> = (0..idx.len())
            .filter(|&i| norms[i] > 1e-12 * cmax.max(1e-300))
            .collect();
        for (i, &j) in idx.iter().enumerate() {
            if !live.contains(&i) {
                let reason = match factor(j, o.a, o.b) {
                    Some((name, 0.0)) => format!("multiplied by {name} = 0"),
                    _ => format!(
                        "its regressor {} is zero in this data (not excited)",
                        LAYOUT[j].1
                    ),
                };
                let (lo, hi) = bounds_of(&o.bounds, j);
                zeta[j] = 0.0f64.clamp(lo, hi);
                params[j] = Some(ElParam {
                    index: j + 1,
                    regressor: LAYOUT[j].1,
                    value: zeta[j],
                    std_err: None,
                    status: Identifiability::NotIdentifiable { reason },
                    at_bound: zeta[j] != 0.0,
                });
            }
        }
        if live.is_empty() {
            residual_rms[ch] = (y.norm_squared() / m as f64).sqrt();
            continue;
        }
        // Unit-scaled columns.
        let theta = DMatrix::from_fn(m, live.len(), |r, c| {
            cols[idx[live[c]]][skip + r] / norms[live[c]]
        });
        let svd = theta.clone().svd(true, true);
        let (Some(u), Some(vt)) = (svd.u, svd.v_t) else {
            unreachable!("the SVD was asked for both singular-vector sets")
        };
        let s = &svd.singular_values;
        let smax = s.iter().copied().fold(0.0, f64::max);
        let keep: Vec<usize> = (0..s.len()).filter(|&i| s[i] > 1e-7 * smax).collect();
        // Null directions: which parameters share them.
        let mut combo: Vec<Vec<usize>> = vec![Vec::new(); live.len()];
        for i in (0..s.len()).filter(|i| !keep.contains(i)) {
            let members: Vec<usize> = (0..live.len())
                .filter(|&c| vt[(i, c)].abs() > 0.05)
                .collect();
            for &c in &members {
                combo[c].extend(
                    members
                        .iter()
                        .filter(|&&o| o != c)
                        .map(|&o| idx[live[o]] + 1),
                );
            }
        }
        let mut x = DVector::zeros(live.len());
        for &i in &keep {
            let coef = u.column(i).dot(&y) / s[i];
            x += vt.row(i).transpose() * coef;
        }
        let bounded_here: Vec<(usize, f64, f64)> = live
            .iter()
            .enumerate()
            .filter_map(|(c, &i)| {
                let (lo, hi) = bounds_of(&o.bounds, idx[i]);
                (lo.is_finite() || hi.is_finite()).then_some((c, lo * norms[i], hi * norms[i]))
            })
            .collect();
        if !bounded_here.is_empty() {
            x = bounded_ls(&theta, &y, &bounded_here, smax)?;
        }
        let resid = &y - &theta * &x;
        residual_rms[ch] = (resid.norm_squared() / m as f64).sqrt();
        let dof = (m as f64 - keep.len() as f64).max(1.0);
        let sigma2 = resid.norm_squared() / dof;
        for (c, &i) in live.iter().enumerate() {
            let j = idx[i];
            zeta[j] = x[c] / norms[i];
            let var: f64 = keep.iter().map(|&k| (vt[(k, c)] / s[k]).powi(2)).sum();
            let (lo, hi) = bounds_of(&o.bounds, j);
            let near = |b: f64| b.is_finite() && (zeta[j] - b).abs() <= 1e-6 * (1.0 + b.abs());
            let at_bound = near(lo) || near(hi);
            let status = if combo[c].is_empty() {
                Identifiability::Identified
            } else {
                let mut with = combo[c].clone();
                with.sort_unstable();
                with.dedup();
                Identifiability::Combination { with }
            };
            params[j] = Some(ElParam {
                index: j + 1,
                regressor: LAYOUT[j].1,
                value: zeta[j],
                std_err: matches!(status, Identifiability::Identified)
                    .then(|| (sigma2 * var).sqrt() / norms[i]),
                status,
                at_bound,
            });
        }
    }
    Ok(ElFit {
        zeta,
        a: o.a,
        b: o.b,
        params: params.into_iter().flatten().collect(),
        residual_rms,
        samples: m,
        bounded: !o.bounds.is_empty(),
    })
}

fn bounds_of(bounds: &[ZetaBound], j: usize) -> (f64, f64) {
    bounds
        .iter()
        .filter(|b| b.index == j + 1)
        .fold((f64::NEG_INFINITY, f64::INFINITY), |(lo, hi), b| {
            (lo.max(b.lo), hi.min(b.hi))
        })
}

/// `min ½‖Θ x − y‖²` s.t. `lo ≤ x_c ≤ hi` for the listed columns, by Clarabel. A tiny ridge
/// `10⁻¹⁰ σ_max²` keeps `P` definite along unidentifiable combinations.
fn bounded_ls(
    theta: &DMatrix<f64>,
    y: &DVector<f64>,
    bounds: &[(usize, f64, f64)],
    smax: f64,
) -> Result<DVector<f64>, SysidError> {
    let p = theta.ncols();
    let mut gram = theta.transpose() * theta;
    for i in 0..p {
        gram[(i, i)] += 1e-10 * smax * smax;
    }
    let q: Vec<f64> = (-(theta.transpose() * y)).iter().copied().collect();
    // Upper triangle of P in CSC.
    let (mut colptr, mut rowval, mut nzval) = (vec![0usize], Vec::new(), Vec::new());
    for c in 0..p {
        for r in 0..=c {
            rowval.push(r);
            nzval.push(gram[(r, c)]);
        }
        colptr.push(rowval.len());
    }
    let pm = CscMatrix::new(p, p, colptr, rowval, nzval);
    // Rows: x_c ≤ hi (finite), −x_c ≤ −lo (finite).
    let mut rows: Vec<(usize, f64, f64)> = Vec::new(); // (column, sign, rhs)
    for &(c, lo, hi) in bounds {
        if hi.is_finite() {
            rows.push((c, 1.0, hi));
        }
        if lo.is_finite() {
            rows.push((c, -1.0, -lo));
        }
    }
    let nrow = rows.len();
    let (mut acol, mut arow, mut aval) = (vec![0usize], Vec::new(), Vec::new());
    for c in 0..p {
        for (r, &(rc, sign, _)) in rows.iter().enumerate() {
            if rc == c {
                arow.push(r);
                aval.push(sign);
            }
        }
        acol.push(arow.len());
    }
    let am = CscMatrix::new(nrow, p, acol, arow, aval);
    let b: Vec<f64> = rows.iter().map(|r| r.2).collect();
    let cones = [SupportedConeT::NonnegativeConeT(nrow)];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .build()
        .map_err(|e| SysidError::Solver(e.to_string()))?;
    let mut solver = DefaultSolver::new(&pm, &q, &am, &b, &cones, settings)
        .map_err(|e| SysidError::Solver(e.to_string()))?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {
            Ok(DVector::from_vec(solver.solution.x.clone()))
        }
        other => Err(SysidError::Solver(format!(
            "the bounded least-squares problem ended {other:?}"
        ))),
    }
}
