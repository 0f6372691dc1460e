//! Identification data: uniformly sampled velocities `μ_k` and the commands `u_k` held over
//! `[t_k, t_{k+1})` (zero-order hold), and the documented CSV form.

use crate::SysidError;
use nalgebra::Vector4;

/// One experiment: `μ_k` measured at `t_k`, `u_k` applied from `t_k` to `t_{k+1}`.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    /// Where it came from (named in errors and reports).
    pub origin: String,
    /// Sample times \[s\], uniformly spaced.
    pub t: Vec<f64>,
    /// Measured `μ = [μ_l, μ_m, μ_n, ω]` at each sample.
    pub mu: Vec<Vector4<f64>>,
    /// Commands `u = μ_ref` applied from each sample to the next.
    pub u: Vec<Vector4<f64>>,
}

/// The CSV header names `Dataset::from_csv` accepts (first name of each group is canonical).
pub const CSV_COLUMNS: [&[&str]; 9] = [
    &["t_s", "t", "time"],
    &["mu_l"],
    &["mu_m"],
    &["mu_n"],
    &["omega"],
    &["mu_l_ref", "u_l"],
    &["mu_m_ref", "u_m"],
    &["mu_n_ref", "u_n"],
    &["omega_ref", "u_omega"],
];

impl Dataset {
    /// A dataset from samples; checks lengths, finiteness and uniform sampling.
    pub fn new(
        origin: impl Into<String>,
        t: Vec<f64>,
        mu: Vec<Vector4<f64>>,
        u: Vec<Vector4<f64>>,
    ) -> Result<Self, SysidError> {
        let d = Self {
            origin: origin.into(),
            t,
            mu,
            u,
        };
        d.validate()?;
        Ok(d)
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// True without samples.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// The sample interval \[s\].
    pub fn dt(&self) -> f64 {
        (self.t[self.t.len() - 1] - self.t[0]) / (self.t.len() - 1) as f64
    }

    fn bad(&self, reason: String) -> SysidError {
        SysidError::Data {
            origin: self.origin.clone(),
            reason,
        }
    }

    fn validate(&self) -> Result<(), SysidError> {
        let n = self.t.len();
        if self.mu.len() != n || self.u.len() != n {
            return Err(self.bad(format!(
                "{} times, {} velocity samples, {} commands: they must be equal",
                n,
                self.mu.len(),
                self.u.len()
            )));
        }
        if n < 20 {
            return Err(self.bad(format!("{n} samples: at least 20 are needed")));
        }
        for k in 0..n {
            if !self.t[k].is_finite()
                || self.mu[k].iter().any(|v| !v.is_finite())
                || self.u[k].iter().any(|v| !v.is_finite())
            {
                return Err(self.bad(format!("sample {k} (t = {}) is not finite", self.t[k])));
            }
        }
        let dt = self.dt();
        if dt <= 0.0 {
            return Err(self.bad("time does not increase".into()));
        }
        for k in 1..n {
            let step = self.t[k] - self.t[k - 1];
            if (step - dt).abs() > 1e-3 * dt + 1e-9 {
                return Err(self.bad(format!(
                    "sampling is not uniform: t[{}] − t[{}] = {step} s against a mean of {dt} s \
                     (resample the data to a fixed rate)",
                    k,
                    k - 1
                )));
            }
        }
        Ok(())
    }

    /// The samples with `from_s ≤ t − t_0 < to_s`.
    pub fn window(&self, from_s: f64, to_s: f64) -> Result<Self, SysidError> {
        let t0 = self.t[0];
        let keep: Vec<usize> = (0..self.len())
            .filter(|&k| {
                let r = self.t[k] - t0;
                r >= from_s - 1e-9 && r < to_s - 1e-9
            })
            .collect();
        Self::new(
            format!("{} [{from_s} s, {to_s} s)", self.origin),
            keep.iter().map(|&k| self.t[k]).collect(),
            keep.iter().map(|&k| self.mu[k]).collect(),
            keep.iter().map(|&k| self.u[k]).collect(),
        )
    }

    /// Parses the documented CSV: a header row naming the columns (any order, extra columns
    /// ignored, `#` lines are comments) — time `t_s`, velocities `mu_l, mu_m, mu_n, omega`,
    /// commands `mu_l_ref, mu_m_ref, mu_n_ref, omega_ref` (or `u_l, u_m, u_n, u_omega`).
    pub fn from_csv(text: &str, origin: &str) -> Result<Self, SysidError> {
        let bad = |line: usize, reason: String| SysidError::Data {
            origin: format!("{origin}:{line}"),
            reason,
        };
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
        let (hline, header) = lines
            .next()
            .ok_or_else(|| bad(1, "empty file: a header row is expected".into()))?;
        let names: Vec<&str> = header.split(',').map(str::trim).collect();
        let mut index = [0usize; 9];
        for (g, aliases) in CSV_COLUMNS.iter().enumerate() {
            index[g] = names
                .iter()
                .position(|n| aliases.contains(n))
                .ok_or_else(|| {
                    bad(
                        hline,
                        format!(
                            "missing column `{}` in the header (needs t_s, mu_l, mu_m, mu_n, \
                             omega, mu_l_ref, mu_m_ref, mu_n_ref, omega_ref)",
                            aliases[0]
                        ),
                    )
                })?;
        }
        let (mut t, mut mu, mut u) = (Vec::new(), Vec::new(), Vec::new());
        for (ln, line) in lines {
            let cells: Vec<&str> = line.split(',').map(str::trim).collect();
            let mut v = [0.0; 9];
            for g in 0..9 {
                let cell = cells.get(index[g]).ok_or_else(|| {
                    bad(
                        ln,
                        format!(
                            "{} cells, column `{}` missing",
                            cells.len(),
                            CSV_COLUMNS[g][0]
                        ),
                    )
                })?;
                v[g] = cell.parse().map_err(|_| {
                    bad(
                        ln,
                        format!("column `{}`: `{cell}` is not a number", CSV_COLUMNS[g][0]),
                    )
                })?;
            }
            t.push(v[0]);
            mu.push(Vector4::new(v[1], v[2], v[3], v[4]));
            u.push(Vector4::new(v[5], v[6], v[7], v[8]));
        }
        Self::new(origin, t, mu, u)
    }

    /// The CSV form `from_csv` reads.
    pub fn to_csv(&self) -> String {
        let mut out =
            String::from("t_s,mu_l,mu_m,mu_n,omega,mu_l_ref,mu_m_ref,mu_n_ref,omega_ref\n");
        for k in 0..self.len() {
            out.push_str(&format!("{}", self.t[k]));
            for v in self.mu[k].iter().chain(self.u[k].iter()) {
                out.push_str(&format!(",{v}"));
            }
            out.push('\n');
        }
        out
    }
}
