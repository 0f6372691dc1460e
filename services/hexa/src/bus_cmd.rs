//! `hexa bus …`: look at and exercise the transport — echo a topic, publish a numbered burst,
//! run a Zenoh router, list and sweep iceoryx2 nodes.

use anyhow::{Context, bail};
use hexa_bus::{Bus, BusConfig, TransportArgs, topics};
use hexa_msgs::{
    Message, Obstacle, ObstacleSet, StateSource, Topic, TopicName, TopicVisitor, VehicleState,
    VelocityCommand, wall_ns,
};
use serde::Serialize;
use std::io::Write;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// `hexa bus` subcommands.
#[derive(Debug, clap::Subcommand)]
pub enum BusCommand {
    /// Print a topic's messages as JSON lines, then a summary of the link's counters.
    Echo(EchoArgs),
    /// Publish a numbered burst of messages at a fixed rate.
    Burst(BurstArgs),
    /// Run a Zenoh router in this process (for clients, and peers that connect to it).
    Router(RouterArgs),
    /// List the iceoryx2 nodes of a domain and sweep the dead ones' resources.
    Nodes(NodesArgs),
    /// The raw library's echo (iceoryx2 or Zenoh called directly, opaque bytes): the baseline
    /// `hexa bench-transport` sets beside `echo`.
    RawEcho(crate::raw_transport::RawEchoArgs),
    /// The raw library's burst (iceoryx2 or Zenoh called directly, opaque bytes).
    RawBurst(crate::raw_transport::RawBurstArgs),
    /// Hold this container's shared memory (its IPC namespace and /dev/shm) for the services
    /// that join it: do nothing until SIGTERM or SIGINT, then exit 0. A container running only
    /// this never needs restarting, so the services around it can restart into the same
    /// shared memory.
    Hold,
}

/// `hexa bus echo`.
#[derive(Debug, clap::Args)]
pub struct EchoArgs {
    /// The topic.
    #[arg(value_enum)]
    pub topic: TopicName,
    /// Stop after this many messages.
    #[arg(long)]
    pub count: Option<u64>,
    /// Stop when no message came for this many seconds.
    #[arg(long, default_value_t = 10.0)]
    pub idle_timeout: f64,
    /// Print only the summary, not every message.
    #[arg(long, short)]
    pub quiet: bool,
    /// Leave the first N messages out of the latency figures (connection set-up, cold caches).
    #[arg(long, default_value_t = 0)]
    pub warmup: u64,
    /// Busy-poll up to this many microseconds before blocking (0: always block).
    #[arg(long, default_value_t = 0)]
    pub spin_us: u64,
    /// Transport.
    #[command(flatten)]
    pub transport: TransportArgs,
}

/// `hexa bus burst`.
#[derive(Debug, clap::Args)]
pub struct BurstArgs {
    /// Topic: state (VehicleState messages), obstacles (ObstacleSet) or command
    /// (VelocityCommand).
    #[arg(long, value_enum, default_value_t = TopicName::State)]
    pub topic: TopicName,
    /// Messages to publish.
    #[arg(long, default_value_t = 1000)]
    pub count: u64,
    /// Publication rate \[Hz\]; 0 publishes back to back (throughput).
    #[arg(long, default_value_t = 1000.0)]
    pub rate: f64,
    /// First sequence number.
    #[arg(long, default_value_t = 0)]
    pub start_seq: u64,
    /// Command source id of published commands (default: one drawn for this process, as a
    /// controller does).
    #[arg(long)]
    pub source: Option<u32>,
    /// Value of x\[0\] in published states (tells publishers apart).
    #[arg(long, default_value_t = 0.0)]
    pub marker: f64,
    /// Obstacles per ObstacleSet message.
    #[arg(long, default_value_t = 64)]
    pub obstacles: usize,
    /// Seconds to wait before the first message (lets subscriptions propagate on Zenoh).
    #[arg(long, default_value_t = 0.0)]
    pub settle: f64,
    /// Transport.
    #[command(flatten)]
    pub transport: TransportArgs,
}

/// `hexa bus router`.
#[derive(Debug, clap::Args)]
pub struct RouterArgs {
    /// Endpoint to listen on (repeatable), e.g. tcp/127.0.0.1:7447.
    #[arg(long, value_name = "ENDPOINT", required = true)]
    pub listen: Vec<String>,
    /// Zenoh json5 configuration file (TLS, access control); --listen overrides its endpoints.
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: Option<std::path::PathBuf>,
}

/// `hexa bus nodes`.
#[derive(Debug, clap::Args)]
pub struct NodesArgs {
    /// iceoryx2 domain.
    #[arg(long, default_value = "hexa")]
    pub domain: String,
}

