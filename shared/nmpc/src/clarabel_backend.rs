//! The Clarabel backend: the stage QP as one sparse conic problem, built once, updated in place.
//!
//! Variables `z = [x₀, u₀, x₁, u₁, …, x_N, s]`; rows `A z + σ = b` with `σ` in the zero cone for
//! the initial-state and dynamics rows and in the non-negative cone for the input bounds, the
//! rate limits, the soft rows and the slack signs. Clarabel's dual `y` satisfies
//! `P z + q + Aᵀ y = 0`, so the dynamics multipliers are read off directly.

use crate::csc::{Pattern, PatternBuilder, Slot};
use crate::ocp_qp::{OcpQp, OcpQpDims, OcpQpSolution, QpBackend, QpError, QpStats};
use crate::settings::QpSettings;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use hexa_model::{NU, NX};

/// Column and row offsets of the sparse form.
#[derive(Debug, Clone)]
struct Layout {
    n: usize,
    m: usize,
    n_cols: usize,
    n_eq: usize,
    n_rows: usize,
}

impl Layout {
    fn new(d: &OcpQpDims) -> Self {
        let (n, m) = (d.horizon, d.soft_per_stage);
        let n_z = n * (NX + NU) + NX;
        let n_eq = NX * (n + 1);
        Self {
            n,
            m,
            n_cols: n_z + n * m,
            n_eq,
            n_rows: n_eq + 4 * NU * n + 2 * n * m,
        }
    }
    fn x(&self, k: usize) -> usize {
        k * (NX + NU)
    }
    fn u(&self, k: usize) -> usize {
        k * (NX + NU) + NX
    }
    /// Slack of stage `k ∈ 1..=N`, slot `j`.
    fn s(&self, k: usize, j: usize) -> usize {
        self.n * (NX + NU) + NX + (k - 1) * self.m + j
    }
    fn dyn_row(&self, k: usize) -> usize {
        NX + NX * k
    }
    fn u_hi_row(&self, k: usize) -> usize {
        self.n_eq + NU * k
    }
    fn u_lo_row(&self, k: usize) -> usize {
        self.n_eq + NU * (self.n + k)
    }
    fn rate_hi_row(&self, k: usize) -> usize {
        self.n_eq + NU * (2 * self.n + k)
    }
    fn rate_lo_row(&self, k: usize) -> usize {
        self.n_eq + NU * (3 * self.n + k)
    }
    fn soft_row(&self, k: usize, j: usize) -> usize {
        self.n_eq + 4 * NU * self.n + (k - 1) * self.m + j
    }
    fn slack_sign_row(&self, k: usize, j: usize) -> usize {
        self.soft_row(k, j) + self.n * self.m
    }
}

/// Where each changing value lives.
struct Slots {
    /// `(row, col, slot)` of the pattern's entries of `Aₖ`.
    a: Vec<Vec<(usize, usize, Slot)>>,
    /// Likewise for `Bₖ`.
    b: Vec<Vec<(usize, usize, Slot)>>,
    g: Vec<Vec<Vec<Slot>>>,
    p_x: Vec<[Slot; NX]>,
    p_u: Vec<[Slot; NU]>,
}

/// Clarabel behind [`QpBackend`].
pub struct ClarabelBackend {
    layout: Layout,
    soft_columns: Vec<usize>,
    pattern: hexa_model::JacobianPattern,
    a: Pattern,
    p: Pattern,
    slots: Slots,
    q: Vec<f64>,
    b: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
    settings: QpSettings,
    solver: Option<DefaultSolver<f64>>,
}

