//! `hexa bench-control`: the controller flown on many random scenarios (lockstep, one run per
//! seed, spread over the cores), and the distribution of what matters: runs with any
//! violation, clearance, tracking, tick time. With `--reference ipopt` a peer controller flies
//! every seed too, on the same plant, noise and obstacles, and the two are compared per seed;
//! the peer poses the paper's horizon unless `--reference-horizon` says otherwise.

use crate::reference::ReferenceKind;
use crate::scenario_cmd::{RandomOptions, parse_seeds};
use anyhow::Context;
use hexa_nmpc::NmpcSettings;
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
    /// Fly a peer controller on every seed as well and compare them per seed (the ratio is
    /// hexa's rmse over the peer's).
    #[arg(long, value_enum)]
    pub reference: Option<ReferenceKind>,
    /// The Python interpreter for `--reference ipopt` (it needs CasADi:
    /// `python3 -m pip install casadi`).
    #[arg(long, default_value = "python3")]
    pub python: PathBuf,
    /// The peer's horizon `N` (default: the paper's, 20; hexa flies its own settings').
    #[arg(long, default_value_t = hexa_nmpc::PAPER_HORIZON, value_parser = parse_horizon)]
    pub reference_horizon: usize,
    /// NMPC settings for hexa on every seed instead of the defaults: a TOML file with the
    /// keys of a scenario's `[controller.nmpc]` table (absent keys keep their defaults).
    #[arg(long, value_name = "FILE")]
    pub nmpc: Option<PathBuf>,
}

/// One seed's runs.
#[derive(Debug, Clone, Serialize)]
pub struct SeedRun {
    /// The seed.
    pub seed: u64,
    /// hexa's flight.
    #[serde(flatten)]
    pub hexa: Flight,
    /// The peer's flight, with `--reference`.
    pub reference: Option<Flight>,
}

/// One controller's flight of one seed.
#[derive(Debug, Clone, Serialize)]
pub struct Flight {
    /// RMS position error after the first encounter time \[m\].
    pub rmse_m: f64,
    /// Smallest distance to an obstacle's surface \[m\].
    pub min_clearance_m: Option<f64>,
    /// Plant substeps inside `r_safe` of an obstacle.
    pub violations: u64,
    /// Tick times \[ms\].
    pub tick_ms: SolveTimes,
}

/// The distribution over the seeds, hexa's and (with `--reference`) the peer's, side by side.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// hexa's flights.
    pub hexa: Distribution,
    /// The peer's flights.
    pub reference: Option<Comparison>,
}

/// The peer's distribution and the per-seed comparison.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    /// The peer.
    pub controller: &'static str,
    /// Its flights.
    pub distribution: Distribution,
    /// Median over the seeds of hexa's rmse / the peer's.
    pub rmse_ratio_median: f64,
    /// 90th percentile of that ratio.
    pub rmse_ratio_p90: f64,
    /// Seeds where hexa's rmse is at most the peer's.
    pub seeds_hexa_not_worse: usize,
}

/// One controller's figures over the seeds.
#[derive(Debug, Clone, Serialize)]
pub struct Distribution {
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
    // Refuse a bad request or settings file before any run starts.
    args.options.request(seeds[0])?;
    let nmpc = args.nmpc.as_deref().map(read_nmpc).transpose()?;
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .clamp(1, seeds.len());
    let next = AtomicU64::new(0);
    let done = AtomicU64::new(0);
    let results: Mutex<Vec<SeedResult>> = Mutex::new(Vec::with_capacity(seeds.len()));
    let failure: Mutex<Option<anyhow::Error>> = Mutex::new(None);
    eprintln!(
        "bench-control: {} seeds, {} at a time, {} obstacles ({} moving), noise {:?}{}{}",
        seeds.len(),
        jobs,
        args.options.obstacles,
        args.options.moving,
        args.options.noise,
        if args.options.mismatch {
            ", mismatched plant"
        } else {
            ""
        },
        args.reference.map_or_else(String::new, |r| format!(
            ", beside {} (its horizon N = {})",
            r.label(),
            args.reference_horizon
        ))
    );
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed) as usize;
                    if i >= seeds.len() {
                        break;
                    }
                    match fly(args, &models, nmpc.as_ref(), seeds[i]) {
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
    results.sort_by_key(|r| r.run.seed);
    let mut hexa_ticks: Vec<f64> = results
        .iter()
        .flat_map(|r| r.hexa_ticks.iter().copied())
        .collect();
    let mut peer_ticks: Vec<f64> = results
        .iter()
        .flat_map(|r| r.peer_ticks.iter().copied())
        .collect();
    let runs: Vec<SeedRun> = results.into_iter().map(|r| r.run).collect();
    let summary = Summary {
        hexa: distribution(runs.iter().map(|r| &r.hexa), &mut hexa_ticks),
        reference: args
            .reference
            .map(|peer| compare(peer, &runs, &mut peer_ticks)),
    };
    print_table(&runs, args.reference);
    print_summary(&summary, jobs);
    if let Some(path) = &args.json {
        let report = Report {
            command: std::env::args().collect::<Vec<_>>().join(" "),
            summary: &summary,
            runs: &runs,
        };
        std::fs::write(path, serde_json::to_string_pretty(&report)? + "\n")
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(if summary.hexa.runs_with_violations == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(2)
    })
}