/// Runs a `hexa bus` subcommand.
pub fn run(cmd: &BusCommand) -> anyhow::Result<ExitCode> {
    hexa_bus::quiet_iceoryx_logs();
    match cmd {
        BusCommand::Echo(a) => echo(a),
        BusCommand::Burst(a) => burst(a),
        BusCommand::Router(a) => router(a),
        BusCommand::Nodes(a) => nodes(a),
        BusCommand::RawEcho(a) => crate::raw_transport::echo(a),
        BusCommand::RawBurst(a) => crate::raw_transport::burst(a),
        BusCommand::Hold => hold(),
    }
}

fn hold() -> anyhow::Result<ExitCode> {
    let stop = hexa_service::StopFlag::install()?;
    println!("ready: holding this host's shared memory");
    std::io::stdout().flush()?;
    while !stop.is_set() {
        std::thread::sleep(Duration::from_millis(100));
    }
    Ok(ExitCode::SUCCESS)
}

fn open(t: &TransportArgs, node: &str) -> anyhow::Result<Bus> {
    let cfg = t.apply(BusConfig::default())?;
    Ok(Bus::open(&cfg, node)?)
}

/// The summary line `hexa bus echo` ends with (`summary {json}`).
#[derive(Debug, Serialize, serde::Deserialize)]
pub struct EchoSummary {
    /// Messages received.
    pub received: u64,
    /// Messages dropped as malformed.
    pub malformed: u64,
    /// Messages missing by sequence number.
    pub gaps: u64,
    /// Sequence numbers that went backwards (publisher restarts).
    pub restarts: u64,
    /// One-way latency from the publisher's stamp \[µs\]: p50, p99, max.
    pub latency_us: [f64; 3],
    /// From the first message received to the last \[s\] (throughput = received / span).
    #[serde(default)]
    pub span_s: f64,
}

fn echo(a: &EchoArgs) -> anyhow::Result<ExitCode> {
    struct Echo<'a>(&'a EchoArgs);
    impl TopicVisitor for Echo<'_> {
        type Output = anyhow::Result<ExitCode>;
        fn visit<T: Message>(self, topic: Topic<T>) -> Self::Output {
            echo_topic(self.0, topic)
        }
    }
    a.topic.visit(Echo(a))
}

fn echo_topic<T: Message>(a: &EchoArgs, topic: Topic<T>) -> anyhow::Result<ExitCode> {
    let bus = open(&a.transport, &format!("echo-{}", std::process::id()))?;
    let mut sub = bus.subscriber(topic)?;
    sub.set_spin(Duration::from_micros(a.spin_us));
    let mut out = std::io::stdout().lock();
    writeln!(out, "ready")?;
    out.flush()?;
    let idle = Duration::from_secs_f64(a.idle_timeout.max(0.0));
    let mut latencies = Vec::new();
    let mut last = Instant::now();
    let mut first_at = None;
    let mut last_at = None;
    while a.count.is_none_or(|c| sub.stats().received < c) {
        let wait = if a.spin_us > 0 {
            Duration::from_millis(5)
        } else {
            Duration::from_millis(100)
        };
        match sub.recv_timeout(wait)? {
            Some(m) => {
                let latency_us = wall_ns().saturating_sub(m.wall_ns()) as f64 * 1e-3;
                let now = Instant::now();
                first_at.get_or_insert(now);
                last_at = Some(now);
                if sub.stats().received > a.warmup {
                    latencies.push(latency_us);
                }
                last = Instant::now();
                if !a.quiet {
                    let line = serde_json::json!({
                        "seq": m.seq(),
                        "stamp_s": m.stamp_s(),
                        "latency_us": latency_us,
                        "msg": m,
                    });
                    writeln!(out, "{line}")?;
                    out.flush()?;
                }
            }
            None if last.elapsed() >= idle => break,
            None => {}
        }
    }
    let s = sub.stats();
    let lat = hexa_sim::SolveTimes::from_samples(&mut latencies);
    let summary = EchoSummary {
        received: s.received,
        malformed: s.malformed,
        gaps: s.gaps,
        restarts: s.restarts,
        latency_us: [lat.p50, lat.p99, lat.max],
        span_s: match (first_at, last_at) {
            (Some(a), Some(b)) => b.duration_since(a).as_secs_f64(),
            _ => 0.0,
        },
    };
    writeln!(out, "summary {}", serde_json::to_string(&summary)?)?;
    Ok(ExitCode::SUCCESS)
}

