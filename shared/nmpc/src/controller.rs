//! The NMPC: one tick of SQP on the multiple-shooting OCP, warm-started from the previous plan.
//!
//! A tick reads as the list of its steps: check the input, filter the state, warm-start,
//! write the costs, choose the obstacles, then SQP iterations (solve the QP, line search,
//! re-linearise, test convergence), then adopt the plan or fall back, and measure it. Each
//! step lives in its own module: [`transcription`](crate::transcription),
//! [`obstacles`](crate::obstacles), [`globalisation`](crate::globalisation),
//! [`convergence`](crate::convergence), [`plan_in_force`](crate::plan_in_force),
//! [`fallback`](crate::fallback), [`evaluate`](crate::evaluate).

use crate::clarabel_backend::ClarabelBackend;
use crate::convergence::{self, PreviousJacobians, Residuals};
use crate::estimator::StateEstimator;
use crate::evaluate;
use crate::globalisation::{self, Merit};
use crate::iterate::Iterate;
use crate::obstacles::{ObstacleConstraints, ObstacleEstimate};
use crate::ocp_qp::{OcpQp, OcpQpDims, OcpQpSolution, QpBackend};
use crate::outcome::{CommandMode, Telemetry, TickOutcome};
use crate::plan::Plan;
use crate::plan_in_force::PlanInForce;
use crate::riccati::RiccatiBackend;
use crate::settings::{NmpcSettings, QpBackendKind, SettingsError};
use crate::transcription;
use hexa_model::{Input, NX, Rk4, State, VehicleModel};
use nalgebra::Vector4;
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
    /// The current SQP iterate, and scratch for the line search's trial points.
    guess: Iterate,
    trial: Iterate,
    previous: PreviousJacobians,
    obstacles: ObstacleConstraints,
    ref_pose: Vec<Pose>,
    in_force: PlanInForce,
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
            previous: PreviousJacobians::like(&qp),
            qp,
            backend,
            estimator: StateEstimator::new(settings.estimator),
            guess: Iterate::zeros(n, m),
            trial: Iterate::zeros(n, m),
            obstacles: ObstacleConstraints::new(n, m),
            ref_pose: vec![Pose::zeros(); n + 1],
            in_force: PlanInForce::none(n),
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
        self.in_force.current()
    }

    /// Forgets the warm start and the last plan (e.g. after a reset of the vehicle).
    pub fn reset(&mut self) {
        self.in_force.reset();
        self.estimator.reset();
    }

    /// Runs one tick.
    pub fn tick(
        &mut self,
        input: &TickInput<'_>,
        deadline: Deadline,
    ) -> Result<TickResult, TickError> {
        let started = Instant::now();
        self.check(input)?;
        let input = &self.filter(input);
        self.in_force.warm_start(
            &mut self.guess,
            input,
            &self.settings,
            &self.model,
            &self.rk,
        );
        transcription::write_costs(&mut self.qp, &self.settings, input, &mut self.ref_pose);
        let rejected = input.obstacles.iter().filter(|o| !o.is_valid()).count() as u32;
        self.obstacles.choose(
            input.obstacles,
            &self.guess.x,
            input.time_s,
            self.settings.sample_time_s,
            |radius| self.settings.required_distance(radius),
        );
        self.obstacles
            .initial_slacks(&self.guess.x, &mut self.guess.s);
        let mut telemetry = Telemetry {
            obstacles_considered: self.obstacles.len() as u32,
            obstacles_rejected: rejected,
            ..Telemetry::before_solve()
        };
        self.linearise();
        let have_iterate = self.sqp(deadline, started, &mut telemetry);
        let command = if have_iterate {
            telemetry.mode = CommandMode::Tracking;
            self.in_force
                .adopt(&self.guess.u, input, &self.settings, &self.model, &self.rk)
        } else {
            telemetry.outcome = TickOutcome::SolverFailure;
            let (command, mode) = self.in_force.fallback(input, &self.settings);
            telemetry.mode = mode;
            command
        };
        if have_iterate {
            let figures =
                evaluate::evaluate(&self.in_force.plan, &self.ref_pose, input, &self.settings);
            telemetry.cost = figures.cost;
            telemetry.constraint_violation = figures.constraint_violation;
            telemetry.min_predicted_clearance = figures.min_clearance;
        }
        telemetry.solve_time_s = started.elapsed().as_secs_f64();
        Ok(TickResult { command, telemetry })
    }

    /// Refuses what no tick can be attempted on.
    fn check(&self, input: &TickInput<'_>) -> Result<(), TickError> {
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
        Ok(())
    }

    /// The input with the measured state replaced by the estimator's.
    fn filter<'a>(&mut self, input: &TickInput<'a>) -> TickInput<'a> {
        let estimate = self.estimator.update(
            &self.model,
            &self.rk,
            input.time_s,
            &input.state,
            &input.last_command,
        );
        TickInput {
            state: estimate,
            ..*input
        }
    }

    /// Linearises the dynamics and the obstacle rows at the current iterate; returns the
    /// largest dynamics defect.
    fn linearise(&mut self) -> f64 {
        let defect = transcription::linearise_dynamics(
            &mut self.qp,
            &self.model,
            &self.rk,
            &self.guess.x,
            &self.guess.u,
        );
        self.obstacles
            .linearised_rows(&self.guess.x, &mut self.qp.soft);
        defect
    }

    /// The SQP iterations of a tick, from the QP linearised at the warm start; true when at
    /// least one QP gave an iterate (the guess then holds the last one).
    fn sqp(&mut self, deadline: Deadline, started: Instant, telemetry: &mut Telemetry) -> bool {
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
            let Ok(stats) = result else {
                telemetry.qp_failures += 1;
                break;
            };
            if !self.sol.is_finite() {
                telemetry.qp_failures += 1;
                break;
            }
            telemetry.qp_iterations += stats.iterations;
            have_iterate = true;
            telemetry.max_slack = self.sol.max_slack();
            telemetry.outcome = TickOutcome::IterationLimit;
            let merit = Merit {
                model: &self.model,
                rk: &self.rk,
                qp: &self.qp,
                obstacles: &self.obstacles,
            };
            let alpha =
                globalisation::line_search(&merit, &self.sol, &mut self.guess, &mut self.trial);
            telemetry.min_step = telemetry.min_step.min(alpha);
            self.previous.keep(&mut self.qp);
            let defect = self.linearise();
            let residuals = Residuals {
                primal: defect.max(
                    self.obstacles
                        .shortfall_beyond_slack(&self.guess.x, &self.guess.s),
                ),
                dual: self
                    .previous
                    .dual_residual(&self.qp, &self.sol, &self.obstacles),
            };
            telemetry.primal_residual = residuals.primal;
            telemetry.dual_residual = residuals.dual;
            if convergence::converged(alpha, residuals, &self.sol, &self.settings) {
                telemetry.outcome = TickOutcome::Converged;
                break;
            }
        }
        have_iterate
    }
}

const _: () = assert!(NX == 8);
