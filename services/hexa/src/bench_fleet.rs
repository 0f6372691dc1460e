//! `hexa bench-fleet`: how a fleet's cost grows with its size. For each `N` it writes the
//! benchmark of `N` vehicles (`hexa scenario swap`, `crossing` or `random-fleet`, sized to
//! `N`), flies it with `hexa run` (this executable, a child process: a controller and a plant
//! per vehicle, one obstacle-gen, one logger; lockstep or real time), and reads back:
//!
//! * **solve**: every vehicle's NMPC tick wall time (its telemetry), the median of the
//!   vehicles' p50s and the largest of their p99s;
//! * **CPU**: the core-seconds of every process of the run (`getrusage` of the reaped
//!   children), per vehicle per simulated second — in real time at speed 1, the share of a core
//!   each vehicle costs;
//! * **bus**: the messages the logger recorded (every topic of every vehicle) and their bytes
//!   on the Zenoh wire (postcard), per simulated second;
//! * **latency**: the plants' control-loop latency, state published → command received (the
//!   median p50 and the largest p99 over vehicles);
//! * the least distance between two vehicles, the separation violations and the farthest
//!   vehicle from its goal.
//!
//! The last line fits each figure to `a · N^k` over the sizes flown (least squares in log–log)
//! and prints `k`: 0 flat, 1 linear, 2 quadratic.

use crate::scenario_cmd::NoiseChoice;
use anyhow::{Context, bail};
use hexa_scenario::{
    CrossingScenario, FleetOptions, RandomFleetScenario, Scenario, ScenarioFile, SwapScenario,
};
use hexa_service::Clock;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};
use std::time::Instant;

/// `hexa bench-fleet`.
#[derive(Debug, clap::Args)]
pub struct BenchFleetArgs {
    /// Fleet sizes to fly (comma separated).
    #[arg(long, value_delimiter = ',', default_value = "2,4,8,16,32")]
    pub vehicles: Vec<usize>,
    /// Clock: lockstep (as fast as it goes, deterministic) or realtime (wall clock × --speed).
    #[arg(long, value_enum, default_value_t = Clock::Lockstep)]
    pub clock: Clock,
    /// Real-time speed-up factor.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Which benchmark: the antipodal swap, two crossing streams, or a random fleet.
    #[arg(long, value_enum, default_value_t = Layout::Swap)]
    pub layout: Layout,
    /// Measurement noise: the paper's or none.
    #[arg(long, value_enum, default_value_t = NoiseChoice::Paper)]
    pub noise: NoiseChoice,
    /// Seed of the noise (and of the random fleet's layout).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Fly a plant unlike the controller's model (lag, drag, dead time, wind; see
    /// `hexa scenario swap --mismatch`).
    #[arg(long)]
    pub mismatch: bool,
    /// Folder of the model files the scenarios name.
    #[arg(long, value_name = "DIR", default_value = "deploy/models")]
    pub models: PathBuf,
    /// Where the scenarios and the runs' logs go (default: a new folder under runs/).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Write the rows as JSON to this file.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
}

/// `--layout`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Layout {
    /// `hexa scenario swap`, its radius scaled with the fleet (`SwapScenario::radius_for`).
    Swap,
    /// `hexa scenario crossing`, lanes 1.5 m apart.
    Crossing,
    /// `hexa scenario random-fleet`, in a square that holds the fleet (≥ 8 m), 3 spheres.
    Random,
}

/// One fleet size's figures.
#[derive(Debug, Clone, Serialize)]
pub struct FleetRow {
    /// Vehicles.
    pub vehicles: usize,
    /// Simulated time \[s\].
    pub simulated_s: f64,
    /// Wall time of `hexa run` \[s\].
    pub wall_s: f64,
    /// Core-seconds of every process of the run.
    pub cpu_s: f64,
    /// Core-seconds per vehicle per simulated second.
    pub cpu_per_vehicle: f64,
    /// Median over vehicles of the NMPC tick's p50 \[ms\].
    pub solve_p50_ms: f64,
    /// Largest over vehicles of the NMPC tick's p99 \[ms\].
    pub solve_p99_ms: f64,
    /// Median over vehicles of the control-loop latency's p50 \[ms\].
    pub latency_p50_ms: Option<f64>,
    /// Largest over vehicles of the control-loop latency's p99 \[ms\].
    pub latency_p99_ms: Option<f64>,
    /// Messages recorded per simulated second (every topic of every vehicle).
    pub messages_per_s: f64,
    /// Their bytes on the Zenoh wire per simulated second.
    pub wire_bytes_per_s: f64,
    /// Least distance between two vehicles' centres \[m\].
    pub least_separation_m: f64,
    /// Substeps closer than `2 r + r_safe`.
    pub separation_violations: u64,
    /// Substeps inside an obstacle's safety radius, over all vehicles.
    pub obstacle_violations: u64,
    /// The farthest any vehicle ended from its goal \[m\].
    pub farthest_from_goal_m: f64,
    /// `hexa run` exited 0.
    pub ok: bool,
}

