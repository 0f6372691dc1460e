//! `hexa bench-control`: the controller flown on many random scenarios (lockstep, one run per
//! seed, spread over the cores), and the distribution of what matters: runs with any
//! violation, clearance, tracking, tick time.

use crate::scenario_cmd::{RandomOptions, parse_seeds};
use anyhow::Context;
use hexa_scenario::Scenario;
use hexa_sim::SolveTimes;
use serde::Serialize;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

/// `hexa bench-control`.
#[derive(Debug, clap::Args)]
pub struct BenchControlArgs {
    /// Seeds `A..B` (B excluded), one random scenario each.
    #[arg(long, default_value = "0..100", value_parser = parse_seeds)]
    pub seeds: std::ops::Range<u64>,
    /// What the scenarios hold.
    #[command(flatten)]
    pub options: RandomOptions,
    /// Runs at once (default: one per core; use 1 for tick times free of a neighbour).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Write every run's figures and the summary as JSON.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
}

/// One seed's run.
#[derive(Debug, Clone, Serialize)]
pub struct SeedRun {
    /// The seed.
    pub seed: u64,
    /// RMS position error after the first encounter time \[m\].
    pub rmse_m: f64,
    /// Smallest distance to an obstacle's surface \[m\].
    pub min_clearance_m: Option<f64>,
    /// Plant substeps inside `r_safe` of an obstacle.
    pub violations: u64,
    /// Tick times \[ms\].
    pub tick_ms: SolveTimes,
}

/// The distribution over the seeds.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Runs flown.
    pub runs: usize,
    /// Runs with at least one violation.
    pub runs_with_violations: usize,
    /// Violating substeps over all runs.
    pub violations: u64,
    /// Smallest clearance over all runs \[m\].
    pub min_clearance_m: Option<f64>,
    /// Median rmse \[m\].
    pub rmse_median_m: f64,
    /// 90th-percentile rmse \[m\].
    pub rmse_p90_m: f64,
    /// Largest rmse \[m\].
    pub rmse_max_m: f64,
    /// Tick times pooled over every tick of every run \[ms\].
    pub tick_ms: SolveTimes,
}

/// The JSON file.
#[derive(Debug, Clone, Serialize)]
struct Report<'a> {
    command: String,
    summary: &'a Summary,
    runs: &'a [SeedRun],
}

