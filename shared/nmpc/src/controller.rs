//! The NMPC: one tick of SQP on the multiple-shooting OCP, warm-started from the previous plan.

use crate::clarabel_backend::ClarabelBackend;
use crate::estimator::StateEstimator;
use crate::obstacles::{ObstacleEstimate, select_nearest};
use crate::ocp_qp::{OcpQp, OcpQpDims, OcpQpSolution, QpBackend, SoftRow};
use crate::outcome::{CommandMode, Telemetry, TickOutcome};
use crate::plan::{Plan, project_inputs};
use crate::riccati::RiccatiBackend;
use crate::settings::{NmpcSettings, QpBackendKind, SettingsError};
use hexa_model::{
    Disturbance, Input, InputJacobian, NU, NX, Rk4, State, StateJacobian, VehicleModel,
};
use nalgebra::{Vector3, Vector4};
use std::time::Instant;

/// A reference pose `[x, y, z, ψ]`.
pub type Pose = Vector4<f64>;

/// What one tick needs.
#[derive(Debug, Clone, Copy)]
pub struct TickInput<'a> {
    /// Time of the state \[s\].
    pub time_s: f64,
    /// The measured (or estimated) state.
    pub state: State,
    /// The command applied since the last tick (the rate limit starts from it).
    pub last_command: Input,
    /// Reference poses at `time_s + k t_s`, k = 1..=N.
    pub reference: &'a [Pose],
    /// The obstacles as last measured.
    pub obstacles: &'a [ObstacleEstimate],
}

/// When the tick must end.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Deadline {
    /// Lockstep clock: only the SQP iteration limit ends a tick, so results never depend on
    /// the machine's speed.
    IterationsOnly,
    /// Real time: also stop when `max_solve_time_s` has passed since the tick began.
    WallClock,
}

/// What one tick produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickResult {
    /// The command to apply now (finite, within bounds).
    pub command: Input,
    /// Outcome and figures.
    pub telemetry: Telemetry,
}

/// A tick that could not even be attempted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TickError {
    /// The state holds NaN or infinity.
    #[error("state is not finite")]
    NonFiniteState,
    /// The last command holds NaN or infinity.
    #[error("last command is not finite")]
    NonFiniteCommand,
    /// The reference has the wrong length or is not finite.
    #[error("reference must hold {expected} finite poses, got {got}")]
    BadReference {
        /// `N`.
        expected: usize,
        /// What was given.
        got: usize,
    },
}

/// Why a controller could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BuildError {
    /// A setting is out of its domain.
    #[error(transparent)]
    Settings(#[from] SettingsError),
}

/// The paper's NMPC solved by SQP with soft obstacle constraints.
pub struct Nmpc {
    model: VehicleModel,
    settings: NmpcSettings,
    rk: Rk4,
    qp: OcpQp,
    sol: OcpQpSolution,
    backend: Box<dyn QpBackend>,
    estimator: StateEstimator,
    guess_x: Vec<State>,
    guess_u: Vec<Input>,
    guess_s: Vec<Vec<f64>>,
    trial_x: Vec<State>,
    trial_u: Vec<Input>,
    trial_s: Vec<Vec<f64>>,
    has_guess: bool,
    plan: Plan,
    plan_valid: bool,
    plan_age: usize,
    // Scratch, allocated once.
    prev_a: Vec<StateJacobian>,
    prev_b: Vec<InputJacobian>,
    prev_soft: Vec<Vec<SoftRow>>,
    required: Vec<f64>,
    path: Vec<Vector3<f64>>,
    times: Vec<f64>,
    select_scratch: Vec<(f64, usize)>,
    chosen: Vec<usize>,
    centres: Vec<Vec<Vector3<f64>>>,
    ref_pose: Vec<Pose>,
}