/// The scenario file of `n` vehicles for `a`.
fn scenario_for(a: &BenchFleetArgs, n: usize, models: &Path) -> anyhow::Result<ScenarioFile> {
    let fleet = FleetOptions {
        vehicles: n,
        vehicle_radius_m: 0.2,
        paper_noise: a.noise == NoiseChoice::Paper,
        seed: a.seed,
        mismatch: a.mismatch,
    };
    let file = match a.layout {
        Layout::Swap => {
            let r = SwapScenario {
                fleet,
                radius_m: SwapScenario::radius_for(&fleet),
            };
            r.validate().map_err(anyhow::Error::msg)?;
            r.generate(models)
        }
        Layout::Crossing => {
            let spacing_m = 1.5;
            let r = CrossingScenario {
                fleet,
                spacing_m,
                length_m: CrossingScenario::length_for(&fleet, spacing_m),
            };
            r.validate().map_err(anyhow::Error::msg)?;
            r.generate(models)
        }
        Layout::Random => {
            // A third of the square's disc packing at the start spacing (the generator's
            // limit), rounded up to whole metres.
            let spacing = fleet.separation_m() + hexa_scenario::START_CLEARANCE_M;
            let area_m = ((3.0 * n as f64).sqrt() * spacing + 1.0).ceil().max(8.0);
            let r = RandomFleetScenario {
                fleet,
                area_m,
                obstacles: 3,
                obstacle_radius_m: (0.2, 0.5),
            };
            r.validate().map_err(anyhow::Error::msg)?;
            r.generate(models).map_err(anyhow::Error::msg)?
        }
    };
    Ok(file)
}

/// Core-seconds of this process's reaped children so far.
fn children_cpu_s() -> f64 {
    // SAFETY: getrusage writes one plain struct it is handed; zeroed is a valid value of it.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: a valid pointer to that struct.
    if unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut usage) } != 0 {
        return f64::NAN;
    }
    let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    secs(usage.ru_utime) + secs(usage.ru_stime)
}

fn median(v: &mut [f64]) -> f64 {
    hexa_sim::SolveTimes::from_samples(v).p50
}

/// Messages recorded in `logs` and their bytes on the Zenoh wire.
fn bus_traffic(logs: &std::collections::BTreeMap<String, hexa_log::Log>) -> (u64, u64) {
    fn add<T: hexa_msgs::Message>(msgs: &[T], count: &mut u64, bytes: &mut u64) {
        *count += msgs.len() as u64;
        *bytes += msgs
            .iter()
            .map(|m| hexa_msgs::encode(m).len() as u64)
            .sum::<u64>();
    }
    let (mut count, mut bytes) = (0, 0);
    for log in logs.values() {
        add(&log.state, &mut count, &mut bytes);
        add(&log.true_state, &mut count, &mut bytes);
        add(&log.command, &mut count, &mut bytes);
        add(&log.obstacles, &mut count, &mut bytes);
        add(&log.telemetry, &mut count, &mut bytes);
        add(&log.health, &mut count, &mut bytes);
        add(&log.plan, &mut count, &mut bytes);
    }
    (count, bytes)
}

/// Where the run of `n` vehicles goes.
fn dir_of(out: &Path, n: usize) -> PathBuf {
    out.join(format!("n{n}"))
}