fn burst(a: &BurstArgs) -> anyhow::Result<ExitCode> {
    if !(a.rate.is_finite() && a.rate >= 0.0) {
        bail!("--rate {}: a rate ≥ 0 (0: back to back)", a.rate);
    }
    let bus = open(&a.transport, &format!("burst-{}", std::process::id()))?;
    let period = (a.rate > 0.0).then(|| Duration::from_secs_f64(1.0 / a.rate));
    let source = a.source.unwrap_or_else(hexa_msgs::new_source_id);
    let obstacles: Vec<Obstacle> = (0..a.obstacles)
        .map(|i| Obstacle {
            id: i as u32,
            reserved: 0,
            position: [i as f64, 0.5, 7.0],
            velocity: [0.0; 3],
            radius: 0.3,
        })
        .collect();
    enum P {
        State(hexa_bus::Publisher<VehicleState>),
        Obstacles(hexa_bus::Publisher<ObstacleSet>, Box<ObstacleSet>),
        Command(hexa_bus::Publisher<VelocityCommand>),
    }
    let mut p = match a.topic {
        TopicName::State => P::State(bus.publisher(topics::STATE)?),
        TopicName::Obstacles => P::Obstacles(
            bus.publisher(topics::OBSTACLES)?,
            Box::new(ObstacleSet::from_slice(0.0, 0, &obstacles).context("--obstacles")?),
        ),
        TopicName::Command => P::Command(bus.publisher(topics::COMMAND)?),
        other => bail!("burst publishes state, obstacles or command, not {other}"),
    };
    std::thread::sleep(Duration::from_secs_f64(a.settle.max(0.0)));
    let start = Instant::now();
    for i in 0..a.count {
        if let Some(period) = period {
            let due = start + period.mul_f64(i as f64);
            if let Some(wait) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
        }
        let seq = a.start_seq + i;
        let t = period.map_or(0.0, |p| p.as_secs_f64() * i as f64);
        match &mut p {
            P::State(pb) => {
                let mut x = [0.0; 8];
                x[0] = a.marker;
                x[1] = seq as f64;
                pb.publish(&VehicleState::new(t, seq, x, StateSource::Measured))?;
            }
            P::Obstacles(pb, set) => {
                set.seq = seq;
                set.stamp_s = t;
                set.wall_ns = wall_ns();
                pb.publish(set)?;
            }
            P::Command(pb) => pb.publish(&VelocityCommand {
                stamp_s: t,
                wall_ns: wall_ns(),
                seq,
                state_seq: seq,
                state_wall_ns: 0,
                u: [a.marker, 0.0, 0.0, 0.0],
                mode: hexa_msgs::CommandMode::Tracking.code(),
                source,
            })?,
        }
    }
    let took = start.elapsed().as_secs_f64();
    eprintln!(
        "hexa bus burst: published {} messages in {took:.3} s",
        a.count
    );
    // For tools (the bench): how long publishing took.
    println!("published {} {took:.9}", a.count);
    // Give Zenoh a moment to flush before the session closes.
    std::thread::sleep(Duration::from_millis(100));
    Ok(ExitCode::SUCCESS)
}

fn router(a: &RouterArgs) -> anyhow::Result<ExitCode> {
    let settings = hexa_bus::ZenohSettings {
        config_file: a.zenoh_config.clone(),
        mode: Some(hexa_bus::ZenohMode::Router),
        listen: a.listen.clone(),
        ..Default::default()
    };
    let cfg = settings.zenoh_config()?;
    let stop = hexa_service::StopFlag::install()?;
    // Zenoh logs through `tracing`, to nothing unless a subscriber is installed: its logs go
    // to stderr per RUST_LOG (default warn), and the ACL's denials, which zenoh reports only
    // at TRACE, as the audit trail (router_audit.rs).
    let audit = crate::router_audit::install();
    let session = {
        use zenoh::Wait;
        zenoh::open(cfg)
            .wait()
            .map_err(|e| anyhow::anyhow!("opening the router: {e}"))?
    };
    println!("ready: zenoh router {} on {:?}", session.zid(), a.listen);
    std::io::stdout().flush()?;
    while !stop.is_set() {
        std::thread::sleep(Duration::from_millis(50));
    }
    audit.flush();
    Ok(ExitCode::SUCCESS)
}

fn nodes(a: &NodesArgs) -> anyhow::Result<ExitCode> {
    // Listing and sweeping nodes does not open topics: a lossless domain's are listed alike.
    let cfg = hexa_bus::IceoryxSettings::new(a.domain.clone(), false).iceoryx_config()?;
    let (alive, dead) = hexa_bus::list_nodes(&cfg)?;
    let swept = hexa_bus::sweep_dead_nodes(&cfg)?;
    println!(
        "domain {}: {alive} alive, {dead} dead nodes; swept {} (failed {})",
        a.domain, swept.cleaned, swept.failed
    );
    Ok(ExitCode::SUCCESS)
}
