//! `hexa bench-transport`: one-way latency and delivery between two *processes* for each
//! transport path and payload, measured side by side in one run.
//!
//! Paths: iceoryx2 shared memory; Zenoh peer to peer on loopback; Zenoh through a router (our
//! own `hexa bus router`); and iceoryx2 → bridge → Zenoh → bridge → iceoryx2 across two
//! iceoryx2 domains. Latency is the subscriber's wall clock minus the publisher's stamp (one
//! host, one clock).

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
        default_value = "iceoryx2,iceoryx2-spin,zenoh-p2p,zenoh-p2p-spin,zenoh-router,bridged"
    )]
    pub paths: Vec<String>,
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
}

fn measure(path: &str, payload: &str, a: &BenchArgs, run: usize) -> anyhow::Result<Measure> {
    let topic = match payload {
        "state" => TopicName::State,
        "obstacles64" => TopicName::Obstacles,
        other => bail!("unknown payload {other:?}"),
    };
    let id = format!("bench{}x{run}", std::process::id());
    let (path, spin) = match path.strip_suffix("-spin") {
        // Spin longer than the publication period: the subscriber never sleeps.
        Some(base) => (base, 1_000_000),
        None => (path, 0),
    };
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
        count: Some(a.messages),
        idle_timeout_s: Some(5.0),
        warmup: 100,
        spin_us: spin,
        ..Echo::new(topic, echo_link)
    }
    .argv();
    let burst_args = Burst::new(topic, burst_link, a.messages, a.rate)
        .settled(settle_s)
        .argv();
    let mut echo = Proc::spawn("echo", &echo_args)?;
    echo.wait_line("ready", Duration::from_secs(10))?;
    let burst = Proc::spawn("burst", &burst_args)?;
    let line = echo.wait_line(
        "summary ",
        Duration::from_secs_f64(a.messages as f64 / a.rate + 30.0),
    )?;
    let summary: EchoSummary = serde_json::from_str(&line["summary ".len()..])?;
    burst.wait()?;
    echo.wait()?;
    for h in helpers.into_iter().rev() {
        h.terminate()?;
    }
    Ok(Measure { summary })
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
    let state_shm = std::mem::size_of::<hexa_msgs::VehicleState>();
    let obst_shm = std::mem::size_of::<hexa_msgs::ObstacleSet>();
    let state_wire = hexa_msgs::encode(&hexa_msgs::VehicleState::new(
        1.0,
        1,
        [1.0; 8],
        hexa_msgs::StateSource::Measured,
    ))
    .len();
    let obst = vec![
        hexa_msgs::Obstacle {
            radius: 0.3,
            ..Default::default()
        };
        64
    ];
    let obst_wire = hexa_msgs::encode(&hexa_msgs::ObstacleSet::from_slice(1.0, 1, &obst)?).len();
    println!(
        "one-way latency between processes: {} messages at {} Hz per row, the first 100 left out as warm-up (payload: state {state_shm} B in shared memory / {state_wire} B on the wire; obstacles64 {obst_shm} B / {obst_wire} B)",
        a.messages, a.rate
    );
    println!(
        "{:<14} {:<12} | {:>9} {:>9} {:>9} | {:>9} {:>5} {:>9}",
        "path", "payload", "p50 us", "p99 us", "max us", "received", "gaps", "malformed"
    );
    let mut run_id = 0;
    let mut ok = true;
    for payload in &a.payloads {
        for path in &a.paths {
            run_id += 1;
            match measure(path, payload, a, run_id) {
                Ok(m) => {
                    let s = &m.summary;
                    ok &= s.received == a.messages;
                    println!(
                        "{:<14} {:<12} | {:>9.1} {:>9.1} {:>9.1} | {:>9} {:>5} {:>9}",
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
                    println!("{path:<14} {payload:<12} | failed: {e:#}");
                }
            }
        }
    }
    if floor.is_some() {
        println!(
            "(a p99 can only beat a delay whose share above is under 1 %; each row's p50 is the transport's own cost)"
        );
    }
    Ok(if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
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