/// Flies `n` vehicles and measures the run (`hexa run`'s stderr in `run.stderr` beside it).
fn fly(a: &BenchFleetArgs, n: usize, models: &Path, out: &Path) -> anyhow::Result<FleetRow> {
    let dir = dir_of(out, n);
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let file = scenario_for(a, n, models)?;
    let path = dir.join("scenario.toml");
    std::fs::write(&path, toml::to_string_pretty(&file)?)
        .with_context(|| format!("writing {}", path.display()))?;
    let scenario = Scenario::load(&path)?;
    let json = dir.join("metrics.json");
    let exe = std::env::current_exe().context("locating the hexa executable")?;
    let cpu_before = children_cpu_s();
    let started = Instant::now();
    let status = Command::new(exe)
        .arg("run")
        .arg(&path)
        .args([
            "--clock",
            &a.clock.flag_value(),
            "--speed",
            &a.speed.to_string(),
        ])
        .args(["--quiet", "--no-report", "--out"])
        .arg(dir.join("run"))
        .arg("--json")
        .arg(&json)
        .stdout(std::process::Stdio::null())
        .stderr(std::fs::File::create(dir.join("run.stderr")).context("run.stderr")?)
        .status()
        .context("starting hexa run")?;
    let wall_s = started.elapsed().as_secs_f64();
    let cpu_s = children_cpu_s() - cpu_before;
    let logs = hexa_log::read_run_logs_by_vehicle(&dir.join("run/log.mcap"))?;
    let (messages, bytes) = bus_traffic(&logs);
    let pairing = match a.clock {
        Clock::Lockstep => hexa_report::Pairing::SimulatedTime,
        Clock::Realtime => hexa_report::Pairing::WallClock { speed: a.speed },
    };
    let result = hexa_report::fleet_from_logs(&scenario, &logs, pairing);
    let simulated_s = scenario.spec.run.duration_s;
    let mut p50s: Vec<f64> = result
        .vehicles
        .iter()
        .map(|v| v.metrics.solve_ms.p50)
        .collect();
    let latencies: Vec<_> = result
        .vehicles
        .iter()
        .filter_map(|v| v.metrics.control_loop_latency_ms)
        .collect();
    let mut lat50: Vec<f64> = latencies.iter().map(|l| l.p50).collect();
    Ok(FleetRow {
        vehicles: n,
        simulated_s,
        wall_s,
        cpu_s,
        cpu_per_vehicle: cpu_s / (n as f64 * simulated_s),
        solve_p50_ms: median(&mut p50s),
        solve_p99_ms: result
            .vehicles
            .iter()
            .map(|v| v.metrics.solve_ms.p99)
            .fold(0.0, f64::max),
        latency_p50_ms: (!lat50.is_empty()).then(|| median(&mut lat50)),
        latency_p99_ms: (!latencies.is_empty())
            .then(|| latencies.iter().map(|l| l.p99).fold(0.0, f64::max)),
        messages_per_s: messages as f64 / simulated_s,
        wire_bytes_per_s: bytes as f64 / simulated_s,
        least_separation_m: result.least_separation_m,
        separation_violations: result.separation_violations,
        obstacle_violations: result
            .vehicles
            .iter()
            .map(|v| v.metrics.safety_violations)
            .sum(),
        farthest_from_goal_m: result
            .vehicles
            .iter()
            .map(|v| v.goal_error_m)
            .fold(0.0, f64::max),
        ok: status.success(),
    })
}

/// The exponent `k` of the least-squares fit `y = a · N^k` (log–log), over positive rows.
fn growth_exponent(rows: &[FleetRow], y: impl Fn(&FleetRow) -> Option<f64>) -> Option<f64> {
    let pts: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| r.ok)
        .filter_map(|r| {
            y(r).filter(|v| v.is_finite() && *v > 0.0)
                .map(|v| ((r.vehicles as f64).ln(), v.ln()))
        })
        .collect();
    if pts.len() < 2 {
        return None;
    }
    let n = pts.len() as f64;
    let (mx, my) = (
        pts.iter().map(|p| p.0).sum::<f64>() / n,
        pts.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "-".to_string(), |v| format!("{v:.digits$}"))
}

