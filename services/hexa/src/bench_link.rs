//! `hexa bench-link`: what the MAVLink vehicle link adds to the control loop, measured side by
//! side with the iceoryx2-only loop on the same scenario and machine.
//!
//! Each round flies the scenario twice with `hexa run` (real time): once over the bus alone
//! (the plant's state → controller → command back at the plant) and once through MAVLink
//! (`--vehicle-link mavlink`: `LOCAL_POSITION_NED` at the simulated PX4 → vehicle-link →
//! controller → vehicle-link → the setpoint back at the PX4). The order alternates between
//! rounds so a slow minute of the machine does not always fall on one side. Both latencies
//! include the same NMPC solve; their difference is the link's. The tails are the machine's
//! (`hexa bench-transport --probe-only`): compare the p50s.

use anyhow::{Context, bail};
use std::path::PathBuf;
use std::process::{Command, ExitCode};

/// `hexa bench-link`.
#[derive(Debug, clap::Args)]
pub struct BenchLinkArgs {
    /// Scenario flown (real time).
    #[arg(long, default_value = "deploy/scenarios/paper-sim.toml")]
    pub scenario: PathBuf,
    /// Rounds (each flies the scenario once per path).
    #[arg(long, default_value_t = 1)]
    pub rounds: usize,
    /// Real-time speed-up factor of both runs.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
}

/// One run's figures.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Figures {
    /// Control-loop latency p50 \[ms\].
    pub p50_ms: f64,
    /// Control-loop latency p99 \[ms\].
    pub p99_ms: f64,
    /// Commands the latency was measured on.
    pub commands: u64,
    /// Position rmse \[m\].
    pub rmse_m: f64,
    /// Substeps inside a safety sphere.
    pub violations: u64,
}

/// The figures of `hexa run --json`'s file.
pub(crate) fn read_figures(json: &std::path::Path) -> anyhow::Result<Figures> {
    let m: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(json).with_context(|| format!("reading {}", json.display()))?,
    )?;
    let lat = &m["control_loop_latency_ms"];
    let num = |v: &serde_json::Value, what: &str| {
        v.as_f64()
            .with_context(|| format!("{what} missing from the metrics"))
    };
    Ok(Figures {
        p50_ms: num(&lat["p50"], "control_loop_latency_ms.p50")?,
        p99_ms: num(&lat["p99"], "control_loop_latency_ms.p99")?,
        commands: lat["commands"].as_u64().unwrap_or(0),
        rmse_m: num(&m["rmse_pos_m"], "rmse_pos_m")?,
        violations: m["safety_violations"].as_u64().unwrap_or(0),
    })
}

fn fly(scenario: &PathBuf, speed: f64, mavlink: bool) -> anyhow::Result<Figures> {
    let dir = std::env::temp_dir().join(format!(
        "hexa-bench-link-{}-{}",
        std::process::id(),
        if mavlink { "mavlink" } else { "bus" }
    ));
    let json = dir.join("metrics.json");
    let mut cmd = Command::new(std::env::current_exe()?);
    cmd.arg("run")
        .arg(scenario)
        .args(["--quiet", "--no-report", "--speed", &speed.to_string()])
        .arg("--out")
        .arg(&dir)
        .arg("--json")
        .arg(&json);
    if mavlink {
        cmd.args(["--vehicle-link", "mavlink"]);
    }
    let out = cmd.output().context("running hexa run")?;
    if !out.status.success() {
        bail!(
            "hexa run{} failed:\n{}",
            if mavlink {
                " --vehicle-link mavlink"
            } else {
                ""
            },
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let figures = read_figures(&json);
    let _ = std::fs::remove_dir_all(&dir);
    figures
}

/// The median of `v` (sorted in place).
pub(crate) fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Runs the benchmark.
pub fn run(a: &BenchLinkArgs) -> anyhow::Result<ExitCode> {
    if a.rounds == 0 {
        bail!("--rounds must be at least 1");
    }
    let mut bus = Vec::new();
    let mut link = Vec::new();
    for round in 0..a.rounds {
        for mavlink in if round % 2 == 0 {
            [false, true]
        } else {
            [true, false]
        } {
            eprintln!(
                "bench-link: round {}/{}: {} …",
                round + 1,
                a.rounds,
                if mavlink {
                    "through MAVLink"
                } else {
                    "bus only"
                }
            );
            let f = fly(&a.scenario, a.speed, mavlink)?;
            println!(
                "round {:>2}  {:<13} loop latency p50 {:>7.3} ms  p99 {:>7.3} ms  ({} commands)  rmse {:.4} m  violations {}",
                round + 1,
                if mavlink { "mavlink" } else { "iceoryx2" },
                f.p50_ms,
                f.p99_ms,
                f.commands,
                f.rmse_m,
                f.violations
            );
            if mavlink {
                link.push(f);
            } else {
                bus.push(f);
            }
        }
    }
    let mut p50_bus: Vec<f64> = bus.iter().map(|f| f.p50_ms).collect();
    let mut p50_link: Vec<f64> = link.iter().map(|f| f.p50_ms).collect();
    let (b, l) = (median(&mut p50_bus), median(&mut p50_link));
    println!(
        "median p50: iceoryx2 {b:.3} ms, through MAVLink {l:.3} ms: the link adds {:.3} ms ({:.2}×)",
        l - b,
        l / b
    );
    Ok(ExitCode::SUCCESS)
}