impl Nmpc {
    /// Builds the controller for `model` with `settings` and the backend they name.
    pub fn new(model: VehicleModel, settings: NmpcSettings) -> Result<Self, BuildError> {
        Self::with_backend(model, settings, |dims, qp| match qp.backend {
            QpBackendKind::Clarabel => Box::new(ClarabelBackend::new(dims, qp)),
            QpBackendKind::Riccati => Box::new(RiccatiBackend::new(dims, qp)),
        })
    }

    /// Builds the controller with a backend made by `make_backend` for the QP's dimensions
    /// (for comparing solvers on the same problems, or wrapping one to inject faults).
    pub fn with_backend(
        model: VehicleModel,
        settings: NmpcSettings,
        make_backend: impl FnOnce(&OcpQpDims, &crate::settings::QpSettings) -> Box<dyn QpBackend>,
    ) -> Result<Self, BuildError> {
        settings.validate()?;
        let n = settings.horizon;
        let m = settings.obstacle_slots;
        let Some(rk) = Rk4::new(settings.sample_time_s, settings.rk4_substeps) else {
            unreachable!("validated sample time and substeps")
        };
        let dims = OcpQpDims {
            horizon: n,
            soft_per_stage: m,
            soft_columns: vec![0, 1, 2],
            jacobian_pattern: model.discrete_jacobian_pattern(),
        };
        let backend = make_backend(&dims, &settings.qp);
        let qp = OcpQp::new(dims.clone());
        Ok(Self {
            sol: OcpQpSolution::new(&dims),
            prev_a: qp.a.clone(),
            prev_b: qp.b.clone(),
            prev_soft: qp.soft.clone(),
            qp,
            backend,
            estimator: StateEstimator::new(settings.estimator),
            guess_x: vec![State::zeros(); n + 1],
            guess_u: vec![Input::zeros(); n],
            guess_s: vec![vec![0.0; m]; n],
            trial_x: vec![State::zeros(); n + 1],
            trial_u: vec![Input::zeros(); n],
            trial_s: vec![vec![0.0; m]; n],
            has_guess: false,
            plan: Plan::zeros(n),
            plan_valid: false,
            plan_age: 0,
            required: vec![0.0; m],
            path: vec![Vector3::zeros(); n + 1],
            times: vec![0.0; n + 1],
            select_scratch: Vec::new(),
            chosen: Vec::with_capacity(m),
            centres: vec![vec![Vector3::zeros(); n + 1]; m],
            ref_pose: vec![Pose::zeros(); n + 1],
            model,
            settings,
            rk,
        })
    }

    /// The settings in force.
    pub fn settings(&self) -> &NmpcSettings {
        &self.settings
    }

    /// The prediction model.
    pub fn model(&self) -> &VehicleModel {
        &self.model
    }