/// One seed's figures and every tick time of each controller \[ms\].
struct SeedResult {
    run: SeedRun,
    hexa_ticks: Vec<f64>,
    peer_ticks: Vec<f64>,
}

fn print_table(runs: &[SeedRun], peer: Option<ReferenceKind>) {
    let clearance = |c: Option<f64>| c.map_or_else(|| "-".to_string(), |c| format!("{c:.3}"));
    match peer {
        None => {
            println!("seed   rmse [m]  min clearance [m]  violations  tick p50 / p99 [ms]");
            for r in runs {
                let h = &r.hexa;
                println!(
                    "{:>4}   {:8.4}  {:>17}  {:>10}  {:.3} / {:.3}",
                    r.seed,
                    h.rmse_m,
                    clearance(h.min_clearance_m),
                    h.violations,
                    h.tick_ms.p50,
                    h.tick_ms.p99
                );
            }
        }
        Some(peer) => {
            let p = peer.label();
            println!(
                "seed   rmse hexa / {p} [m]  ratio   min clearance hexa / {p} [m]  violations hexa / {p}  tick p50 hexa / {p} [ms]"
            );
            for r in runs {
                let (h, o) = (&r.hexa, r.reference.as_ref().unwrap_or(&r.hexa));
                println!(
                    "{:>4}   {:7.4} / {:7.4}       {:5.3}   {:>7} / {:>7}                 {:>6} / {:>6}         {:.3} / {:.3}",
                    r.seed,
                    h.rmse_m,
                    o.rmse_m,
                    h.rmse_m / o.rmse_m,
                    clearance(h.min_clearance_m),
                    clearance(o.min_clearance_m),
                    h.violations,
                    o.violations,
                    h.tick_ms.p50,
                    o.tick_ms.p50
                );
            }
        }
    }
}

fn print_summary(summary: &Summary, jobs: usize) {
    let line = |who: &str, d: &Distribution| {
        println!(
            "{who}: {} runs, {} with violations ({} substeps); min clearance {}; rmse median {:.4} m, p90 {:.4} m, max {:.4} m; tick p50 {:.3} ms, p99 {:.3} ms (pooled, {} at a time)",
            d.runs,
            d.runs_with_violations,
            d.violations,
            d.min_clearance_m
                .map_or_else(|| "-".to_string(), |c| format!("{c:.3} m")),
            d.rmse_median_m,
            d.rmse_p90_m,
            d.rmse_max_m,
            d.tick_ms.p50,
            d.tick_ms.p99,
            jobs
        );
    };
    println!();
    line("hexa", &summary.hexa);
    if let Some(c) = &summary.reference {
        line(c.controller, &c.distribution);
        println!(
            "rmse hexa / {}: median {:.3}, p90 {:.3}; hexa not worse on {} of {} seeds",
            c.controller,
            c.rmse_ratio_median,
            c.rmse_ratio_p90,
            c.seeds_hexa_not_worse,
            c.distribution.runs
        );
    }
}