/// Runs `hexa bench-control`.
pub fn run(args: &BenchControlArgs) -> anyhow::Result<ExitCode> {
    let models = args.options.models_dir()?;
    let seeds: Vec<u64> = args.seeds.clone().collect();
    // Refuse a bad request before any run starts.
    args.options.request(seeds[0])?;
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .clamp(1, seeds.len());
    let next = AtomicU64::new(0);
    let done = AtomicU64::new(0);
    let results: Mutex<Vec<(SeedRun, Vec<f64>)>> = Mutex::new(Vec::with_capacity(seeds.len()));
    let failure: Mutex<Option<anyhow::Error>> = Mutex::new(None);
    eprintln!(
        "bench-control: {} seeds, {} at a time, {} obstacles ({} moving), noise {:?}{}",
        seeds.len(),
        jobs,
        args.options.obstacles,
        args.options.moving,
        args.options.noise,
        if args.options.mismatch {
            ", mismatched plant"
        } else {
            ""
        }
    );
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed) as usize;
                    if i >= seeds.len() {
                        break;
                    }
                    match fly(args, &models, seeds[i]) {
                        Ok(r) => results.lock().unwrap_or_else(|e| e.into_inner()).push(r),
                        Err(e) => {
                            *failure.lock().unwrap_or_else(|e| e.into_inner()) = Some(e);
                            break;
                        }
                    }
                    let n = done.fetch_add(1, Ordering::Relaxed) + 1;
                    eprint!("\r  {n} / {} runs", seeds.len());
                    let _ = std::io::stderr().flush();
                }
            });
        }
    });
    eprintln!();
    if let Some(e) = failure.into_inner().unwrap_or_else(|e| e.into_inner()) {
        return Err(e);
    }
    let mut results = results.into_inner().unwrap_or_else(|e| e.into_inner());
    results.sort_by_key(|(r, _)| r.seed);
    let mut ticks: Vec<f64> = results
        .iter()
        .flat_map(|(_, t)| t.iter().copied())
        .collect();
    let runs: Vec<SeedRun> = results.into_iter().map(|(r, _)| r).collect();
    let summary = summarise(&runs, &mut ticks);
    println!("seed   rmse [m]  min clearance [m]  violations  tick p50 / p99 [ms]");
    for r in &runs {
        println!(
            "{:>4}   {:8.4}  {:>17}  {:>10}  {:.3} / {:.3}",
            r.seed,
            r.rmse_m,
            r.min_clearance_m
                .map_or_else(|| "-".to_string(), |c| format!("{c:.3}")),
            r.violations,
            r.tick_ms.p50,
            r.tick_ms.p99
        );
    }
    println!(
        "\n{} runs: {} with violations ({} substeps); min clearance {}; rmse median {:.4} m, p90 {:.4} m, max {:.4} m; tick p50 {:.3} ms, p99 {:.3} ms (pooled, {} at a time)",
        summary.runs,
        summary.runs_with_violations,
        summary.violations,
        summary
            .min_clearance_m
            .map_or_else(|| "-".to_string(), |c| format!("{c:.3} m")),
        summary.rmse_median_m,
        summary.rmse_p90_m,
        summary.rmse_max_m,
        summary.tick_ms.p50,
        summary.tick_ms.p99,
        jobs
    );
    if let Some(path) = &args.json {
        let report = Report {
            command: std::env::args().collect::<Vec<_>>().join(" "),
            summary: &summary,
            runs: &runs,
        };
        std::fs::write(path, serde_json::to_string_pretty(&report)? + "\n")
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(if summary.runs_with_violations == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(2)
    })
}

/// Flies one seed; returns its figures and its tick times \[ms\].
fn fly(
    args: &BenchControlArgs,
    models: &std::path::Path,
    seed: u64,
) -> anyhow::Result<(SeedRun, Vec<f64>)> {
    let file = args.options.request(seed)?.generate(models);
    let name = PathBuf::from(format!("random-{seed}.toml"));
    let scenario = Scenario::from_spec(file, &name)?;
    let result =
        hexa_sim::run_lockstep(&scenario, |_| {}).with_context(|| format!("seed {seed}"))?;
    let mut ticks: Vec<f64> = result
        .ticks
        .iter()
        .filter_map(|t| t.telemetry.map(|t| t.solve_time_s * 1e3))
        .collect();
    let m = &result.metrics;
    let run = SeedRun {
        seed,
        rmse_m: m.rmse_pos_m,
        min_clearance_m: m.min_clearance_m,
        violations: m.safety_violations,
        tick_ms: SolveTimes::from_samples(&mut ticks.clone()),
    };
    ticks.shrink_to_fit();
    Ok((run, ticks))
}

/// The distribution of `runs` (`ticks`: every tick time, sorted in place).
fn summarise(runs: &[SeedRun], ticks: &mut [f64]) -> Summary {
    let mut rmse: Vec<f64> = runs.iter().map(|r| r.rmse_m).collect();
    rmse.sort_by(f64::total_cmp);
    let rank = |q: f64| {
        rmse.get(((q * rmse.len() as f64).ceil() as usize).clamp(1, rmse.len().max(1)) - 1)
            .copied()
            .unwrap_or(f64::NAN)
    };
    Summary {
        runs: runs.len(),
        runs_with_violations: runs.iter().filter(|r| r.violations > 0).count(),
        violations: runs.iter().map(|r| r.violations).sum(),
        min_clearance_m: runs
            .iter()
            .filter_map(|r| r.min_clearance_m)
            .min_by(f64::total_cmp),
        rmse_median_m: rank(0.5),
        rmse_p90_m: rank(0.9),
        rmse_max_m: rmse.last().copied().unwrap_or(f64::NAN),
        tick_ms: SolveTimes::from_samples(ticks),
    }
}