impl ClarabelBackend {
    /// Builds the sparse pattern for `dims`; the solver itself is set up on the first solve.
    pub fn new(dims: &OcpQpDims, settings: &QpSettings) -> Self {
        let l = Layout::new(dims);
        let (n, m) = (l.n, l.m);
        let mut ab = PatternBuilder::new(l.n_rows, l.n_cols);
        let mut ones: Vec<(Slot, f64)> = Vec::new();
        for i in 0..NX {
            ones.push((ab.entry(i, l.x(0) + i), 1.0));
        }
        let mut a_slots = Vec::with_capacity(n);
        let mut b_slots = Vec::with_capacity(n);
        for k in 0..n {
            let r = l.dyn_row(k);
            let pat = &dims.jacobian_pattern;
            let mut ak = Vec::new();
            let mut bk = Vec::new();
            for i in 0..NX {
                for j in 0..NX {
                    if pat.a[i][j] {
                        ak.push((i, j, ab.entry(r + i, l.x(k) + j)));
                    }
                }
                for j in 0..NU {
                    if pat.b[i][j] {
                        bk.push((i, j, ab.entry(r + i, l.u(k) + j)));
                    }
                }
            }
            a_slots.push(ak);
            b_slots.push(bk);
            for i in 0..NX {
                ones.push((ab.entry(r + i, l.x(k + 1) + i), 1.0));
            }
        }
        for k in 0..n {
            for i in 0..NU {
                ones.push((ab.entry(l.u_hi_row(k) + i, l.u(k) + i), 1.0));
                ones.push((ab.entry(l.u_lo_row(k) + i, l.u(k) + i), -1.0));
                ones.push((ab.entry(l.rate_hi_row(k) + i, l.u(k) + i), 1.0));
                ones.push((ab.entry(l.rate_lo_row(k) + i, l.u(k) + i), -1.0));
                if k > 0 {
                    ones.push((ab.entry(l.rate_hi_row(k) + i, l.u(k - 1) + i), -1.0));
                    ones.push((ab.entry(l.rate_lo_row(k) + i, l.u(k - 1) + i), 1.0));
                }
            }
        }
        let mut g_slots = Vec::with_capacity(n);
        for k in 1..=n {
            let mut stage = Vec::with_capacity(m);
            for j in 0..m {
                let row = l.soft_row(k, j);
                stage.push(
                    dims.soft_columns
                        .iter()
                        .map(|&c| ab.entry(row, l.x(k) + c))
                        .collect(),
                );
                ones.push((ab.entry(row, l.s(k, j)), -1.0));
                ones.push((ab.entry(l.slack_sign_row(k, j), l.s(k, j)), -1.0));
            }
            g_slots.push(stage);
        }
        let mut a = ab.finish();
        for (slot, v) in ones {
            a.set(slot, v);
        }

        let mut pb = PatternBuilder::new(l.n_cols, l.n_cols);
        let p_x = (0..=n)
            .map(|k| std::array::from_fn(|i| pb.entry(l.x(k) + i, l.x(k) + i)))
            .collect();
        let p_u = (0..n)
            .map(|k| std::array::from_fn(|i| pb.entry(l.u(k) + i, l.u(k) + i)))
            .collect();
        let p = pb.finish();

        let cones = vec![
            SupportedConeT::ZeroConeT(l.n_eq),
            SupportedConeT::NonnegativeConeT(l.n_rows - l.n_eq),
        ];
        Self {
            q: vec![0.0; l.n_cols],
            b: vec![0.0; l.n_rows],
            layout: l,
            soft_columns: dims.soft_columns.clone(),
            pattern: dims.jacobian_pattern,
            a,
            p,
            slots: Slots {
                a: a_slots,
                b: b_slots,
                g: g_slots,
                p_x,
                p_u,
            },
            cones,
            settings: settings.clone(),
            solver: None,
        }
    }

    /// Variables and rows of the sparse form (for benchmarks and notes).
    pub fn size(&self) -> (usize, usize, usize) {
        (
            self.layout.n_cols,
            self.layout.n_eq,
            self.layout.n_rows - self.layout.n_eq,
        )
    }

    /// True when no entry outside the pattern is non-zero (else the sparse form would
    /// silently drop it).
    fn fits_pattern(&self, qp: &OcpQp) -> bool {
        let pat = &self.pattern;
        qp.a.iter()
            .all(|a| (0..NX).all(|i| (0..NX).all(|j| pat.a[i][j] || a[(i, j)] == 0.0)))
            && qp
                .b
                .iter()
                .all(|b| (0..NX).all(|i| (0..NU).all(|j| pat.b[i][j] || b[(i, j)] == 0.0)))
    }

