//! `hexa bench-solve`: hexa's OCP solver against IPOPT on many random instances of the same
//! problem. Each instance ([`solve_instances`](crate::solve_instances)) is solved by
//! `hexa solve` (to convergence, with its sides), then by IPOPT (CasADi, in the reference's
//! Python process) from several starts on exactly the rows `hexa solve` reports — the same
//! costs, bounds, rate limits and per-stage required distances — and hexa's inputs are
//! evaluated on IPOPT's side of the fence. What it checks is the solver's claim: a plan
//! reported `converged` is a local optimum (IPOPT started from it finds nothing cheaper by
//! more than 1e-4 relative) and is not inside a sphere when IPOPT finds a plan that is not;
//! and how often it is another, worse local optimum than the best IPOPT finds from any start
//! (the side of an obstacle). Both solve the rows at the samples (the chord term is off in
//! hexa for this comparison: it tightens hexa's rows, a problem IPOPT is not given).

use crate::reference::ipopt_reference_script;
use crate::solve_cmd::{Answer, SolveArgs, solve};
use crate::solve_instances::{InstanceKind, instance};
use anyhow::{Context, bail};
use hexa_model::ModelFile;
use hexa_nmpc::TickOutcome;
use serde::{Deserialize, Serialize};
use std::io::{BufRead, BufReader, Write};
use std::path::PathBuf;
use std::process::{Command, ExitCode, Stdio};

/// Relative cost gap above which a `converged` plan counts as short of the optimum.
pub const COST_TOLERANCE: f64 = 1e-4;
/// Shortfall \[m\] above which a plan is inside a sphere (one row's required distance).
pub const SHORTFALL_TOLERANCE: f64 = 1e-4;

/// `hexa bench-solve`.
#[derive(Debug, clap::Args)]
pub struct BenchSolveArgs {
    /// Instance seeds `A..B` (B excluded); the kinds cycle with the seed.
    #[arg(long, default_value = "0..200", value_parser = crate::scenario_cmd::parse_seeds)]
    pub seeds: std::ops::Range<u64>,
    /// SQP iteration limit for "to convergence" (per side tried).
    #[arg(long, default_value_t = 100)]
    pub max_iterations: usize,
    /// Other sides of the nearest obstacle hexa tries (0..=3).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u8).range(0..=3))]
    pub sides: u8,
    /// hexa's primal and dual tolerance of "converged".
    #[arg(long, default_value_t = 1e-6)]
    pub tolerance: f64,
    /// Folder of the model files.
    #[arg(long, value_name = "DIR", default_value = "deploy/models")]
    pub models: PathBuf,
    /// The Python interpreter (it needs CasADi: `python3 -m pip install casadi`).
    #[arg(long, default_value = "python3")]
    pub python: PathBuf,
    /// Write every instance's figures and the summary as JSON.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Also write each instance as a problem file `DIR/instance-SEED.json` (`hexa solve`
    /// reads it; its model path is the --models folder's file).
    #[arg(long, value_name = "DIR")]
    pub write_instances: Option<PathBuf>,
}

/// One instance, both solvers.
#[derive(Debug, Clone, Serialize)]
pub struct InstanceRun {
    /// The seed.
    pub seed: u64,
    /// What it tries.
    pub kind: InstanceKind,
    /// The model file.
    pub model: String,
    /// hexa's status.
    pub status: TickOutcome,
    /// hexa's SQP iterations.
    pub sqp_iterations: u32,
    /// hexa's own figure for its plan's cost.
    pub hexa_cost_reported: f64,
    /// hexa's inputs evaluated by the reference (the same objective, rolled out in CasADi).
    pub hexa_cost: f64,
    /// hexa's plan's largest shortfall \[m\].
    pub hexa_shortfall_m: f64,
    /// The best IPOPT start's cost (`None` when no start converged).
    pub ipopt_cost: Option<f64>,
    /// Its largest shortfall \[m\].
    pub ipopt_shortfall_m: Option<f64>,
    /// Which start gave it.
    pub ipopt_start: Option<String>,
    /// `(hexa − ipopt) / max(|ipopt|, 1e-9)` against the best start.
    pub relative_gap: Option<f64>,
    /// IPOPT's cost started from hexa's plan (`None` when it did not converge).
    pub ipopt_from_hexa_cost: Option<f64>,
    /// `(hexa − that) / max(|that|, 1e-9)`: above 1e-4, hexa's plan was not a local optimum.
    pub local_gap: Option<f64>,
    /// hexa's solve time \[ms\].
    pub hexa_solve_ms: f64,
}

#[derive(Deserialize)]
struct Evaluated {
    cost: f64,
    shortfall: f64,
}

#[derive(Deserialize)]
struct Best {
    start: String,
    cost: f64,
    shortfall: f64,
}

#[derive(Deserialize)]
struct StartResult {
    start: String,
    cost: Option<f64>,
}

