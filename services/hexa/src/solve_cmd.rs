//! `hexa solve`: one OCP solved to convergence, for debugging and for comparing solvers.

use anyhow::{Context, bail};
use hexa_model::{Input, ModelFile, State};
use hexa_nmpc::{Deadline, Nmpc, NmpcSettings, ObstacleEstimate, Pose, TickInput};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::process::ExitCode;

/// `hexa solve`.
#[derive(Debug, clap::Args)]
pub struct SolveArgs {
    /// Problem file (JSON): see `hexa solve --help` and deploy/problems/example.json.
    ///
    /// Keys: `model` (path to a model TOML), `x0` [8], `last_command` [4], `time_s`,
    /// `reference` (N poses [x, y, z, psi] for k = 1..N), `obstacles` ([{position, velocity,
    /// radius}]), `settings` (NMPC settings, any subset).
    pub problem: PathBuf,
    /// SQP iteration limit for "to convergence" (per side tried).
    #[arg(long, default_value_t = 100)]
    pub max_iterations: usize,
    /// Other sides of the nearest obstacle to try (0..=3), each from its own warm start; the
    /// cheapest plan is printed.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u8).range(0..=3))]
    pub sides: u8,
    /// Primal and dual tolerance of "converged" (default: the problem's settings).
    #[arg(long)]
    pub tolerance: Option<f64>,
}

/// The problem file.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Problem {
    /// Model file, relative to the problem file.
    pub model: PathBuf,
    /// Time of `x0` \[s\] (obstacle predictions start here).
    #[serde(default)]
    pub time_s: f64,
    /// Initial state.
    pub x0: [f64; 8],
    /// Last applied command (the first rate limit starts from it).
    #[serde(default)]
    pub last_command: [f64; 4],
    /// Reference poses for k = 1..N.
    pub reference: Vec<[f64; 4]>,
    /// Obstacles.
    #[serde(default)]
    pub obstacles: Vec<ObstacleEstimate>,
    /// NMPC settings (absent keys: the defaults, but an absent horizon is the reference's
    /// length; a horizon given must match it).
    #[serde(default)]
    pub settings: Option<NmpcSettings>,
}

/// The printed answer.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Answer {
    /// `converged`, `iteration-limit`, `time-limit` or `solver-failure`.
    pub status: hexa_nmpc::TickOutcome,
    /// QP backend.
    pub backend: String,
    /// SQP iterations.
    pub sqp_iterations: u32,
    /// Interior-point iterations.
    pub qp_iterations: u32,
    /// Objective of the plan.
    pub cost: f64,
    /// Largest clearance shortfall accepted (slack, or an obstacle without a slot).
    pub max_slack: f64,
    /// Other sides tried, and whether the plan is one of them.
    pub sides_tried: u32,
    /// True when the plan passes the nearest obstacle on another side than the first guess.
    pub side_switched: bool,
    /// Largest clearance shortfall of the plan \[m\].
    pub constraint_violation: f64,
    /// Nonlinear constraint residual at the last iterate.
    pub primal_residual: f64,
    /// Lagrangian gradient residual at the last iterate.
    pub dual_residual: f64,
    /// Wall time \[ms\].
    pub solve_time_ms: f64,
    /// Stage times \[s\].
    pub t: Vec<f64>,
    /// Predicted states `x₀..x_N`.
    pub x: Vec<[f64; 8]>,
    /// Inputs `u₀..u_{N−1}`.
    pub u: Vec<[f64; 4]>,
    /// The rows the plan was held to, one per obstacle of the problem (in its order): the
    /// predicted centre and the required distance at `k = 1..N`.
    pub rows: Vec<ObstacleRows>,
}

/// One obstacle's rows: `‖pₖ − cₖ‖ ≥ rₖ` at the samples (the chord term, when on, is added
/// inside the solver).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ObstacleRows {
    /// `cₖ` \[m\].
    pub centre_m: Vec<[f64; 3]>,
    /// `rₖ` \[m\].
    pub required_m: Vec<f64>,
}