    /// The QP backend's name.
    pub fn backend_name(&self) -> &'static str {
        self.backend.name()
    }

    /// The plan of the last tick that produced one.
    pub fn plan(&self) -> Option<&Plan> {
        self.plan_valid.then_some(&self.plan)
    }

    /// Forgets the warm start and the last plan (e.g. after a reset of the vehicle).
    pub fn reset(&mut self) {
        self.has_guess = false;
        self.plan_valid = false;
        self.plan_age = 0;
        self.estimator.reset();
    }

    /// Runs one tick.
    pub fn tick(
        &mut self,
        input: &TickInput<'_>,
        deadline: Deadline,
    ) -> Result<TickResult, TickError> {
        let started = Instant::now();
        let n = self.settings.horizon;
        if !input.state.iter().all(|v| v.is_finite()) {
            return Err(TickError::NonFiniteState);
        }
        if !input.last_command.iter().all(|v| v.is_finite()) {
            return Err(TickError::NonFiniteCommand);
        }
        if input.reference.len() != n || !input.reference.iter().flatten().all(|v| v.is_finite()) {
            return Err(TickError::BadReference {
                expected: n,
                got: input.reference.len(),
            });
        }
        let estimate = self.estimator.update(
            &self.model,
            &self.rk,
            input.time_s,
            &input.state,
            &input.last_command,
        );
        let filtered = TickInput {
            state: estimate,
            ..*input
        };
        let input = &filtered;
        self.prepare_guess(input);
        self.write_costs(input);
        let rejected = input.obstacles.iter().filter(|o| !o.is_valid()).count() as u32;
        self.choose_obstacles(input);
        self.initial_slacks();

        let mut telemetry = Telemetry {
            outcome: TickOutcome::SolverFailure,
            mode: CommandMode::Hover,
            solve_time_s: 0.0,
            sqp_iterations: 0,
            qp_iterations: 0,
            qp_failures: 0,
            cost: f64::NAN,
            max_slack: 0.0,
            constraint_violation: 0.0,
            min_predicted_clearance: f64::INFINITY,
            primal_residual: f64::NAN,
            min_step: 1.0,
            dual_residual: f64::NAN,
            obstacles_considered: self.chosen.len() as u32,
            obstacles_rejected: rejected,
        };

        // Linearise at the guess.
        let (x, u) = (
            std::mem::take(&mut self.guess_x),
            std::mem::take(&mut self.guess_u),
        );
        self.linearise(&x, &u);
        self.guess_x = x;
        self.guess_u = u;

        let mut have_iterate = false;
        let mut last_qp_time = 0.0;
        for iter in 0..self.settings.max_sqp_iterations {
            if iter > 0 && deadline == Deadline::WallClock {
                let elapsed = started.elapsed().as_secs_f64();
                if elapsed + last_qp_time > self.settings.max_solve_time_s {
                    telemetry.outcome = TickOutcome::TimeLimit;
                    break;
                }
            }
            let qp_start = Instant::now();
            telemetry.sqp_iterations += 1;
            let result = self.backend.solve(&self.qp, &mut self.sol);
            last_qp_time = qp_start.elapsed().as_secs_f64();
            let stats = match result {
                Ok(stats) => stats,
                Err(_) => {
                    telemetry.qp_failures += 1;
                    break;
                }
            };
            if !self.solution_is_finite() {
                telemetry.qp_failures += 1;
                break;
            }
            telemetry.qp_iterations += stats.iterations;
            have_iterate = true;
            telemetry.max_slack = self.sol.slack.iter().flatten().fold(0.0, |a, &s| a.max(s));
            telemetry.outcome = TickOutcome::IterationLimit;
            // Globalise: backtrack on the exact-penalty merit function, then move there.
            let alpha = self.line_search();
            telemetry.min_step = telemetry.min_step.min(alpha);
            // Re-linearise at the new iterate and measure the KKT residuals there.
            std::mem::swap(&mut self.prev_a, &mut self.qp.a);
            std::mem::swap(&mut self.prev_b, &mut self.qp.b);
            std::mem::swap(&mut self.prev_soft, &mut self.qp.soft);
            let (x, u) = (
                std::mem::take(&mut self.guess_x),
                std::mem::take(&mut self.guess_u),
            );
            let defect = self.linearise(&x, &u);
            self.guess_x = x;
            self.guess_u = u;
            let primal = defect.max(self.obstacle_shortfall_beyond_slack());
            let dual = self.dual_residual();
            telemetry.primal_residual = primal;
            telemetry.dual_residual = dual;
            // The dual test is relative to the multipliers' size (IPOPT's s_d scaling), so a
            // large transient with large multipliers does not stall on an absolute threshold.
            let dual_scale = self.multiplier_scale().max(1.0);
            // Only a full step leaves the QP's stationarity intact at the new iterate.
            if alpha == 1.0
                && primal <= self.settings.primal_tolerance
                && dual <= self.settings.dual_tolerance * dual_scale
            {
                telemetry.outcome = TickOutcome::Converged;
                break;
            }
        }

        let command = if have_iterate {
            self.adopt_plan(input);
            telemetry.mode = CommandMode::Tracking;
            self.plan.u[0]
        } else {
            self.fallback(input, &mut telemetry)
        };
        if have_iterate {
            let (cost, violation, clearance) = self.evaluate_plan(input);
            telemetry.cost = cost;
            telemetry.constraint_violation = violation;
            telemetry.min_predicted_clearance = clearance;
        }
        telemetry.solve_time_s = started.elapsed().as_secs_f64();
        Ok(TickResult { command, telemetry })
    }

    /// Shifts the previous plan by the elapsed samples (or rolls out `u_prev` on a cold start)
    /// and pins `x₀` to the measurement.
    fn prepare_guess(&mut self, input: &TickInput<'_>) {
        let n = self.settings.horizon;
        let d = Disturbance::zeros();
        if self.plan_valid && self.has_guess {
            let shift = ((input.time_s - self.plan.t0_s) / self.settings.sample_time_s)
                .round()
                .max(0.0) as usize;
            for k in 0..n {
                let src = (k + shift).min(n - 1);
                self.guess_u[k] = self.plan.u[src];
            }
            self.guess_x[0] = input.state;
            for k in 1..=n {
                let src = k + shift;
                self.guess_x[k] = if src <= n {
                    self.plan.x[src]
                } else {
                    self.rk
                        .step(&self.model, &self.guess_x[k - 1], &self.guess_u[k - 1], &d)
                };
            }
        } else {
            self.guess_u.fill(input.last_command);
            project_inputs(
                &mut self.guess_u,
                &input.last_command,
                &self.settings.input_max(),
                &self.settings.input_rate_max(),
            );
            self.guess_x[0] = input.state;
            for k in 0..n {
                self.guess_x[k + 1] =
                    self.rk
                        .step(&self.model, &self.guess_x[k], &self.guess_u[k], &d);
            }
            self.has_guess = true;
        }
        self.guess_x[0] = input.state;
    }

    /// Writes the quadratic costs, bounds and `x̂`, `u_prev` (constant within a tick).
    fn write_costs(&mut self, input: &TickInput<'_>) {
        let s = &self.settings;
        let n = s.horizon;
        let qp = &mut self.qp;
        qp.x0 = input.state;
        qp.u_prev = input.last_command;
        qp.u_hi = s.input_max();
        qp.u_lo = -s.input_max();
        qp.du_max = s.input_rate_max();
        qp.slack_penalty = s.slack_penalty;
        // Unwrap the yaw reference along the horizon, starting from the measured yaw.
        let mut prev_psi = input.state[3];
        self.ref_pose[0] = Pose::new(input.state[0], input.state[1], input.state[2], prev_psi);
        for k in 1..=n {
            let mut p = input.reference[k - 1];
            p[3] = prev_psi + wrap_angle(p[3] - prev_psi);
            prev_psi = p[3];
            self.ref_pose[k] = p;
        }
        qp.q_diag[0] = State::zeros();
        qp.q[0] = State::zeros();
        for k in 1..=n {
            let w = if k == n {
                &s.terminal_pose_weight
            } else {
                &s.pose_weight
            };
            let mut qd = State::zeros();
            let mut ql = State::zeros();
            for i in 0..4 {
                qd[i] = w[i];
                ql[i] = -w[i] * self.ref_pose[k][i];
            }
            qp.q_diag[k] = qd;
            qp.q[k] = ql;
        }
        let r = Input::from_column_slice(&s.input_weight);
        for k in 0..n {
            qp.r_diag[k] = r;
            qp.r[k] = Input::zeros();
        }
    }

    /// Picks the obstacles for the slots and predicts their centres over the horizon.
    fn choose_obstacles(&mut self, input: &TickInput<'_>) {
        let n = self.settings.horizon;
        for k in 0..=n {
            self.times[k] = input.time_s + k as f64 * self.settings.sample_time_s;
            self.path[k] = self.guess_x[k].fixed_rows::<3>(0).into_owned();
        }
        select_nearest(
            input.obstacles,
            &self.path[1..],
            &self.times[1..],
            input.time_s,
            self.settings.obstacle_slots,
            &mut self.select_scratch,
            &mut self.chosen,
        );
        for (slot, &i) in self.chosen.iter().enumerate() {
            let o = &input.obstacles[i];
            self.required[slot] = self.settings.required_distance(o.radius);
            for k in 0..=n {
                self.centres[slot][k] = o.predict(self.times[k], input.time_s);
            }
        }
    }

    /// Linearises dynamics and obstacle rows at `(x, u)`; returns the largest dynamics defect.
    fn linearise(&mut self, x: &[State], u: &[Input]) -> f64 {
        let n = self.settings.horizon;
        let d = Disturbance::zeros();
        let mut defect: f64 = 0.0;
        for k in 0..n {
            let (next, j) = self.rk.step_with_jacobians(&self.model, &x[k], &u[k], &d);
            self.qp.a[k] = j.a;
            self.qp.b[k] = j.b;
            self.qp.c[k] = next - j.a * x[k] - j.b * u[k];
            defect = defect.max((next - x[k + 1]).amax());
        }
        for k in 1..=n {
            let p = x[k].fixed_rows::<3>(0).into_owned();
            for j in 0..self.settings.obstacle_slots {
                self.qp.soft[k - 1][j] = if j < self.chosen.len() {
                    let c = self.centres[j][k];
                    let diff = p - c;
                    let dist = diff.norm();
                    let normal = if dist > 1e-9 {
                        diff / dist
                    } else {
                        Vector3::z()
                    };
                    let mut g = State::zeros();
                    g.fixed_rows_mut::<3>(0).copy_from(&normal);
                    // dist(p) ≈ dist + nᵀ(p − p̄) ≥ r_req − s  ⇔  nᵀp + s ≥ r_req − dist + nᵀp̄
                    SoftRow {
                        g,
                        h: self.required[j] - dist + normal.dot(&p),
                    }
                } else {
                    SoftRow::inactive()
                };
            }
        }
        defect
    }

    fn solution_is_finite(&self) -> bool {
        self.sol
            .x
            .iter()
            .flatten()
            .chain(self.sol.u.iter().flatten())
            .all(|v| v.is_finite())
    }

    /// `max(0, r_req − ‖p − c‖ − s)` over stages and slots, at the current iterate.
    fn obstacle_shortfall_beyond_slack(&self) -> f64 {
        let n = self.settings.horizon;
        let mut worst: f64 = 0.0;
        for k in 1..=n {
            let p = self.guess_x[k].fixed_rows::<3>(0).into_owned();
            for j in 0..self.chosen.len() {
                let dist = (p - self.centres[j][k]).norm();
                worst = worst.max(self.required[j] - dist - self.guess_s[k - 1][j]);
            }
        }
        worst
    }

    /// `‖(J_old − J_new)ᵀ y‖∞`: the QP's stationarity holds with the old Jacobians, so this is
    /// the nonlinear problem's Lagrangian gradient at the new iterate.
    fn dual_residual(&self) -> f64 {
        let n = self.settings.horizon;
        // Rows x_{k+1} − A x_k − B u_k = c have Jacobian blocks −A, −B; soft rows −gᵀx.
        let soft_term = |k: usize| -> State {
            let mut acc = State::zeros();
            for j in 0..self.chosen.len() {
                let mu = self.sol.soft_multiplier[k - 1][j];
                acc -= (self.qp.soft[k - 1][j].g - self.prev_soft[k - 1][j].g) * mu;
            }
            acc
        };
        let mut worst: f64 = 0.0;
        for k in 0..n {
            let y = &self.sol.dyn_multiplier[k];
            let mut gx = (self.prev_a[k] - self.qp.a[k]).transpose() * y;
            if k >= 1 {
                gx += soft_term(k);
            }
            let gu = (self.prev_b[k] - self.qp.b[k]).transpose() * y;
            worst = worst.max(gx.amax()).max(gu.amax());
        }
        worst.max(soft_term(n).amax())
    }

    /// The smallest slacks that make the current guess meet the obstacle rows.
    fn initial_slacks(&mut self) {
        for k in 1..=self.settings.horizon {
            let p = self.guess_x[k].fixed_rows::<3>(0).into_owned();
            for j in 0..self.settings.obstacle_slots {
                self.guess_s[k - 1][j] = if j < self.chosen.len() {
                    (self.required[j] - (p - self.centres[j][k]).norm()).max(0.0)
                } else {
                    0.0
                };
            }
        }
    }

    /// Backtracking on `φ(z) = f(z) + ν ‖c(z)‖₁` along the QP step, Armijo test against the
    /// decrease the QP predicts; moves the guess and returns the accepted step length.
    fn line_search(&mut self) -> f64 {
        let nu = 2.0 * self.multiplier_scale() + 1.0;
        let phi0 = self.merit(Iterate::Guess, nu);
        // At the QP solution the linearised constraints hold, so the model merit is f alone.
        let predicted = phi0 - self.objective(&self.sol.x, &self.sol.u, &self.sol.slack);
        let mut alpha = 1.0;
        for _ in 0..6 {
            self.set_trial(alpha);
            let phi = self.merit(Iterate::Trial, nu);
            if predicted <= 0.0 || phi <= phi0 - 1e-4 * alpha * predicted {
                break;
            }
            alpha *= 0.5;
        }
        std::mem::swap(&mut self.guess_x, &mut self.trial_x);
        std::mem::swap(&mut self.guess_u, &mut self.trial_u);
        std::mem::swap(&mut self.guess_s, &mut self.trial_s);
        alpha
    }

    fn set_trial(&mut self, alpha: f64) {
        for (t, (g, q)) in self
            .trial_x
            .iter_mut()
            .zip(self.guess_x.iter().zip(&self.sol.x))
        {
            *t = g + (q - g) * alpha;
        }
        for (t, (g, q)) in self
            .trial_u
            .iter_mut()
            .zip(self.guess_u.iter().zip(&self.sol.u))
        {
            *t = g + (q - g) * alpha;
        }
        for (t, (g, q)) in self
            .trial_s
            .iter_mut()
            .zip(self.guess_s.iter().zip(&self.sol.slack))
        {
            for ((ti, gi), qi) in t.iter_mut().zip(g).zip(q) {
                *ti = gi + (qi - gi) * alpha;
            }
        }
    }

    /// The QP's objective (without constants) at `(x, u, s)`.
    fn objective(&self, x: &[State], u: &[Input], s: &[Vec<f64>]) -> f64 {
        let qp = &self.qp;
        let mut f = 0.0;
        for (k, xk) in x.iter().enumerate() {
            f += 0.5 * xk.component_mul(&qp.q_diag[k]).dot(xk) + qp.q[k].dot(xk);
        }
        for (k, uk) in u.iter().enumerate() {
            f += 0.5 * uk.component_mul(&qp.r_diag[k]).dot(uk) + qp.r[k].dot(uk);
        }
        f + qp.slack_penalty * s.iter().flatten().sum::<f64>()
    }

    /// `f + ν (Σ‖F(xₖ,uₖ) − xₖ₊₁‖₁ + Σ max(0, r − ‖p − c‖ − s) + Σ max(0, −s))`.
    fn merit(&self, which: Iterate, nu: f64) -> f64 {
        let (x, u, s) = match which {
            Iterate::Guess => (&self.guess_x, &self.guess_u, &self.guess_s),
            Iterate::Trial => (&self.trial_x, &self.trial_u, &self.trial_s),
        };
        let d = Disturbance::zeros();
        let mut violation = 0.0;
        for k in 0..self.settings.horizon {
            let next = self.rk.step(&self.model, &x[k], &u[k], &d);
            violation += (next - x[k + 1]).lp_norm(1);
        }
        for k in 1..=self.settings.horizon {
            let p = x[k].fixed_rows::<3>(0).into_owned();
            for j in 0..self.chosen.len() {
                let sk = s[k - 1][j];
                let dist = (p - self.centres[j][k]).norm();
                violation += (self.required[j] - dist - sk).max(0.0) + (-sk).max(0.0);
            }
        }
        self.objective(x, u, s) + nu * violation
    }

    /// `max(‖λ‖∞, ‖μ‖∞)` of the last QP.
    fn multiplier_scale(&self) -> f64 {
        let dyn_max = self
            .sol
            .dyn_multiplier
            .iter()
            .fold(0.0_f64, |a, y| a.max(y.amax()));
        let soft_max = self
            .sol
            .soft_multiplier
            .iter()
            .flatten()
            .fold(0.0_f64, |a, &m| a.max(m.abs()));
        dyn_max.max(soft_max)
    }

    /// Takes the last QP's inputs, makes bounds and rates exact, and rolls the model out.
    fn adopt_plan(&mut self, input: &TickInput<'_>) {
        self.plan.t0_s = input.time_s;
        self.plan.u.copy_from_slice(&self.guess_u);
        project_inputs(
            &mut self.plan.u,
            &input.last_command,
            &self.settings.input_max(),
            &self.settings.input_rate_max(),
        );
        self.plan.x[0] = input.state;
        self.plan.roll_out(&self.model, &self.rk);
        self.plan_valid = true;
        self.plan_age = 0;
    }

    /// The shifted previous plan, or hover when it is used up.
    fn fallback(&mut self, input: &TickInput<'_>, telemetry: &mut Telemetry) -> Input {
        telemetry.outcome = TickOutcome::SolverFailure;
        let n = self.settings.horizon;
        if self.plan_valid {
            let age = ((input.time_s - self.plan.t0_s) / self.settings.sample_time_s).round();
            if age >= 0.0 && (age as usize) < n {
                let mut u = [self.plan.u[age as usize]];
                project_inputs(
                    &mut u,
                    &input.last_command,
                    &self.settings.input_max(),
                    &self.settings.input_rate_max(),
                );
                telemetry.mode = CommandMode::Fallback;
                self.plan_age = age as usize;
                return u[0];
            }
        }
        self.plan_valid = false;
        self.has_guess = false;
        telemetry.mode = CommandMode::Hover;
        Input::zeros()
    }

    /// Cost, clearance shortfall and smallest clearance of the plan in force.
    fn evaluate_plan(&self, input: &TickInput<'_>) -> (f64, f64, f64) {
        let s = &self.settings;
        let n = s.horizon;
        let mut cost = 0.0;
        let mut violation: f64 = 0.0;
        let mut clearance = f64::INFINITY;
        for k in 1..=n {
            let w = if k == n {
                &s.terminal_pose_weight
            } else {
                &s.pose_weight
            };
            for i in 0..4 {
                let e = self.plan.x[k][i] - self.ref_pose[k][i];
                cost += 0.5 * w[i] * e * e;
            }
            let p = self.plan.x[k].fixed_rows::<3>(0).into_owned();
            let t = self.plan.t0_s + k as f64 * s.sample_time_s;
            for o in input.obstacles.iter().filter(|o| o.is_valid()) {
                let dist = (p - o.predict(t, input.time_s)).norm();
                let short = (s.required_distance(o.radius) - dist).max(0.0);
                violation = violation.max(short);
                cost += s.slack_penalty * short;
                clearance = clearance.min(dist - o.radius);
            }
        }
        for k in 0..n {
            for i in 0..NU {
                cost += 0.5 * s.input_weight[i] * self.plan.u[k][i] * self.plan.u[k][i];
            }
        }
        (cost, violation, clearance)
    }
}

/// Which iterate a merit evaluation reads.
#[derive(Debug, Clone, Copy)]
enum Iterate {
    Guess,
    Trial,
}

/// Wraps an angle into `(−π, π]`.
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut r = a.rem_euclid(two_pi);
    if r > std::f64::consts::PI {
        r -= two_pi;
    }
    r
}

const _: () = assert!(NX == 8);
