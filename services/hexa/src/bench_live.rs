//! `hexa bench-live`: what the live viewer costs the control loop, measured side by side.
//!
//! Each round flies the scenario twice with `hexa run` (real time): once without the viewer
//! and once with `--live` and `--clients` Foxglove WebSocket clients subscribed to every
//! channel, `--stalled` of which never read (their queues fill and the server drops their
//! oldest messages). The order alternates between rounds. The figure is the control-loop
//! latency (state published → command received by the plant) of the two runs; the tails are
//! the machine's (`hexa bench-transport --probe-only`): compare the p50s.

use crate::bench_link::{Figures, median, read_figures};
use crate::live_client::LiveClient;
use anyhow::{Context, bail};
use std::collections::BTreeMap;
use std::io::BufRead;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// `hexa bench-live`.
#[derive(Debug, clap::Args)]
pub struct BenchLiveArgs {
    /// Scenario flown (real time).
    #[arg(long, default_value = "deploy/scenarios/paper-sim.toml")]
    pub scenario: PathBuf,
    /// Rounds (each flies the scenario once without and once with the viewer).
    #[arg(long, default_value_t = 1)]
    pub rounds: usize,
    /// Real-time speed-up factor of both runs.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// WebSocket clients connected to the viewer, each subscribed to every channel.
    #[arg(long, default_value_t = 3)]
    pub clients: usize,
    /// Of them, clients that never read.
    #[arg(long, default_value_t = 1)]
    pub stalled: usize,
}

/// What one reading client received.
#[derive(Debug, Default, Clone)]
pub struct Received {
    /// Messages per topic.
    pub per_topic: BTreeMap<String, u64>,
}

/// Connects a client to `url`, subscribes to every channel and, unless `stalled`, reads until
/// `stop` (a stalled client holds its connection and never reads).
pub fn watch(url: &str, stalled: bool, stop: &AtomicBool) -> anyhow::Result<Received> {
    let mut client = LiveClient::connect(url, Duration::from_secs(10))?;
    let topics: Vec<String> = client.channels().keys().cloned().collect();
    let topics: Vec<&str> = topics.iter().map(String::as_str).collect();
    client.subscribe(&topics)?;
    let mut got = Received::default();
    while !stop.load(Ordering::Relaxed) {
        if stalled {
            std::thread::sleep(Duration::from_millis(50));
            continue;
        }
        match client.next(Duration::from_millis(100)) {
            Ok(Some(m)) => *got.per_topic.entry(m.topic).or_insert(0) += 1,
            Ok(None) => {}
            // The run ended and the server closed.
            Err(_) => break,
        }
    }
    Ok(got)
}

/// Flies `scenario` once; with `clients`, through `--live` with that many clients watching.
fn fly(
    scenario: &Path,
    speed: f64,
    clients: Option<(usize, usize)>,
) -> anyhow::Result<(Figures, Vec<Received>)> {
    let tag = if clients.is_some() { "live" } else { "plain" };
    let dir = std::env::temp_dir().join(format!("hexa-bench-live-{}-{tag}", std::process::id()));
    let json = dir.join("metrics.json");
    let mut cmd = Command::new(std::env::current_exe()?);
    cmd.arg("run")
        .arg(scenario)
        .args(["--quiet", "--no-report", "--speed", &speed.to_string()])
        .arg("--out")
        .arg(&dir)
        .arg("--json")
        .arg(&json)
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    if clients.is_some() {
        cmd.args(["--live", "127.0.0.1:0"]);
    }
    let mut child = cmd.spawn().context("running hexa run")?;
    let stderr = child.stderr.take().context("hexa run's stderr")?;
    let (url_tx, url_rx) = std::sync::mpsc::channel();
    let reader = std::thread::spawn(move || {
        let mut text = String::new();
        for line in std::io::BufReader::new(stderr)
            .lines()
            .map_while(Result::ok)
        {
            if let Some(url) = crate::live_client::url_in(&line) {
                let _ = url_tx.send(url.to_string());
            }
            text.push_str(&line);
            text.push('\n');
        }
        text
    });
    let stop = Arc::new(AtomicBool::new(false));
    let mut watchers = Vec::new();
    if let Some((n, stalled)) = clients {
        let url = url_rx
            .recv_timeout(Duration::from_secs(60))
            .context("the viewer's address never appeared")?;
        for k in 0..n {
            let (url, stop) = (url.clone(), stop.clone());
            watchers.push(std::thread::spawn(move || watch(&url, k < stalled, &stop)));
        }
    }
    let status = child.wait()?;
    stop.store(true, Ordering::Relaxed);
    let mut received = Vec::new();
    for (k, w) in watchers.into_iter().enumerate() {
        match w.join() {
            Ok(Ok(r)) => received.push(r),
            Ok(Err(e)) => eprintln!("bench-live: client {}: {e:#}", k + 1),
            Err(_) => eprintln!("bench-live: client {} panicked", k + 1),
        }
    }
    let stderr = reader.join().unwrap_or_default();
    if !status.success() {
        bail!("hexa run ({tag}) failed:\n{stderr}");
    }
    let figures = read_figures(&json);
    let _ = std::fs::remove_dir_all(&dir);
    Ok((figures?, received))
}

