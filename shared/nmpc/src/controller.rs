//! The NMPC: one tick of SQP on the multiple-shooting OCP, warm-started from the previous plan.
//!
//! A tick reads as the list of its steps: check the input, filter the state (estimate, the
//! disturbance, the margin), warm-start, write the costs, choose the obstacles, then SQP
//! iterations (solve the QP, line search, re-choose the obstacles and re-linearise at the new
//! iterate, test convergence), then adopt the plan or fall back, and measure it. Each
//! step lives in its own module: [`transcription`](crate::transcription),
//! [`margin`](crate::margin),
//! [`obstacles`](crate::obstacles), [`globalisation`](crate::globalisation),
//! [`convergence`](crate::convergence), [`plan_in_force`](crate::plan_in_force),
//! [`fallback`](crate::fallback), [`evaluate`](crate::evaluate).

use crate::clarabel_backend::ClarabelBackend;
use crate::convergence::{self, PreviousJacobians, Residuals};
use crate::dead_time::DeadTime;
use crate::estimator::StateEstimator;
use crate::evaluate;
use crate::globalisation::{self, Merit};
use crate::iterate::Iterate;
use crate::margin::{Margin, Observation};
use crate::obstacles::{ObstacleConstraints, ObstacleEstimate, ObstaclePath, Sphere};
use crate::ocp_qp::{OcpQp, OcpQpDims, OcpQpSolution, QpBackend};
use crate::outcome::{CommandMode, Telemetry, TickOutcome};
use crate::plan::Plan;
use crate::plan_in_force::PlanInForce;
use crate::riccati::RiccatiBackend;
use crate::settings::{NmpcSettings, QpBackendKind, SettingsError};
use crate::sides::Side;
use crate::transcription;
use hexa_model::{Disturbance, Input, NX, Rk4, State, VehicleModel, wrap_angle};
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
    /// The command applied since the last tick (the rate limit starts from it). A command
    /// outside the input bounds is projected onto them first (the bound wins), so a command
    /// rounded past its bound never makes the problem infeasible.
    pub last_command: Input,
    /// Reference poses at `time_s + k t_s`, k = 1..=N.
    pub reference: &'a [Pose],
    /// The obstacles as last measured.
    pub obstacles: &'a [ObstacleEstimate],
    /// Movers whose future is announced (other vehicles' plans): kept out of like the
    /// obstacles, at the centres their paths give.
    pub paths: &'a [ObstaclePath<'a>],
}

/// A tick's reference and obstacles posed after the dead time.
#[derive(Debug, Clone, Default)]
struct Shifted {
    reference: Vec<Pose>,
    obstacles: Vec<ObstacleEstimate>,
}

impl Shifted {
    /// `reference` (poses at `t + k t_s`, k = 1..=N) as seen from `samples` later; the poses
    /// beyond the window continue its last step.
    fn pose_after(&mut self, reference: &[Pose], samples: usize) {
        let n = reference.len();
        self.reference.clear();
        for k in 1..=n {
            let i = k + samples;
            let pose = if i <= n {
                reference[i - 1]
            } else {
                let last = reference[n - 1];
                let before = if n >= 2 { reference[n - 2] } else { last };
                let mut step = last - before;
                step[3] = wrap_angle(step[3]);
                last + step * (i - n) as f64
            };
            self.reference.push(pose);
        }
    }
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
    /// A value is finite but beyond the controller's working range (`±WORKING_RANGE`), where
    /// squares and products of it overflow.
    #[error(
        "{field}[{index}] = {value:e} is beyond the controller's working range ±{WORKING_RANGE:e}"
    )]
    OutOfRange {
        /// `state`, `last_command` or `reference`.
        field: &'static str,
        /// The component (for `reference`, `4 k + i` of pose `k`).
        index: usize,
        /// The value.
        value: f64,
    },
    /// The model's prediction from the state overflowed within the horizon.
    #[error(
        "the model's prediction from this state is not finite at stage {stage} of the horizon \
         (an unstable model at this sample time, or a state far outside its range)"
    )]
    PredictionDiverged {
        /// The first stage whose predicted state is not finite.
        stage: usize,
    },
}