    fn write(&mut self, qp: &OcpQp) {
        let l = &self.layout;
        let s = &self.slots;
        for k in 0..l.n {
            for &(i, j, slot) in &s.a[k] {
                self.a.set(slot, -qp.a[k][(i, j)]);
            }
            for &(i, j, slot) in &s.b[k] {
                self.a.set(slot, -qp.b[k][(i, j)]);
            }
        }
        for k in 1..=l.n {
            for j in 0..l.m {
                let row = &qp.soft[k - 1][j];
                for (c, slot) in s.g[k - 1][j].iter().enumerate() {
                    self.a.set(*slot, -row.g[c]);
                }
            }
        }
        for k in 0..=l.n {
            for i in 0..NX {
                self.p.set(s.p_x[k][i], qp.q_diag[k][i]);
                self.q[l.x(k) + i] = qp.q[k][i];
            }
        }
        for k in 0..l.n {
            for i in 0..NU {
                self.p.set(s.p_u[k][i], qp.r_diag[k][i]);
                self.q[l.u(k) + i] = qp.r[k][i];
            }
        }
        for k in 1..=l.n {
            for j in 0..l.m {
                self.q[l.s(k, j)] = qp.slack_penalty;
            }
        }
        for i in 0..NX {
            self.b[i] = qp.x0[i];
        }
        for k in 0..l.n {
            for i in 0..NX {
                self.b[l.dyn_row(k) + i] = qp.c[k][i];
            }
            for i in 0..NU {
                self.b[l.u_hi_row(k) + i] = qp.u_hi[i];
                self.b[l.u_lo_row(k) + i] = -qp.u_lo[i];
                let prev = if k == 0 { qp.u_prev[i] } else { 0.0 };
                self.b[l.rate_hi_row(k) + i] = qp.du_max[i] + prev;
                self.b[l.rate_lo_row(k) + i] = qp.du_max[i] - prev;
            }
        }
        for k in 1..=l.n {
            for j in 0..l.m {
                self.b[l.soft_row(k, j)] = -qp.soft[k - 1][j].h;
                self.b[l.slack_sign_row(k, j)] = 0.0;
            }
        }
    }

    fn build_solver(&self) -> Result<DefaultSolver<f64>, QpError> {
        let tol = self.settings.tolerance();
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .input_sparse_dropzeros(false)
            .equilibrate_enable(true)
            .max_iter(self.settings.max_iterations)
            .tol_gap_abs(tol * 1e-3)
            .tol_gap_rel(tol)
            .tol_feas(tol)
            .tol_ktratio(tol.sqrt().min(1e-4))
            .iterative_refinement_enable(self.settings.iterative_refinement)
            .build()
            .map_err(|e| QpError::Setup(e.to_string()))?;
        let p: &CscMatrix<f64> = &self.p.matrix;
        DefaultSolver::new(p, &self.q, &self.a.matrix, &self.b, &self.cones, settings)
            .map_err(|e| QpError::Setup(e.to_string()))
    }
}

impl QpBackend for ClarabelBackend {
    fn name(&self) -> &'static str {
        "clarabel"
    }

    fn solve(&mut self, qp: &OcpQp, out: &mut OcpQpSolution) -> Result<QpStats, QpError> {
        if !qp.is_finite() {
            return Err(QpError::NonFiniteData);
        }
        if qp.dims.soft_columns != self.soft_columns || !self.fits_pattern(qp) {
            return Err(QpError::Setup(
                "QP data does not fit the structure the backend was built for".into(),
            ));
        }
        self.write(qp);
        match self.solver.as_mut() {
            None => self.solver = Some(self.build_solver()?),
            Some(solver) => {
                let update = |e: clarabel::solver::DataUpdateError| QpError::Setup(e.to_string());
                solver.update_P(&self.p.matrix.nzval).map_err(update)?;
                solver.update_A(&self.a.matrix.nzval).map_err(update)?;
                solver.update_q(&self.q).map_err(update)?;
                solver.update_b(&self.b).map_err(update)?;
            }
        }
        let Some(solver) = self.solver.as_mut() else {
            return Err(QpError::Setup("solver missing".into()));
        };
        solver.solve();
        let sol = &solver.solution;
        let reduced_accuracy = match sol.status {
            SolverStatus::Solved => false,
            SolverStatus::AlmostSolved => true,
            SolverStatus::PrimalInfeasible
            | SolverStatus::AlmostPrimalInfeasible
            | SolverStatus::DualInfeasible
            | SolverStatus::AlmostDualInfeasible => {
                return Err(QpError::Infeasible(format!("{:?}", sol.status)));
            }
            SolverStatus::MaxIterations | SolverStatus::MaxTime => {
                return Err(QpError::Limit(format!("{:?}", sol.status)));
            }
            other => return Err(QpError::Numerical(format!("{other:?}"))),
        };
        let l = &self.layout;
        for k in 0..=l.n {
            for i in 0..NX {
                out.x[k][i] = sol.x[l.x(k) + i];
            }
        }
        for k in 0..l.n {
            for i in 0..NU {
                out.u[k][i] = sol.x[l.u(k) + i];
            }
            for i in 0..NX {
                out.dyn_multiplier[k][i] = sol.z[l.dyn_row(k) + i];
            }
        }
        for k in 1..=l.n {
            for j in 0..l.m {
                out.slack[k - 1][j] = sol.x[l.s(k, j)];
                out.soft_multiplier[k - 1][j] = sol.z[l.soft_row(k, j)];
            }
        }
        out.objective = sol.obj_val;
        Ok(QpStats {
            iterations: sol.iterations,
            reduced_accuracy,
        })
    }
}
