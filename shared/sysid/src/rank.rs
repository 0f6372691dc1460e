//! Truncation of the SVD of the stacked data `Ω` (paper eq. 34, `r̄`).
//!
//! * `Fixed(r)`: keep `r` singular values;
//! * `Energy(f)`: the smallest `r` with `Σ_{i≤r} σᵢ² ≥ f Σ σᵢ²`;
//! * `Auto`: the optimal hard threshold of Gavish & Donoho (IEEE Trans. Inf. Theory 60(8),
//!   2014) for an `n × m` matrix (`β = n/m ≤ 1`) with white noise of known level `σ`:
//!   `τ = λ*(β) √m σ`, `λ*(β) = √(2(β+1) + 8β / (β + 1 + √(β² + 14β + 1)))`. The noise level
//!   is estimated from the data by the caller (see `dmdc`); singular values below `τ` are noise.
//! * `Full`: every singular value above the numerical floor `max(n, m) ε σ₁`.
//!
//! Whatever the rule, singular values at the numerical floor are dropped (a pseudo-inverse never
//! divides by them).

use crate::SysidError;
use std::fmt;
use std::str::FromStr;

/// How many singular values of `Ω` to keep.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum RankSelection {
    /// All above the numerical floor.
    Full,
    /// Exactly `r` (fewer if the data has fewer above the floor).
    Fixed(usize),
    /// The fraction of `Σ σᵢ²` to retain, in (0, 1].
    Energy(f64),
    /// The Gavish–Donoho optimal hard threshold.
    #[default]
    Auto,
}

impl FromStr for RankSelection {
    type Err = SysidError;

    /// `full`, `auto`, an integer `r`, or `energy:F` with `0 < F ≤ 1`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = |reason: &str| SysidError::Option {
            option: "rank".into(),
            reason: format!("`{s}`: {reason}"),
        };
        match s {
            "full" => Ok(Self::Full),
            "auto" => Ok(Self::Auto),
            _ => {
                if let Some(f) = s.strip_prefix("energy:") {
                    let f: f64 = f.parse().map_err(|_| bad("energy:F needs a number F"))?;
                    if !(f > 0.0 && f <= 1.0) {
                        return Err(bad("the energy fraction must be in (0, 1]"));
                    }
                    Ok(Self::Energy(f))
                } else {
                    let r: usize = s
                        .parse()
                        .map_err(|_| bad("expected an integer r, energy:F, auto or full"))?;
                    if r == 0 {
                        return Err(bad("the rank must be at least 1"));
                    }
                    Ok(Self::Fixed(r))
                }
            }
        }
    }
}

impl fmt::Display for RankSelection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Full => write!(f, "full"),
            Self::Fixed(r) => write!(f, "{r}"),
            Self::Energy(e) => write!(f, "energy:{e}"),
            Self::Auto => write!(f, "auto"),
        }
    }
}

/// `λ*(β)`, the Gavish–Donoho threshold coefficient for known noise.
pub fn gavish_donoho_lambda(beta: f64) -> f64 {
    let b = beta.clamp(0.0, 1.0);
    (2.0 * (b + 1.0) + 8.0 * b / (b + 1.0 + (b * b + 14.0 * b + 1.0).sqrt())).sqrt()
}

/// The Gavish–Donoho threshold `τ = λ*(β) √m σ` for an `n × m` matrix.
pub fn gavish_donoho_threshold(n: usize, m: usize, sigma: f64) -> f64 {
    let (small, large) = (n.min(m) as f64, n.max(m) as f64);
    gavish_donoho_lambda(small / large) * large.sqrt() * sigma
}

/// The rank kept from singular values `sv` (descending) of an `n × m` matrix; `sigma` is the
/// noise level used by [`RankSelection::Auto`].
pub fn select_rank(sv: &[f64], n: usize, m: usize, rule: RankSelection, sigma: f64) -> usize {
    let Some(&s1) = sv.first() else { return 0 };
    let floor = n.max(m) as f64 * f64::EPSILON * s1;
    let numerical = sv.iter().take_while(|&&s| s > floor).count();
    let r = match rule {
        RankSelection::Full => numerical,
        RankSelection::Fixed(r) => r,
        RankSelection::Energy(f) => {
            let total: f64 = sv.iter().map(|s| s * s).sum();
            let mut acc = 0.0;
            let mut r = sv.len();
            for (i, s) in sv.iter().enumerate() {
                acc += s * s;
                if acc >= f * total * (1.0 - 1e-12) {
                    r = i + 1;
                    break;
                }
            }
            r
        }
        RankSelection::Auto => {
            let tau = gavish_donoho_threshold(n, m, sigma);
            sv.iter().take_while(|&&s| s > tau).count()
        }
    };
    r.min(numerical)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_every_form_and_refuses_nonsense() -> Result<(), SysidError> {
        assert_eq!("auto".parse::<RankSelection>()?, RankSelection::Auto);
        assert_eq!("full".parse::<RankSelection>()?, RankSelection::Full);
        assert_eq!("5".parse::<RankSelection>()?, RankSelection::Fixed(5));
        assert_eq!(
            "energy:0.999".parse::<RankSelection>()?,
            RankSelection::Energy(0.999)
        );
        for bad in ["0", "energy:1.5", "energy:x", "seven", "-1"] {
            let e = bad.parse::<RankSelection>().err().map(|e| e.to_string());
            assert!(
                e.as_deref().is_some_and(|m| m.contains("rank")),
                "{bad}: {e:?}"
            );
        }
        Ok(())
    }

    #[test]
    fn each_rule_keeps_what_it_promises() {
        let sv = [10.0, 5.0, 1.0, 0.1, 0.01, 1e-17];
        assert_eq!(select_rank(&sv, 6, 1000, RankSelection::Full, 0.0), 5);
        assert_eq!(select_rank(&sv, 6, 1000, RankSelection::Fixed(2), 0.0), 2);
        assert_eq!(select_rank(&sv, 6, 1000, RankSelection::Fixed(6), 0.0), 5);
        // energies 100, 25, 1, 0.01: 125/126.01 = 0.99198, 126/126.01 = 0.99992, then 0.999999
        assert_eq!(
            select_rank(&sv, 6, 1000, RankSelection::Energy(0.99), 0.0),
            2
        );
        assert_eq!(
            select_rank(&sv, 6, 1000, RankSelection::Energy(0.99995), 0.0),
            4
        );
        // λ*(0.006) ≈ 1.4288; τ = 1.4288 · √1000 · 0.01 ≈ 0.452: keeps 10, 5, 1.
        assert!((gavish_donoho_lambda(0.0) - 2f64.sqrt()).abs() < 1e-12);
        assert!((gavish_donoho_lambda(1.0) - 4.0 / 3f64.sqrt()).abs() < 1e-12);
        assert_eq!(select_rank(&sv, 6, 1000, RankSelection::Auto, 0.01), 3);
        assert_eq!(select_rank(&sv, 6, 1000, RankSelection::Auto, 1e-5), 5);
    }
}