/// The largest magnitude the controller accepts in a state, a command or a reference: far
/// beyond any vehicle (m, m/s, rad), far below where `x²` overflows.
pub const WORKING_RANGE: f64 = 1e6;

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
    /// The best iterate so far while other sides are tried, and the path they start from.
    best: Iterate,
    origin: Iterate,
    /// The plan a candidate iterate makes (scratch for comparing sides).
    candidate: Plan,
    /// The side tried first next tick.
    next_side: usize,
    /// Ticks left before a short tick may search other sides again.
    short_sides_wait: usize,
    previous: PreviousJacobians,
    obstacles: ObstacleConstraints,
    /// The tick's obstacles and paths predicted at its sample times.
    spheres: Vec<Sphere>,
    /// The disturbance the estimator infers, carried by this tick's prediction.
    disturbance: Disturbance,
    margin: Margin,
    dead_time: DeadTime,
    /// The reference and obstacles of a tick posed after the dead time (reused).
    shifted: Shifted,
    ref_pose: Vec<Pose>,
    in_force: PlanInForce,
    /// The loop time of the tick that made the plan in force, when the last tick made it.
    planned_at_s: Option<f64>,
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
            best: Iterate::zeros(n, m),
            origin: Iterate::zeros(n, m),
            candidate: Plan::zeros(n),
            next_side: 0,
            short_sides_wait: 0,
            obstacles: ObstacleConstraints::new(n, m, settings.margin.between_samples),
            spheres: Vec::new(),
            disturbance: Disturbance::zeros(),
            margin: Margin::new(settings.margin, n, settings.sample_time_s),
            dead_time: DeadTime::new(settings.dead_time),
            shifted: Shifted::default(),
            ref_pose: vec![Pose::zeros(); n + 1],
            in_force: PlanInForce::none(n),
            planned_at_s: None,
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

    /// The distance the last tick's plan had to keep at stage `k` from the centre of `o` at
    /// the samples (its radius, `r_safe` and the tick's margin; the chord term, when on, is
    /// added inside the solver).
    pub fn required_distance(&self, o: &ObstacleEstimate, k: usize) -> f64 {
        self.margin.required(o, self.settings.safety_radius_m, k)
    }

    /// The plan of the last tick that produced one.
    pub fn plan(&self) -> Option<&Plan> {
        self.in_force.current()
    }

    /// The plan the tick at loop time `t` made, if that tick was the last and made one. It
    /// starts at `t` plus the dead time the tick compensated (its `t0_s`), not at `t`.
    pub fn plan_made_at(&self, t: f64) -> Option<&Plan> {
        self.plan().filter(|_| self.planned_at_s == Some(t))
    }

    /// Forgets the warm start and the last plan (e.g. after a reset of the vehicle).
    pub fn reset(&mut self) {
        self.in_force.reset();
        self.planned_at_s = None;
        self.short_sides_wait = 0;
        self.estimator.reset();
        self.margin.reset();
        self.dead_time.reset();
    }

    /// Runs one tick.
    pub fn tick(
        &mut self,
        input: &TickInput<'_>,
        deadline: Deadline,
    ) -> Result<TickResult, TickError> {
        let started = Instant::now();
        self.planned_at_s = None;
        self.check(input)?;
        let mut shifted = std::mem::take(&mut self.shifted);
        let result = self.solve_tick(input, deadline, started, &mut shifted);
        self.shifted = shifted;
        result
    }

    /// The tick after its input was checked; `shifted` holds the input posed after the dead
    /// time.
    fn solve_tick(
        &mut self,
        input: &TickInput<'_>,
        deadline: Deadline,
        started: Instant,
        shifted: &mut Shifted,
    ) -> Result<TickResult, TickError> {
        let tick_s = input.time_s;
        let input = &self.filter(input, shifted);
        crate::obstacles::predict_spheres(
            &mut self.spheres,
            input.obstacles,
            input.paths,
            input.time_s,
            self.settings.sample_time_s,
            self.settings.horizon,
        );
        self.in_force.warm_start(
            &mut self.guess,
            input,
            &self.settings,
            &self.model,
            &self.rk,
            &self.disturbance,
        );
        crate::obstacles::keep_right_of_paths(&mut self.spheres, &self.guess.x);
        if let Some(stage) = self
            .guess
            .x
            .iter()
            .position(|x| !x.iter().all(|v| v.is_finite()))
        {
            self.in_force.reset();
            return Err(TickError::PredictionDiverged { stage });
        }
        transcription::write_costs(&mut self.qp, &self.settings, input, &mut self.ref_pose);
        let rejected = (input.obstacles.iter().filter(|o| !o.is_valid()).count()
            + input.paths.iter().filter(|p| p.check().is_err()).count())
            as u32;
        self.slots_afresh();
        let mut telemetry = Telemetry {
            obstacles_considered: self.obstacles.len() as u32,
            obstacles_rejected: rejected,
            margin_m: self.margin.stage(1),
            dead_time_samples: self.dead_time.samples() as u32,
            ..Telemetry::before_solve()
        };
        self.linearise();
        let mut have_iterate = self.sqp(deadline, started, &mut telemetry);
        if have_iterate {
            self.try_other_sides(input, deadline, started, &mut telemetry);
        } else if self.settings.explore_sides > 0 {
            // No plan from the warm start: a cold start on another side may still give one.
            have_iterate = self.try_other_sides(input, deadline, started, &mut telemetry);
        }
        let command = if have_iterate {
            telemetry.mode = CommandMode::Tracking;
            self.planned_at_s = Some(tick_s);
            self.in_force.adopt(
                &self.guess.u,
                input,
                &self.settings,
                &self.model,
                &self.rk,
                &self.disturbance,
            )
        } else {
            telemetry.outcome = TickOutcome::SolverFailure;
            let (command, mode) = self.in_force.fallback(input, &self.settings);
            telemetry.mode = mode;
            command
        };
        if have_iterate {
            let figures = evaluate::evaluate(
                &self.in_force.plan,
                &self.ref_pose,
                input,
                &self.spheres,
                &self.settings,
                &self.margin,
            );
            telemetry.cost = figures.cost;
            telemetry.constraint_violation = figures.constraint_violation;
            telemetry.min_predicted_clearance = figures.min_clearance;
            // A shortfall without a slack (an obstacle that held no slot) is a slack too.
            telemetry.max_slack = telemetry.max_slack.max(figures.constraint_violation);
        }
        telemetry.solve_time_s = started.elapsed().as_secs_f64();
        Ok(TickResult { command, telemetry })
    }

    /// Tries `explore_sides` (on a tick whose plan falls short of a sphere, at least
    /// `sides_when_short`) other sides of the obstacle the current iterate passes closest
    /// ([`sides`](crate::sides)), each from its own warm start with the SQP's iteration limit,
    /// and leaves the cheapest iterate on the nonlinear problem in the guess. True when the
    /// guess holds an iterate (the one it held, or another side's).
    fn try_other_sides(
        &mut self,
        input: &TickInput<'_>,
        deadline: Deadline,
        started: Instant,
        telemetry: &mut Telemetry,
    ) -> bool {
        let had_iterate = telemetry.outcome != TickOutcome::SolverFailure;
        let short = telemetry.max_slack > self.settings.primal_tolerance;
        let short_search = short && self.short_sides_wait == 0;
        self.short_sides_wait = self.short_sides_wait.saturating_sub(1);
        let sides = if short_search {
            self.settings
                .explore_sides
                .max(self.settings.sides_when_short)
        } else {
            self.settings.explore_sides
        };
        if sides == 0 {
            return had_iterate;
        }
        let Some(slot) = self.obstacles.closest_slot(&self.guess.x) else {
            return had_iterate;
        };
        if deadline == Deadline::WallClock
            && started.elapsed().as_secs_f64() * 2.0 > self.settings.max_solve_time_s
        {
            return had_iterate;
        }
        self.best.clone_from(&self.guess);
        let mut best_cost = if had_iterate {
            self.candidate_cost(input)
        } else {
            f64::INFINITY
        };
        let mut best_telemetry = *telemetry;
        // The path the sides are taken from: the iterate of the warm start.
        self.origin.clone_from(&self.guess);
        for i in 0..sides {
            let side = Side::ALL[(self.next_side + i) % Side::ALL.len()];
            self.guess.clone_from(&self.origin);
            self.obstacles.move_to_side(slot, side, &mut self.guess.x);
            self.guess.x[0] = input.state;
            self.slots_afresh();
            self.linearise();
            // The last QP's solution lies on the side this one leaves: no warm start from it.
            self.backend.start_cold_next();
            let mut side_telemetry = Telemetry {
                outcome: TickOutcome::SolverFailure,
                max_slack: 0.0,
                min_step: 1.0,
                ..*telemetry
            };
            side_telemetry.sides_tried += 1;
            let solved = self.sqp(deadline, started, &mut side_telemetry);
            telemetry.sqp_iterations = side_telemetry.sqp_iterations;
            telemetry.qp_iterations = side_telemetry.qp_iterations;
            telemetry.qp_failures = side_telemetry.qp_failures;
            telemetry.sides_tried = side_telemetry.sides_tried;
            if solved {
                let cost = self.candidate_cost(input);
                // Another side must be cheaper by more than rounding to be taken.
                if cost < best_cost * (1.0 - 1e-6) {
                    best_cost = cost;
                    self.best.clone_from(&self.guess);
                    best_telemetry = Telemetry {
                        side_switched: true,
                        ..side_telemetry
                    };
                }
            }
        }
        self.next_side = (self.next_side + sides) % Side::ALL.len();
        if short_search && !best_telemetry.side_switched {
            self.short_sides_wait = self.settings.sides_retry_ticks;
        }
        let counters = *telemetry;
        *telemetry = Telemetry {
            sqp_iterations: counters.sqp_iterations,
            qp_iterations: counters.qp_iterations,
            qp_failures: counters.qp_failures,
            sides_tried: counters.sides_tried,
            ..best_telemetry
        };
        std::mem::swap(&mut self.guess, &mut self.best);
        best_cost.is_finite()
    }

    /// The cost on the nonlinear problem of the plan the guess's inputs make (projected onto
    /// the bounds and rates, rolled out from the tick's state with the disturbance).
    fn candidate_cost(&mut self, input: &TickInput<'_>) -> f64 {
        let plan = &mut self.candidate;
        plan.t0_s = input.time_s;
        plan.u.copy_from_slice(&self.guess.u);
        crate::plan::project_inputs(
            &mut plan.u,
            &input.last_command,
            &self.settings.input_max(),
            &self.settings.input_rate_max(),
        );
        plan.disturbance = self.disturbance;
        plan.x[0] = input.state;
        plan.roll_out(&self.model, &self.rk);
        evaluate::evaluate(
            plan,
            &self.ref_pose,
            input,
            &self.spheres,
            &self.settings,
            &self.margin,
        )
        .cost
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
        let in_range = |field: &'static str, values: &mut dyn Iterator<Item = f64>| match values
            .enumerate()
            .find(|(_, v)| v.abs() > WORKING_RANGE)
        {
            Some((index, value)) => Err(TickError::OutOfRange {
                field,
                index,
                value,
            }),
            None => Ok(()),
        };
        in_range("state", &mut input.state.iter().copied())?;
        in_range("last_command", &mut input.last_command.iter().copied())?;
        in_range("reference", &mut input.reference.iter().flatten().copied())?;
        Ok(())
    }

    /// The input with the last command projected onto the bounds, the measured state replaced
    /// by the estimator's and the obstacles by their predictions (stamped, with the
    /// acceleration each is predicted with); also takes the estimated disturbance and sets the
    /// tick's margins.
    fn filter<'b>(&mut self, input: &TickInput<'b>, shifted: &'b mut Shifted) -> TickInput<'b> {
        let u_max = self.settings.input_max();
        let last_command = input.last_command.zip_map(&u_max, |u, m| u.clamp(-m, m));
        self.dead_time.observe(
            &self.model,
            &self.rk,
            &self.disturbance,
            &input.state,
            &last_command,
        );
        let applied = self.dead_time.applied_last_period(&last_command);
        let estimate =
            self.estimator
                .update(&self.model, &self.rk, input.time_s, &input.state, &applied);
        self.disturbance = self.estimator.disturbance();
        let samples = self.dead_time.samples();
        self.margin.update(
            &Observation {
                model: &self.model,
                rk: &self.rk,
                time_s: input.time_s,
                estimate: &estimate,
                disturbance: &self.disturbance,
                applied: &applied,
                position_std: self.estimator.position_std(),
                fixed: self.settings.safety_margin_m,
                dead_time_samples: samples,
                obstacles: input.obstacles,
            },
            &mut shifted.obstacles,
        );
        if samples == 0 {
            return TickInput {
                state: estimate,
                last_command,
                obstacles: &shifted.obstacles,
                ..*input
            };
        }
        // Posed after the dead time: from where the commands in flight take the vehicle, the
        // reference `samples` later, the obstacles predicted from their own time stamps.
        let state = self
            .dead_time
            .carry(&self.model, &self.rk, &self.disturbance, &estimate);
        shifted.pose_after(input.reference, samples);
        TickInput {
            time_s: input.time_s + samples as f64 * self.settings.sample_time_s,
            state,
            last_command,
            reference: &shifted.reference,
            obstacles: &shifted.obstacles,
            paths: input.paths,
        }
    }

    /// Gives every slot afresh along the guess (a new start: the warm start, or another side)
    /// and sets the slacks that meet the rows there.
    fn slots_afresh(&mut self) {
        self.obstacles.clear();
        self.choose_obstacles();
        self.obstacles
            .initial_slacks(&self.guess.x, &mut self.guess.s);
    }

    /// Gives the obstacle slots at the current iterate; true when the set changed.
    fn choose_obstacles(&mut self) -> bool {
        let margin = &self.margin;
        let r_safe = self.settings.safety_radius_m;
        self.obstacles.choose(&self.spheres, &self.guess.x, |o, k| {
            margin.required_sphere(o, r_safe, k)
        })
    }

    /// Linearises the dynamics and the obstacle rows at the current iterate; returns the
    /// largest dynamics defect.
    fn linearise(&mut self) -> f64 {
        let defect = transcription::linearise_dynamics(
            &mut self.qp,
            &self.model,
            &self.rk,
            &self.disturbance,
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
                disturbance: &self.disturbance,
                qp: &self.qp,
                obstacles: &self.obstacles,
            };
            let alpha =
                globalisation::line_search(&merit, &self.sol, &mut self.guess, &mut self.trial);
            telemetry.min_step = telemetry.min_step.min(alpha);
            self.previous.keep(&mut self.qp);
            let slots_changed = self.choose_obstacles();
            if slots_changed {
                self.obstacles
                    .refresh_slacks(&self.guess.x, &mut self.guess.s);
                telemetry.obstacles_considered = self.obstacles.len() as u32;
            }
            let defect = self.linearise();
            let residuals = Residuals {
                primal: defect
                    .max(
                        self.obstacles
                            .shortfall_beyond_slack(&self.guess.x, &self.guess.s),
                    )
                    .max(self.obstacles.unslotted_shortfall()),
                dual: self
                    .previous
                    .dual_residual(&self.qp, &self.sol, &self.obstacles),
            };
            telemetry.primal_residual = residuals.primal;
            telemetry.dual_residual = residuals.dual;
            if convergence::converged(alpha, residuals, slots_changed, &self.sol, &self.settings) {
                telemetry.outcome = TickOutcome::Converged;
                break;
            }
        }
        have_iterate
    }
}

const _: () = assert!(NX == 8);