#[derive(Deserialize)]
struct InstanceReply {
    candidate: Option<Evaluated>,
    best: Option<Best>,
    #[serde(default)]
    starts: Vec<StartResult>,
    error: Option<String>,
}

/// The verdicts over every instance.
#[derive(Debug, Clone, Serialize)]
pub struct BenchSolveSummary {
    /// Instances solved.
    pub instances: usize,
    /// Of them, reported `converged` by hexa.
    pub converged: usize,
    /// `converged` plans that are not a local optimum: IPOPT started from them finds a cost
    /// lower by more than [`COST_TOLERANCE`] relative (seeds).
    pub converged_not_at_local_optimum: Vec<u64>,
    /// `converged` plans above IPOPT's best start by more than [`COST_TOLERANCE`]: another
    /// local optimum, on a worse side (seeds).
    pub converged_above_best: Vec<u64>,
    /// `converged` plans inside a sphere while IPOPT found one outside every sphere (seeds).
    pub converged_inside_when_free_exists: Vec<u64>,
    /// Plans cheaper than every IPOPT start by more than the tolerance (seeds).
    pub hexa_below_ipopt: Vec<u64>,
    /// Largest relative difference between hexa's cost figure and the reference's evaluation
    /// of the same inputs (the two sides state the same problem).
    pub cost_agreement: f64,
    /// Instances where no IPOPT start converged.
    pub ipopt_failed: usize,
}