/// Runs the benchmark and prints the table.
pub fn run(a: &BenchFleetArgs) -> anyhow::Result<ExitCode> {
    if a.vehicles.is_empty() || a.vehicles.iter().any(|&n| !(2..=64).contains(&n)) {
        bail!("--vehicles {:?}: each size must be 2 to 64", a.vehicles);
    }
    if !(a.speed.is_finite() && a.speed > 0.0) {
        bail!("--speed {}: must be a positive number", a.speed);
    }
    let models = std::fs::canonicalize(&a.models).with_context(|| {
        format!(
            "--models {}: no such folder (run from the repository, or name it)",
            a.models.display()
        )
    })?;
    let out = a.out.clone().unwrap_or_else(|| {
        PathBuf::from("runs").join(format!(
            "bench-fleet-{}",
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs())
        ))
    });
    eprintln!(
        "hexa bench-fleet: {:?} layout, sizes {:?}, {:?} clock{}; runs under {}",
        a.layout,
        a.vehicles,
        a.clock,
        if a.clock == Clock::Realtime {
            format!(" at speed {}", a.speed)
        } else {
            String::new()
        },
        out.display()
    );
    println!(
        "{:>4} {:>8} {:>8} | {:>8} {:>8} | {:>9} | {:>8} {:>9} | {:>8} {:>8} | {:>7} {:>5} {:>5} {:>6}",
        "N",
        "sim s",
        "wall s",
        "solve50",
        "solve99",
        "cpu/veh",
        "msg/s",
        "kB/s wire",
        "lat50",
        "lat99",
        "least m",
        "viol",
        "obst",
        "goal m"
    );
    let mut rows = Vec::new();
    for &n in &a.vehicles {
        eprintln!("hexa bench-fleet: flying {n} vehicles …");
        let row = fly(a, n, &models, &out).with_context(|| format!("{n} vehicles"))?;
        println!(
            "{:>4} {:>8.1} {:>8.1} | {:>8.3} {:>8.3} | {:>9.4} | {:>8.0} {:>9.1} | {:>8} {:>8} | {:>7.3} {:>5} {:>5} {:>6.3}{}",
            row.vehicles,
            row.simulated_s,
            row.wall_s,
            row.solve_p50_ms,
            row.solve_p99_ms,
            row.cpu_per_vehicle,
            row.messages_per_s,
            row.wire_bytes_per_s / 1e3,
            opt(row.latency_p50_ms, 3),
            opt(row.latency_p99_ms, 3),
            row.least_separation_m,
            row.separation_violations,
            row.obstacle_violations,
            row.farthest_from_goal_m,
            if row.ok {
                String::new()
            } else {
                format!(
                    "  (hexa run failed: {})",
                    dir_of(&out, n).join("run.stderr").display()
                )
            }
        );
        rows.push(row);
    }
    println!(
        "(fits over the runs that succeeded; solve: NMPC tick ms, median p50 / largest p99 over vehicles; cpu/veh: core-seconds per vehicle per simulated second, every process of the run; msg/s, kB/s: every topic the logger recorded, per simulated second; lat: the plants' state → command ms)"
    );
    let k = |f: &dyn Fn(&FleetRow) -> Option<f64>| opt(growth_exponent(&rows, f), 2);
    println!(
        "growth with N (fit a·N^k): solve p50 k = {}, cpu per vehicle k = {}, messages k = {}, wire bytes k = {}, latency p50 k = {}",
        k(&|r| Some(r.solve_p50_ms)),
        k(&|r| Some(r.cpu_per_vehicle)),
        k(&|r| Some(r.messages_per_s)),
        k(&|r| Some(r.wire_bytes_per_s)),
        k(&|r| r.latency_p50_ms),
    );
    if let Some(path) = &a.json {
        let text = serde_json::to_string_pretty(&serde_json::json!({
            "layout": format!("{:?}", a.layout).to_lowercase(),
            "clock": a.clock.flag_value(),
            "speed": a.speed,
            "rows": rows,
        }))?;
        std::fs::write(path, text + "\n").with_context(|| format!("writing {}", path.display()))?;
    }
    let ok = rows
        .iter()
        .all(|r| r.ok && r.separation_violations == 0 && r.obstacle_violations == 0);
    Ok(if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(vehicles: usize, y: f64) -> FleetRow {
        FleetRow {
            vehicles,
            simulated_s: 1.0,
            wall_s: 1.0,
            cpu_s: 1.0,
            cpu_per_vehicle: y,
            solve_p50_ms: y,
            solve_p99_ms: y,
            latency_p50_ms: None,
            latency_p99_ms: None,
            messages_per_s: y,
            wire_bytes_per_s: y,
            least_separation_m: 1.0,
            separation_violations: 0,
            obstacle_violations: 0,
            farthest_from_goal_m: 0.0,
            ok: true,
        }
    }

    #[test]
    fn the_growth_exponent_of_a_power_law_is_its_power() {
        let rows: Vec<FleetRow> = [2usize, 4, 8, 16]
            .iter()
            .map(|&n| row(n, 3.0 * (n as f64).powi(2)))
            .collect();
        let k = growth_exponent(&rows, |r| Some(r.messages_per_s)).expect("fits");
        assert!((k - 2.0).abs() < 1e-12, "{k}");
        assert_eq!(
            growth_exponent(&rows[..1], |r| Some(r.messages_per_s)),
            None
        );
        assert_eq!(growth_exponent(&rows, |r| r.latency_p50_ms), None);
    }

    #[test]
    fn every_layout_fits_every_size_it_accepts() {
        let models = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../deploy/models");
        for layout in [Layout::Swap, Layout::Crossing, Layout::Random] {
            for (n, mismatch) in [2, 4, 8, 16, 32, 64]
                .into_iter()
                .zip([false, true].repeat(3))
            {
                let a = BenchFleetArgs {
                    vehicles: vec![n],
                    clock: Clock::Lockstep,
                    speed: 1.0,
                    layout,
                    noise: NoiseChoice::Paper,
                    seed: 0,
                    mismatch,
                    models: models.clone(),
                    out: None,
                    json: None,
                };
                let file = scenario_for(&a, n, &models)
                    .unwrap_or_else(|e| panic!("{layout:?} of {n}: {e:#}"));
                assert_eq!(file.vehicles.len(), n, "{layout:?}");
                assert_eq!(
                    file.plant.mismatch != hexa_scenario::MismatchSpec::default(),
                    mismatch,
                    "{layout:?} of {n}: the plant's mismatch"
                );
            }
        }
    }
}