/// Flies one seed with hexa and, with `--reference`, with the peer.
fn fly(
    args: &BenchControlArgs,
    models: &std::path::Path,
    nmpc: Option<&NmpcSettings>,
    seed: u64,
) -> anyhow::Result<SeedResult> {
    let mut file = args.options.request(seed)?.generate(models);
    if let Some(nmpc) = nmpc {
        file.controller.nmpc = nmpc.clone();
    }
    let name = PathBuf::from(format!("random-{seed}.toml"));
    let scenario = Scenario::from_spec(file, &name)?;
    let result =
        hexa_sim::run_lockstep(&scenario, |_| {}).with_context(|| format!("seed {seed}"))?;
    let (hexa, hexa_ticks) = flight(&result);
    let (reference, peer_ticks) = match args.reference {
        None => (None, Vec::new()),
        Some(peer) => {
            let mut posed = scenario.clone();
            posed.spec.controller.nmpc.horizon = args.reference_horizon;
            let mut controller = peer
                .spawn(&args.python, &posed)
                .with_context(|| format!("seed {seed}: starting the {} reference", peer.label()))?;
            let result = hexa_sim::run_lockstep_with(&scenario, &mut controller, |_| {})
                .with_context(|| format!("seed {seed}, {} reference", peer.label()))?;
            let (f, t) = flight(&result);
            (Some(f), t)
        }
    };
    Ok(SeedResult {
        run: SeedRun {
            seed,
            hexa,
            reference,
        },
        hexa_ticks,
        peer_ticks,
    })
}

/// `--reference-horizon`: a whole number of samples in 1..=200.
fn parse_horizon(text: &str) -> Result<usize, String> {
    match text.parse::<usize>() {
        Ok(n) if (1..=200).contains(&n) => Ok(n),
        _ => Err(format!(
            "`{text}`: the horizon is a whole number of samples in 1..=200"
        )),
    }
}

/// `--nmpc FILE`: the settings, checked, or an error naming the file and the field.
fn read_nmpc(path: &std::path::Path) -> anyhow::Result<NmpcSettings> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let settings: NmpcSettings =
        toml::from_str(&text).with_context(|| format!("{}: not NMPC settings", path.display()))?;
    settings
        .validate()
        .with_context(|| format!("{}: invalid NMPC settings", path.display()))?;
    Ok(settings)
}

/// A run's figures and its tick times \[ms\].
fn flight(result: &hexa_sim::SimResult) -> (Flight, Vec<f64>) {
    let mut ticks: Vec<f64> = result
        .ticks
        .iter()
        .filter_map(|t| t.telemetry.map(|t| t.solve_time_s * 1e3))
        .collect();
    let m = &result.metrics;
    let flight = Flight {
        rmse_m: m.rmse_pos_m,
        min_clearance_m: m.min_clearance_m,
        violations: m.safety_violations,
        tick_ms: SolveTimes::from_samples(&mut ticks.clone()),
    };
    ticks.shrink_to_fit();
    (flight, ticks)
}

/// The peer's distribution and the per-seed ratio of the rmses.
fn compare(peer: ReferenceKind, runs: &[SeedRun], ticks: &mut [f64]) -> Comparison {
    let mut ratios: Vec<f64> = runs
        .iter()
        .filter_map(|r| r.reference.as_ref().map(|o| r.hexa.rmse_m / o.rmse_m))
        .collect();
    ratios.sort_by(f64::total_cmp);
    Comparison {
        controller: peer.label(),
        distribution: distribution(runs.iter().filter_map(|r| r.reference.as_ref()), ticks),
        rmse_ratio_median: nearest_rank(&ratios, 0.5),
        rmse_ratio_p90: nearest_rank(&ratios, 0.9),
        seeds_hexa_not_worse: runs
            .iter()
            .filter(|r| {
                r.reference
                    .as_ref()
                    .is_some_and(|o| r.hexa.rmse_m <= o.rmse_m)
            })
            .count(),
    }
}

/// The nearest-rank `q` quantile of `sorted` (NaN when empty).
fn nearest_rank(sorted: &[f64], q: f64) -> f64 {
    let i = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len().max(1)) - 1;
    sorted.get(i).copied().unwrap_or(f64::NAN)
}

/// The distribution of `flights` (`ticks`: every tick time, sorted in place).
fn distribution<'a>(flights: impl Iterator<Item = &'a Flight>, ticks: &mut [f64]) -> Distribution {
    let flights: Vec<&Flight> = flights.collect();
    let mut rmse: Vec<f64> = flights.iter().map(|r| r.rmse_m).collect();
    rmse.sort_by(f64::total_cmp);
    Distribution {
        runs: flights.len(),
        runs_with_violations: flights.iter().filter(|r| r.violations > 0).count(),
        violations: flights.iter().map(|r| r.violations).sum(),
        min_clearance_m: flights
            .iter()
            .filter_map(|r| r.min_clearance_m)
            .min_by(f64::total_cmp),
        rmse_median_m: nearest_rank(&rmse, 0.5),
        rmse_p90_m: nearest_rank(&rmse, 0.9),
        rmse_max_m: rmse.last().copied().unwrap_or(f64::NAN),
        tick_ms: SolveTimes::from_samples(ticks),
    }
}