/// Runs the benchmark.
pub fn run(a: &BenchLiveArgs) -> anyhow::Result<ExitCode> {
    if a.rounds == 0 {
        bail!("--rounds must be at least 1");
    }
    if a.stalled > a.clients {
        bail!("--stalled {} exceeds --clients {}", a.stalled, a.clients);
    }
    let duration = hexa_scenario::Scenario::load(&a.scenario)?
        .spec
        .run
        .duration_s;
    let (mut plain, mut live) = (Vec::new(), Vec::new());
    for round in 0..a.rounds {
        let order = if round % 2 == 0 {
            [false, true]
        } else {
            [true, false]
        };
        for with_viewer in order {
            eprintln!(
                "bench-live: round {}/{}: {} …",
                round + 1,
                a.rounds,
                if with_viewer {
                    format!(
                        "with the viewer, {} clients ({} stalled)",
                        a.clients, a.stalled
                    )
                } else {
                    "without the viewer".to_string()
                }
            );
            let clients = with_viewer.then_some((a.clients, a.stalled));
            let (f, received) = fly(&a.scenario, a.speed, clients)?;
            println!(
                "round {:>2}  {:<14} loop latency p50 {:>7.3} ms  p99 {:>7.3} ms  ({} commands)  rmse {:.4} m  violations {}",
                round + 1,
                if with_viewer {
                    "with viewer"
                } else {
                    "without viewer"
                },
                f.p50_ms,
                f.p99_ms,
                f.commands,
                f.rmse_m,
                f.violations
            );
            for (k, r) in received.iter().enumerate() {
                let rate = |topic: &str| {
                    r.per_topic
                        .iter()
                        .filter(|(t, _)| t.ends_with(topic))
                        .map(|(_, n)| *n)
                        .sum::<u64>() as f64
                        / (duration / a.speed)
                };
                let total: u64 = r.per_topic.values().sum();
                println!(
                    "          client {} received {total} messages: state {:.1}/s, scene {:.1}/s, plan {:.1}/s (wall clock)",
                    k + 1,
                    rate("/state"),
                    rate("/foxglove/scene"),
                    rate("/plan")
                );
            }
            if with_viewer {
                live.push(f);
            } else {
                plain.push(f);
            }
        }
    }
    let mut p50_plain: Vec<f64> = plain.iter().map(|f| f.p50_ms).collect();
    let mut p50_live: Vec<f64> = live.iter().map(|f| f.p50_ms).collect();
    let (p, l) = (median(&mut p50_plain), median(&mut p50_live));
    println!(
        "median p50: without the viewer {p:.3} ms, with it and {} clients ({} stalled) {l:.3} ms: {:+.1} % ({:.3}×)",
        a.clients,
        a.stalled,
        100.0 * (l / p - 1.0),
        l / p
    );
    Ok(ExitCode::SUCCESS)
}
