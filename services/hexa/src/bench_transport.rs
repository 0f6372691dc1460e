//! `hexa bench-transport`: one-way latency and delivery between two *processes* for each
//! transport path and payload, measured side by side in one run.
//!
//! Paths: iceoryx2 shared memory; Zenoh peer to peer on loopback; Zenoh through a router (our
//! own `hexa bus router`); and iceoryx2 → bridge → Zenoh → bridge → iceoryx2 across two
//! iceoryx2 domains. Latency is the subscriber's wall clock minus the publisher's stamp (one
//! host, one clock).
//!
//! Beside ours, the raw libraries (`raw-iceoryx2`, `raw-zenoh-p2p`: `hexa bus raw-echo` and
//! `raw-burst`, iceoryx2 and Zenoh called directly with opaque payloads of our messages' size)
//! in the same run, so that our API's overhead is a ratio to the library's own cost; and
//! throughput rows: a burst published back to back, the messages and bytes per second the
//! subscriber took and the share delivered.

use crate::bus_cmd::EchoSummary;
use crate::procs::{Proc, free_port};
use crate::topology::{BridgePair, Burst, Echo, Link, router_argv};
use anyhow::bail;
use hexa_msgs::TopicName;
use std::process::ExitCode;
use std::time::Duration;

/// `hexa bench-transport`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// Messages per measurement.
    #[arg(long, default_value_t = 2000)]
    pub messages: u64,
    /// Publication rate \[Hz\].
    #[arg(long, default_value_t = 1000.0)]
    pub rate: f64,
    /// Paths to measure (comma separated): iceoryx2, zenoh-p2p, zenoh-router, bridged; a
    /// `-spin` suffix makes the subscriber busy-poll instead of blocking (e.g. iceoryx2-spin).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "iceoryx2,raw-iceoryx2,iceoryx2-spin,raw-iceoryx2-spin,zenoh-p2p,raw-zenoh-p2p,zenoh-p2p-spin,raw-zenoh-p2p-spin,zenoh-router,bridged"
    )]
    pub paths: Vec<String>,
    /// Messages per throughput row (published back to back); 0 skips the throughput rows.
    #[arg(long, default_value_t = 20000)]
    pub throughput_messages: u64,
    /// Paths of the throughput rows (comma separated; as --paths, without -spin).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "iceoryx2,raw-iceoryx2,zenoh-p2p,raw-zenoh-p2p"
    )]
    pub throughput_paths: Vec<String>,
    /// Payloads (comma separated): state (VehicleState), obstacles64 (a 64-obstacle set).
    #[arg(long, value_delimiter = ',', default_value = "state,obstacles64")]
    pub payloads: Vec<String>,
    /// Seconds to probe the machine's own pauses first (one clock-reading thread per core);
    /// 0 skips the probe.
    #[arg(long, default_value_t = 3.0)]
    pub probe_s: f64,
    /// Only probe the machine (no transport rows): the floor under every latency figure here,
    /// including the services' control-loop latency.
    #[arg(long)]
    pub probe_only: bool,
}

struct Measure {
    summary: EchoSummary,
    /// How long the publisher took to publish the burst \[s\].
    publish_s: f64,
}

/// The seconds of a burst's `published N SECONDS` line.
fn publish_seconds(burst: &mut Proc) -> anyhow::Result<f64> {
    let line = burst.wait_line("published ", Duration::from_secs(30))?;
    line.split_whitespace()
        .nth(2)
        .and_then(|s| s.parse().ok())
        .ok_or_else(|| anyhow::anyhow!("unreadable burst line {line:?}"))
}

/// What one row sends: how many, how fast (0: back to back), how many left out as warm-up.
#[derive(Debug, Clone, Copy)]
struct Load {
    messages: u64,
    rate: f64,
    warmup: u64,
}

/// A payload's sizes: in shared memory (iceoryx2) and on the wire (Zenoh) \[bytes\].
fn sizes(payload: &str) -> anyhow::Result<(TopicName, usize, usize)> {
    Ok(match payload {
        "state" => (
            TopicName::State,
            std::mem::size_of::<hexa_msgs::VehicleState>(),
            hexa_msgs::encode(&sample_state()).len(),
        ),
        "obstacles64" => (
            TopicName::Obstacles,
            std::mem::size_of::<hexa_msgs::ObstacleSet>(),
            hexa_msgs::encode(&sample_obstacles()?).len(),
        ),
        other => bail!("unknown payload {other:?}"),
    })
}

fn sample_state() -> hexa_msgs::VehicleState {
    hexa_msgs::VehicleState::new(1.0, 1, [1.0; 8], hexa_msgs::StateSource::Measured)
}