/// Solves a parsed problem; `base` anchors the model path.
pub fn solve(
    problem: &Problem,
    base: &std::path::Path,
    args: &SolveArgs,
) -> anyhow::Result<Answer> {
    let model = ModelFile::load(&base.join(&problem.model))?;
    for (i, o) in problem.obstacles.iter().enumerate() {
        o.check()
            .map_err(|e| anyhow::anyhow!("obstacles[{i}].{e}"))?;
    }
    let mut settings = problem.settings.clone().unwrap_or_else(|| NmpcSettings {
        horizon: problem.reference.len(),
        ..NmpcSettings::default()
    });
    settings.max_sqp_iterations = args.max_iterations;
    settings.explore_sides = usize::from(args.sides);
    if let Some(tol) = args.tolerance {
        settings.primal_tolerance = tol;
        settings.dual_tolerance = tol;
        // The QPs at least as tight as the test they serve.
        settings.qp.tolerance = Some(settings.qp.tolerance().min(tol));
    }
    settings
        .validate()
        .map_err(|e| anyhow::anyhow!("settings.{}: {}", e.field, e.reason))?;
    if settings.horizon != problem.reference.len() {
        bail!(
            "reference: {} poses given but settings.horizon is {}",
            problem.reference.len(),
            settings.horizon
        );
    }
    let mut nmpc = Nmpc::new(model, settings.clone())?;
    let reference: Vec<Pose> = problem.reference.iter().map(|p| Pose::from(*p)).collect();
    let input = TickInput {
        time_s: problem.time_s,
        state: State::from(problem.x0),
        last_command: Input::from(problem.last_command),
        reference: &reference,
        obstacles: &problem.obstacles,
        paths: &[],
    };
    let result = nmpc
        .tick(&input, Deadline::IterationsOnly)
        .context("the problem cannot be solved")?;
    let tel = result.telemetry;
    let Some(plan) = nmpc.plan() else {
        bail!(
            "the solver failed and no plan exists (status {:?})",
            tel.outcome
        );
    };
    Ok(Answer {
        status: tel.outcome,
        backend: nmpc.backend_name().to_string(),
        sqp_iterations: tel.sqp_iterations,
        qp_iterations: tel.qp_iterations,
        cost: tel.cost,
        max_slack: tel.max_slack,
        sides_tried: tel.sides_tried,
        side_switched: tel.side_switched,
        constraint_violation: tel.constraint_violation,
        primal_residual: tel.primal_residual,
        dual_residual: tel.dual_residual,
        solve_time_ms: tel.solve_time_s * 1e3,
        t: (0..=settings.horizon)
            .map(|k| plan.t0_s + k as f64 * settings.sample_time_s)
            .collect(),
        x: plan.x.iter().map(|x| (*x).into()).collect(),
        u: plan.u.iter().map(|u| (*u).into()).collect(),
        rows: problem
            .obstacles
            .iter()
            .map(|o| ObstacleRows {
                centre_m: (1..=settings.horizon)
                    .map(|k| {
                        let t = problem.time_s + k as f64 * settings.sample_time_s;
                        o.predict(t, problem.time_s).into()
                    })
                    .collect(),
                required_m: (1..=settings.horizon)
                    .map(|k| nmpc.required_distance(o, k))
                    .collect(),
            })
            .collect(),
    })
}

/// A problem file's text: settings that name no horizon take the reference's length as theirs
/// (one pose per stage), so a file written for any horizon reads as it was meant.
pub fn parse_problem(text: &str) -> anyhow::Result<Problem> {
    let mut value: serde_json::Value = serde_json::from_str(text)?;
    let stages = value
        .get("reference")
        .and_then(serde_json::Value::as_array)
        .map(Vec::len);
    if let (Some(settings), Some(stages)) = (
        value
            .get_mut("settings")
            .and_then(serde_json::Value::as_object_mut),
        stages,
    ) {
        settings.entry("horizon").or_insert(stages.into());
    }
    Ok(serde_json::from_value(value)?)
}

/// Runs `hexa solve`.
pub fn run(args: &SolveArgs) -> anyhow::Result<ExitCode> {
    let text = std::fs::read_to_string(&args.problem)
        .with_context(|| format!("reading {}", args.problem.display()))?;
    let problem =
        parse_problem(&text).with_context(|| format!("problem file {}", args.problem.display()))?;
    let base = args.problem.parent().unwrap_or(std::path::Path::new("."));
    let answer = solve(&problem, base, args)
        .with_context(|| format!("problem file {}", args.problem.display()))?;
    println!("{}", serde_json::to_string_pretty(&answer)?);
    Ok(if answer.status == hexa_nmpc::TickOutcome::SolverFailure {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    })
}