/// Runs `hexa bench-solve`.
pub fn run(args: &BenchSolveArgs) -> anyhow::Result<ExitCode> {
    if !args.models.is_dir() {
        bail!(
            "--models {}: no such folder (run from the repository, or name it)",
            args.models.display()
        );
    }
    let mut child = Command::new(&args.python)
        .arg(ipopt_reference_script().context("writing the IPOPT reference's script")?)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .with_context(|| format!("starting {}", args.python.display()))?;
    let mut stdin = child.stdin.take().context("the reference's stdin")?;
    let mut stdout = BufReader::new(child.stdout.take().context("the reference's stdout")?);
    let solve_args = SolveArgs {
        problem: PathBuf::new(),
        max_iterations: args.max_iterations,
        sides: args.sides,
        tolerance: Some(args.tolerance),
    };
    let seeds: Vec<u64> = args.seeds.clone().collect();
    let mut runs = Vec::with_capacity(seeds.len());
    let mut line = String::new();
    eprintln!(
        "bench-solve: {} instances, hexa (sides {}, tolerance {:.0e}) against IPOPT from several starts",
        seeds.len(),
        args.sides,
        args.tolerance
    );
    for (done, &seed) in seeds.iter().enumerate() {
        let (kind, problem) = instance(seed);
        if let Some(dir) = &args.write_instances {
            let mut file = problem.clone();
            file.model = std::path::absolute(args.models.join(&problem.model))?;
            let path = dir.join(format!("instance-{seed}.json"));
            std::fs::create_dir_all(dir)
                .and_then(|()| std::fs::write(&path, serde_json::to_string_pretty(&file)? + "\n"))
                .with_context(|| format!("writing {}", path.display()))?;
        }
        let answer: Answer = solve(&problem, &args.models, &solve_args)
            .with_context(|| format!("instance {seed} ({kind:?})"))?;
        let model = ModelFile::from_model(&ModelFile::load(&args.models.join(&problem.model))?);
        let request = serde_json::json!({ "instance": {
            "model": model,
            "settings": problem.settings,
            "x0": problem.x0,
            "u_prev": problem.last_command,
            "reference": problem.reference,
            "obstacles": answer.rows.iter().map(|r| serde_json::json!({
                "centres": r.centre_m, "required": r.required_m })).collect::<Vec<_>>(),
            "candidate_u": answer.u,
        }});
        writeln!(stdin, "{request}").context("writing to the IPOPT reference")?;
        stdin.flush().context("writing to the IPOPT reference")?;
        line.clear();
        if stdout.read_line(&mut line)? == 0 {
            let status = child.wait()?;
            bail!(
                "the IPOPT reference stopped ({status}); is CasADi installed? python3 -m pip install casadi"
            );
        }
        let reply: InstanceReply = serde_json::from_str(&line)
            .with_context(|| format!("the reference's answer: {}", line.trim()))?;
        if let Some(e) = reply.error {
            bail!("the IPOPT reference refused instance {seed}: {e}");
        }
        let candidate = reply
            .candidate
            .context("the reference gave no evaluation")?;
        let relative = |c: f64| (candidate.cost - c) / c.abs().max(1e-9);
        let gap = reply.best.as_ref().map(|b| relative(b.cost));
        let from_hexa = reply
            .starts
            .iter()
            .find(|s| s.start == "candidate")
            .and_then(|s| s.cost);
        runs.push(InstanceRun {
            seed,
            kind,
            model: problem.model.display().to_string(),
            status: answer.status,
            sqp_iterations: answer.sqp_iterations,
            hexa_cost_reported: answer.cost,
            hexa_cost: candidate.cost,
            hexa_shortfall_m: candidate.shortfall,
            ipopt_cost: reply.best.as_ref().map(|b| b.cost),
            ipopt_shortfall_m: reply.best.as_ref().map(|b| b.shortfall),
            ipopt_start: reply.best.map(|b| b.start),
            relative_gap: gap,
            ipopt_from_hexa_cost: from_hexa,
            local_gap: from_hexa.map(relative),
            hexa_solve_ms: answer.solve_time_ms,
        });
        eprint!("\r  {} / {} instances", done + 1, seeds.len());
        let _ = std::io::stderr().flush();
    }
    eprintln!();
    drop(stdin);
    let _ = child.wait();
    let summary = summarise(&runs);
    print_runs(&runs);
    print_summary(&summary);
    if let Some(path) = &args.json {
        let report = serde_json::json!({
            "command": std::env::args().collect::<Vec<_>>().join(" "),
            "summary": summary,
            "instances": runs,
        });
        std::fs::write(path, serde_json::to_string_pretty(&report)? + "\n")
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(
        if summary.converged_not_at_local_optimum.is_empty()
            && summary.converged_inside_when_free_exists.is_empty()
        {
            ExitCode::SUCCESS
        } else {
            ExitCode::from(2)
        },
    )
}

fn summarise(runs: &[InstanceRun]) -> BenchSolveSummary {
    let converged = |r: &&InstanceRun| r.status == TickOutcome::Converged;
    BenchSolveSummary {
        instances: runs.len(),
        converged: runs.iter().filter(converged).count(),
        converged_not_at_local_optimum: runs
            .iter()
            .filter(converged)
            .filter(|r| r.local_gap.is_some_and(|g| g > COST_TOLERANCE))
            .map(|r| r.seed)
            .collect(),
        converged_above_best: runs
            .iter()
            .filter(converged)
            .filter(|r| r.relative_gap.is_some_and(|g| g > COST_TOLERANCE))
            .map(|r| r.seed)
            .collect(),
        converged_inside_when_free_exists: runs
            .iter()
            .filter(converged)
            .filter(|r| {
                r.hexa_shortfall_m > SHORTFALL_TOLERANCE
                    && r.ipopt_shortfall_m.is_some_and(|s| s <= 1e-6)
            })
            .map(|r| r.seed)
            .collect(),
        hexa_below_ipopt: runs
            .iter()
            .filter(|r| r.relative_gap.is_some_and(|g| g < -COST_TOLERANCE))
            .map(|r| r.seed)
            .collect(),
        cost_agreement: runs
            .iter()
            .map(|r| (r.hexa_cost_reported - r.hexa_cost).abs() / r.hexa_cost.abs().max(1e-9))
            .fold(0.0, f64::max),
        ipopt_failed: runs.iter().filter(|r| r.ipopt_cost.is_none()).count(),
    }
}

fn print_runs(runs: &[InstanceRun]) {
    println!(
        "seed  kind             model           hexa status      cost hexa / ipopt      gap      shortfall hexa / ipopt [m]"
    );
    for r in runs {
        let opt = |v: Option<f64>, digits: usize| {
            v.map_or_else(|| "-".to_string(), |v| format!("{v:.digits$}"))
        };
        println!(
            "{:>4}  {:<15}  {:<14}  {:<15}  {:>9.4} / {:>9}  {:>9}  {:.4} / {}",
            r.seed,
            format!("{:?}", r.kind),
            r.model,
            format!("{:?}", r.status),
            r.hexa_cost,
            opt(r.ipopt_cost, 4),
            r.relative_gap
                .map_or_else(|| "-".to_string(), |g| format!("{g:+.1e}")),
            r.hexa_shortfall_m,
            opt(r.ipopt_shortfall_m, 4),
        );
    }
}

fn print_summary(s: &BenchSolveSummary) {
    println!(
        "\n{} instances, {} converged\n  converged but not a local optimum (IPOPT from hexa's plan lower by > {:.0e}): {} {:?}\n  converged on a worse local optimum than IPOPT's best start: {} {:?}\n  converged inside a sphere while IPOPT is outside: {} {:?}\n  hexa below every IPOPT start: {}; no IPOPT start converged: {}\n  hexa's cost figure vs the reference's evaluation of its inputs: {:.1e} relative",
        s.instances,
        s.converged,
        COST_TOLERANCE,
        s.converged_not_at_local_optimum.len(),
        s.converged_not_at_local_optimum,
        s.converged_above_best.len(),
        s.converged_above_best,
        s.converged_inside_when_free_exists.len(),
        s.converged_inside_when_free_exists,
        s.hexa_below_ipopt.len(),
        s.ipopt_failed,
        s.cost_agreement
    );
}