fn sample_obstacles() -> anyhow::Result<hexa_msgs::ObstacleSet> {
    let obst = vec![
        hexa_msgs::Obstacle {
            radius: 0.3,
            ..Default::default()
        };
        64
    ];
    Ok(hexa_msgs::ObstacleSet::from_slice(1.0, 1, &obst)?)
}

/// A raw library's row: its echo and burst, nothing of hexa between.
fn measure_raw(
    path: &str,
    spin: bool,
    payload: &str,
    load: Load,
    id: &str,
) -> anyhow::Result<Measure> {
    use crate::raw_transport::{RawLibrary, RawLink, burst_argv, echo_argv};
    let (_, shm_bytes, wire_bytes) = sizes(payload)?;
    let (echo_link, burst_link, settle_s) = match path {
        "raw-iceoryx2" => {
            let link = RawLink {
                library: RawLibrary::Iceoryx2,
                name: format!("raw/{id}"),
                listen: Vec::new(),
                connect: Vec::new(),
                mode: "peer".into(),
                bytes: shm_bytes,
            };
            (link.clone(), link, 0.0)
        }
        "raw-zenoh-p2p" => {
            let endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
            let echo = RawLink {
                library: RawLibrary::Zenoh,
                name: format!("raw/{id}"),
                listen: vec![endpoint.clone()],
                connect: Vec::new(),
                mode: "peer".into(),
                bytes: wire_bytes,
            };
            let burst = RawLink {
                listen: Vec::new(),
                connect: vec![endpoint],
                ..echo.clone()
            };
            (echo, burst, 0.5)
        }
        other => bail!("unknown path {other:?}"),
    };
    let mut echo = Proc::spawn(
        "raw-echo",
        &echo_argv(&echo_link, load.messages, load.warmup, spin, 5.0),
    )?;
    echo.wait_line("ready", Duration::from_secs(10))?;
    let mut burst = Proc::spawn(
        "raw-burst",
        &burst_argv(&burst_link, load.messages, load.rate, settle_s),
    )?;
    let line = echo.wait_line("summary ", row_timeout(load))?;
    let summary: EchoSummary = serde_json::from_str(&line["summary ".len()..])?;
    let publish_s = publish_seconds(&mut burst)?;
    burst.wait()?;
    echo.wait()?;
    Ok(Measure { summary, publish_s })
}

/// How long a row may take.
fn row_timeout(load: Load) -> Duration {
    let publishing_s = if load.rate > 0.0 {
        load.messages as f64 / load.rate
    } else {
        load.messages as f64 * 1e-4
    };
    Duration::from_secs_f64(publishing_s + 30.0)
}

fn measure(path: &str, payload: &str, load: Load, run: usize) -> anyhow::Result<Measure> {
    let (topic, _, _) = sizes(payload)?;
    let id = format!("bench{}x{run}", std::process::id());
    let (path, spin) = match path.strip_suffix("-spin") {
        // Spin longer than the publication period: the subscriber never sleeps.
        Some(base) => (base, 1_000_000),
        None => (path, 0),
    };
    if path.starts_with("raw-") {
        return measure_raw(path, spin > 0, payload, load, &id);
    }
    let mut helpers = Vec::new();
    // (where the echo listens, where the burst publishes, how long the burst settles first)
    let (echo_link, burst_link, settle_s) = match path {
        "iceoryx2" => (Link::iceoryx(&id), Link::iceoryx(&id), 0.0),
        "zenoh-p2p" => {
            let endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
            (
                Link::ZenohListen {
                    endpoint: endpoint.clone(),
                },
                Link::ZenohConnect { endpoint },
                0.5,
            )
        }
        "zenoh-router" => {
            let endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
            let mut router = Proc::spawn("router", &router_argv(&endpoint))?;
            router.wait_line("ready", Duration::from_secs(10))?;
            helpers.push(router);
            let client = Link::ZenohClient { endpoint };
            (client.clone(), client, 0.5)
        }
        "bridged" => {
            let pair = BridgePair {
                endpoint: format!("tcp/127.0.0.1:{}", free_port()?),
                domain_a: format!("{id}a"),
                node_a: "bridge-a".into(),
                domain_b: format!("{id}b"),
                node_b: "bridge-b".into(),
                a_to_b: vec![topic],
                b_to_a: Vec::new(),
            };
            let mut b = Proc::spawn("bridge-b", &pair.argv_b())?;
            b.wait_line("ready", Duration::from_secs(10))?;
            let mut bridge_a = Proc::spawn("bridge-a", &pair.argv_a())?;
            bridge_a.wait_line("ready", Duration::from_secs(10))?;
            helpers.push(b);
            helpers.push(bridge_a);
            (
                Link::iceoryx(&pair.domain_b),
                Link::iceoryx(&pair.domain_a),
                0.3,
            )
        }
        other => bail!("unknown path {other:?}"),
    };
    let echo_args = Echo {
        count: Some(load.messages),
        idle_timeout_s: Some(5.0),
        warmup: load.warmup,
        spin_us: spin,
        ..Echo::new(topic, echo_link)
    }
    .argv();
    let burst_args = Burst::new(topic, burst_link, load.messages, load.rate)
        .settled(settle_s)
        .argv();
    let mut echo = Proc::spawn("echo", &echo_args)?;
    echo.wait_line("ready", Duration::from_secs(10))?;
    let mut burst = Proc::spawn("burst", &burst_args)?;
    let line = echo.wait_line("summary ", row_timeout(load))?;
    let summary: EchoSummary = serde_json::from_str(&line["summary ".len()..])?;
    let publish_s = publish_seconds(&mut burst)?;
    burst.wait()?;
    echo.wait()?;
    for h in helpers.into_iter().rev() {
        h.terminate()?;
    }
    Ok(Measure { summary, publish_s })
}

/// Runs the benchmark and prints the table.
pub fn run(a: &BenchArgs) -> anyhow::Result<ExitCode> {
    let probe_s = if a.probe_only && a.probe_s <= 0.0 {
        3.0
    } else {
        a.probe_s
    };
    let floor = (probe_s > 0.0)
        .then(|| crate::pause_probe::probe(Duration::from_secs_f64(probe_s.min(60.0))));
    if let Some(f) = &floor {
        print_floor(f);
        print_timed_wait()?;
    }
    if a.probe_only {
        return Ok(ExitCode::SUCCESS);
    }
    let (_, state_shm, state_wire) = sizes("state")?;
    let (_, obst_shm, obst_wire) = sizes("obstacles64")?;
    println!(
        "one-way latency between processes: {} messages at {} Hz per row, the first 100 left out as warm-up (payload: state {state_shm} B in shared memory / {state_wire} B on the wire; obstacles64 {obst_shm} B / {obst_wire} B; raw-* rows: the library called directly with payloads of that size)",
        a.messages, a.rate
    );
    println!(
        "{:<18} {:<12} | {:>9} {:>9} {:>9} | {:>9} {:>5} {:>9}",
        "path", "payload", "p50 us", "p99 us", "max us", "received", "gaps", "malformed"
    );
    let latency = Load {
        messages: a.messages,
        rate: a.rate,
        warmup: 100,
    };
    let mut run_id = 0;
    let mut ok = true;
    for payload in &a.payloads {
        let mut p50s: Vec<(String, f64)> = Vec::new();
        for path in &a.paths {
            run_id += 1;
            match measure(path, payload, latency, run_id) {
                Ok(m) => {
                    let s = &m.summary;
                    ok &= s.received == a.messages;
                    p50s.push((path.clone(), s.latency_us[0]));
                    println!(
                        "{:<18} {:<12} | {:>9.1} {:>9.1} {:>9.1} | {:>9} {:>5} {:>9}",
                        path,
                        payload,
                        s.latency_us[0],
                        s.latency_us[1],
                        s.latency_us[2],
                        s.received,
                        s.gaps,
                        s.malformed
                    );
                }
                Err(e) => {
                    ok = false;
                    println!("{path:<18} {payload:<12} | failed: {e:#}");
                }
            }
        }
        if let Some(line) = ratios(&p50s) {
            println!("  our API's p50 over the raw library's: {line}");
        }
    }
    if floor.is_some() {
        println!(
            "(a p99 can only beat a delay whose share above is under 1 %; each row's p50 is the transport's own cost)"
        );
    }
    if a.throughput_messages > 0 {
        ok &= throughput(a, &mut run_id);
    }
    Ok(if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

/// The raw library's path a path of ours compares with (`iceoryx2-spin` → `raw-iceoryx2-spin`).
fn raw_of(path: &str) -> String {
    format!("raw-{path}")
}

/// Our rows' figure over the raw library's, measured side by side (`None` without pairs).
fn ratios(rows: &[(String, f64)]) -> Option<String> {
    let pairs: Vec<String> = rows
        .iter()
        .filter(|(p, _)| !p.starts_with("raw-"))
        .filter_map(|(p, ours)| {
            let raw = rows.iter().find(|(q, _)| *q == raw_of(p))?.1;
            Some(format!("{p} {:.2}", ours / raw))
        })
        .collect();
    (!pairs.is_empty()).then(|| pairs.join(", "))
}

/// The throughput rows; false when one failed.
fn throughput(a: &BenchArgs, run_id: &mut usize) -> bool {
    println!(
        "throughput: {} messages per row published back to back",
        a.throughput_messages
    );
    println!(
        "{:<18} {:<12} | {:>12} | {:>12} {:>9} {:>10}",
        "path", "payload", "published/s", "received/s", "MB/s", "delivered"
    );
    let load = Load {
        messages: a.throughput_messages,
        rate: 0.0,
        warmup: 0,
    };
    // The subscriber busy-polls, so that it drains as fast as it can.
    let mut ok = true;
    for payload in &a.payloads {
        let mut rates: Vec<(String, f64)> = Vec::new();
        let mut publish_rates: Vec<(String, f64)> = Vec::new();
        for path in &a.throughput_paths {
            *run_id += 1;
            let bytes = match sizes(payload) {
                Ok((_, shm, _)) if path.contains("iceoryx2") => shm,
                Ok((_, _, wire)) => wire,
                Err(_) => 0,
            };
            match measure(&format!("{path}-spin"), payload, load, *run_id) {
                Ok(m) => {
                    let s = &m.summary;
                    let per_s = if s.span_s > 0.0 {
                        s.received as f64 / s.span_s
                    } else {
                        f64::NAN
                    };
                    let published_per_s = a.throughput_messages as f64 / m.publish_s;
                    rates.push((path.clone(), per_s));
                    publish_rates.push((path.clone(), published_per_s));
                    println!(
                        "{:<18} {:<12} | {:>12.0} | {:>12.0} {:>9.1} {:>9.1}%",
                        path,
                        payload,
                        published_per_s,
                        per_s,
                        per_s * bytes as f64 / 1e6,
                        100.0 * s.received as f64 / a.throughput_messages as f64
                    );
                }
                Err(e) => {
                    ok = false;
                    println!("{path:<18} {payload:<12} | failed: {e:#}");
                }
            }
        }
        if let (Some(published), Some(received)) = (ratios(&publish_rates), ratios(&rates)) {
            println!(
                "  our API's throughput over the raw library's: published {published}; received {received}"
            );
        }
    }
    println!(
        "(published/s: the publisher's own rate, the API's cost; received/s and MB/s: what the busy-polling subscriber took, first to last; MB/s of the payload: shared-memory sample for iceoryx2, wire encoding for Zenoh; a burst beyond the subscriber's buffer loses the oldest on iceoryx2, blocks the publisher on Zenoh)"
    );
    ok
}

/// Prints the machine's floor: how often the cores were paused, and the least share of messages
/// any transport would see delayed beyond each latency bar.
fn print_floor(f: &crate::pause_probe::PauseStats) {
    println!(
        "machine floor ({} cores spinning {:.1} s each): {} pauses > {} us ({:.0} per s per core, {} over 1 ms, longest {:.1} ms), {:.2} % of the time lost",
        f.cores,
        f.duration.as_secs_f64(),
        f.pauses,
        crate::pause_probe::GAP_THRESHOLD.as_micros(),
        f.rate_hz(),
        f.pauses_over_1ms,
        f.longest.as_secs_f64() * 1e3,
        f.lost_share() * 100.0
    );
    let shares: Vec<String> = [20u64, 200, 400, 1000, 5000]
        .iter()
        .map(|us| {
            format!(
                "> {us} us: {:.2} %",
                f.share_delayed_beyond(Duration::from_micros(*us)) * 100.0
            )
        })
        .collect();
    println!(
        "  least share of messages any transport sees delayed by the pauses alone: {}",
        shares.join(", ")
    );
}

/// How long an iceoryx2 subscriber's `recv_timeout` really waits when nothing comes: the pacing
/// of the real-time plant depends on it (iceoryx2's own `Listener::timed_wait` rounds to
/// scheduler ticks, so the bus waits through a `WaitSet`, whose `epoll` counts whole
/// milliseconds).
fn print_timed_wait() -> anyhow::Result<()> {
    let mut cfg = hexa_bus::BusConfig::default();
    cfg.iceoryx2.domain = format!("waitprobe{}", std::process::id());
    let bus = hexa_bus::Bus::open(&cfg, "wait-probe")?;
    let mut sub = bus.subscriber(hexa_bus::topics::STATE)?;
    let mut line = Vec::new();
    for asked_ms in [0.5, 1.0, 2.0] {
        let asked = Duration::from_secs_f64(asked_ms * 1e-3);
        let mut waited: Vec<f64> = (0..50)
            .map(|_| {
                let t = std::time::Instant::now();
                let _ = sub.recv_timeout(asked);
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        let w = hexa_sim::SolveTimes::from_samples(&mut waited);
        line.push(format!(
            "asked {asked_ms} ms: p50 {:.2} / p99 {:.2}",
            w.p50, w.p99
        ));
    }
    println!(
        "  iceoryx2 timed wait with nothing arriving (50 each): {}",
        line.join(", ")
    );
    Ok(())
}
