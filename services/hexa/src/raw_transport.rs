//! `hexa bus raw-echo` / `hexa bus raw-burst`: the transports' own cost, with no hexa code
//! between — iceoryx2 and Zenoh called directly (no `hexa_bus`, no message types, no
//! encoding), so that `hexa bench-transport` can state our API's overhead as a ratio to the
//! library's in the same run.
//!
//! The payload is `--bytes` opaque bytes (the bench passes the size of hexa's message: its
//! shared-memory sample for iceoryx2, its postcard encoding for Zenoh); the first 8 hold the
//! publisher's wall clock (ns since the Unix epoch, little-endian) and the next 8 a sequence
//! number. The ports are set up as hexa's are, so the rows differ only by the code between:
//! iceoryx2 a `[u8]` publish–subscribe service (subscriber buffer 512, history 1, safe
//! overflow) with an event service beside it, the subscriber blocking on its listener; Zenoh
//! a publisher with `CongestionControl::Block`, `Priority::RealTime`, express, and a
//! subscriber on a FIFO channel of 4096. The echo prints the `summary {json}` line
//! `hexa bus echo` prints, so the bench reads both alike.

use crate::bus_cmd::EchoSummary;
use anyhow::bail;
use iceoryx2::prelude::*;
use std::io::Write;
use std::time::{Duration, Instant};
use zenoh::Wait;
use zenoh::qos::{CongestionControl, Priority};

/// Which library.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RawLibrary {
    /// iceoryx2 shared memory on this host.
    Iceoryx2,
    /// A Zenoh session (peer or client).
    Zenoh,
}

/// Where the two ends meet.
#[derive(Debug, Clone, clap::Args)]
pub struct RawLink {
    /// The library.
    #[arg(long, value_enum)]
    pub library: RawLibrary,
    /// iceoryx2 service name, or Zenoh key expression.
    #[arg(long)]
    pub name: String,
    /// Zenoh: listen on this endpoint (repeatable).
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Zenoh: connect to this endpoint (repeatable).
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Zenoh: peer or client.
    #[arg(long, default_value = "peer")]
    pub mode: String,
    /// Payload size \[bytes\], at least 16.
    #[arg(long)]
    pub bytes: usize,
}

/// `hexa bus raw-echo`.
#[derive(Debug, clap::Args)]
pub struct RawEchoArgs {
    /// The link.
    #[command(flatten)]
    pub link: RawLink,
    /// Stop after this many messages.
    #[arg(long)]
    pub count: u64,
    /// Stop when no message came for this many seconds.
    #[arg(long, default_value_t = 5.0)]
    pub idle_timeout: f64,
    /// Leave the first N messages out of the latency figures.
    #[arg(long, default_value_t = 0)]
    pub warmup: u64,
    /// Busy-poll instead of blocking.
    #[arg(long)]
    pub spin: bool,
}

/// `hexa bus raw-burst`.
#[derive(Debug, clap::Args)]
pub struct RawBurstArgs {
    /// The link.
    #[command(flatten)]
    pub link: RawLink,
    /// Messages to publish.
    #[arg(long)]
    pub count: u64,
    /// Publication rate \[Hz\]; 0 publishes back to back (throughput).
    #[arg(long)]
    pub rate: f64,
    /// Seconds to wait before the first message (lets subscriptions propagate on Zenoh).
    #[arg(long, default_value_t = 0.0)]
    pub settle: f64,
}

/// Subscriber buffer and FIFO sizes, as hexa's ports have them.
const IOX_BUFFER: usize = 512;
const ZENOH_QUEUE: usize = 4096;

fn wall_now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

fn check(link: &RawLink) -> anyhow::Result<()> {
    if link.bytes < 16 {
        bail!("--bytes {}: at least 16 (stamp and sequence)", link.bytes);
    }
    Ok(())
}

fn zenoh_session(link: &RawLink) -> anyhow::Result<zenoh::Session> {
    let mut c = zenoh::Config::default();
    let list = |v: &[String]| {
        format!(
            "[{}]",
            v.iter()
                .map(|e| format!("\"{e}\""))
                .collect::<Vec<_>>()
                .join(",")
        )
    };
    let set = |c: &mut zenoh::Config, key: &str, value: &str| {
        c.insert_json5(key, value)
            .map_err(|e| anyhow::anyhow!("zenoh config {key}: {e}"))
    };
    set(&mut c, "mode", &format!("\"{}\"", link.mode))?;
    set(&mut c, "scouting/multicast/enabled", "false")?;
    if !link.listen.is_empty() {
        set(&mut c, "listen/endpoints", &list(&link.listen))?;
    }
    if !link.connect.is_empty() {
        set(&mut c, "connect/endpoints", &list(&link.connect))?;
    }
    zenoh::open(c)
        .wait()
        .map_err(|e| anyhow::anyhow!("opening the zenoh session: {e}"))
}

type IoxService = ipc::Service;

fn iox_node() -> anyhow::Result<Node<IoxService>> {
    NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<IoxService>()
        .map_err(|e| anyhow::anyhow!("creating the iceoryx2 node: {e:?}"))
}

type IoxData =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<IoxService, [u8], ()>;
type IoxEvent = iceoryx2::service::port_factory::event::PortFactory<IoxService>;

/// The `[u8]` publish–subscribe service `name` and the event service beside it, as both ends
/// open them.
fn iox_services(node: &Node<IoxService>, name: &str) -> anyhow::Result<(IoxData, IoxEvent)> {
    let name = ServiceName::new(name).map_err(|e| anyhow::anyhow!("--name {name:?}: {e:?}"))?;
    let data = node
        .service_builder(&name)
        .publish_subscribe::<[u8]>()
        .subscriber_max_buffer_size(IOX_BUFFER)
        .history_size(1)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| anyhow::anyhow!("opening the service: {e:?}"))?;
    let event = node
        .service_builder(&name)
        .event()
        .open_or_create()
        .map_err(|e| anyhow::anyhow!("opening the event service: {e:?}"))?;
    Ok((data, event))
}

/// What the echo counts.
struct Tally {
    warmup: u64,
    received: u64,
    gaps: u64,
    restarts: u64,
    next_seq: Option<u64>,
    latencies_us: Vec<f64>,
    first: Option<Instant>,
    last: Option<Instant>,
}

impl Tally {
    fn new(warmup: u64, count: u64) -> Self {
        Self {
            warmup,
            received: 0,
            gaps: 0,
            restarts: 0,
            next_seq: None,
            latencies_us: Vec::with_capacity(count as usize),
            first: None,
            last: None,
        }
    }

    fn take(&mut self, payload: &[u8]) {
        let now = Instant::now();
        let word = |i: usize| {
            payload
                .get(i..i + 8)
                .and_then(|b| b.try_into().ok())
                .map_or(0, u64::from_le_bytes)
        };
        let (stamp, seq) = (word(0), word(8));
        self.received += 1;
        match self.next_seq {
            Some(next) if seq > next => self.gaps += seq - next,
            Some(next) if seq < next => self.restarts += 1,
            _ => {}
        }
        self.next_seq = Some(seq + 1);
        if self.received > self.warmup {
            self.latencies_us
                .push(wall_now_ns().saturating_sub(stamp) as f64 * 1e-3);
        }
        self.first.get_or_insert(now);
        self.last = Some(now);
    }

    fn summary(mut self) -> EchoSummary {
        let lat = hexa_sim::SolveTimes::from_samples(&mut self.latencies_us);
        EchoSummary {
            received: self.received,
            malformed: 0,
            gaps: self.gaps,
            restarts: self.restarts,
            latency_us: [lat.p50, lat.p99, lat.max],
            span_s: match (self.first, self.last) {
                (Some(a), Some(b)) => b.duration_since(a).as_secs_f64(),
                _ => 0.0,
            },
        }
    }
}

fn ready() -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    writeln!(out, "ready")?;
    out.flush()?;
    Ok(())
}

/// Runs `hexa bus raw-echo`.
pub fn echo(a: &RawEchoArgs) -> anyhow::Result<std::process::ExitCode> {
    check(&a.link)?;
    let idle = Duration::from_secs_f64(a.idle_timeout.max(0.0));
    let mut tally = Tally::new(a.warmup, a.count);
    let mut last = Instant::now();
    match a.link.library {
        RawLibrary::Iceoryx2 => {
            let node = iox_node()?;
            let (data, event) = iox_services(&node, &a.link.name)?;
            let subscriber = data
                .subscriber_builder()
                .create()
                .map_err(|e| anyhow::anyhow!("creating the subscriber: {e:?}"))?;
            let listener = event
                .listener_builder()
                .create()
                .map_err(|e| anyhow::anyhow!("creating the listener: {e:?}"))?;
            ready()?;
            while tally.received < a.count {
                let mut got = false;
                while let Some(sample) = subscriber
                    .receive()
                    .map_err(|e| anyhow::anyhow!("receiving: {e:?}"))?
                {
                    tally.take(sample.payload());
                    got = true;
                }
                if got {
                    last = Instant::now();
                    continue;
                }
                if last.elapsed() >= idle {
                    break;
                }
                if !a.spin {
                    listener
                        .timed_wait(|_| {}, Duration::from_millis(100))
                        .map_err(|e| anyhow::anyhow!("waiting: {e:?}"))?;
                }
            }
        }
        RawLibrary::Zenoh => {
            let session = zenoh_session(&a.link)?;
            let subscriber = session
                .declare_subscriber(a.link.name.clone())
                .with(zenoh::handlers::FifoChannel::new(ZENOH_QUEUE))
                .wait()
                .map_err(|e| anyhow::anyhow!("declaring the subscriber: {e}"))?;
            ready()?;
            while tally.received < a.count {
                let next = if a.spin {
                    subscriber.try_recv()
                } else {
                    subscriber.recv_timeout(Duration::from_millis(100))
                }
                .map_err(|e| anyhow::anyhow!("receiving: {e}"))?;
                match next {
                    Some(sample) => {
                        tally.take(&sample.payload().to_bytes());
                        last = Instant::now();
                    }
                    None if last.elapsed() >= idle => break,
                    None => {}
                }
            }
        }
    }
    let summary = tally.summary();
    println!("summary {}", serde_json::to_string(&summary)?);
    Ok(std::process::ExitCode::SUCCESS)
}

/// Sends `count` payloads of `bytes` through `send`, at `rate` (0: back to back).
fn pace(
    count: u64,
    rate: f64,
    bytes: usize,
    mut send: impl FnMut(&[u8]) -> anyhow::Result<()>,
) -> anyhow::Result<Duration> {
    let mut payload = vec![0u8; bytes];
    let period = (rate > 0.0).then(|| Duration::from_secs_f64(1.0 / rate));
    let start = Instant::now();
    for seq in 0..count {
        if let Some(period) = period {
            let due = start + period.mul_f64(seq as f64);
            if let Some(wait) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
        }
        payload[0..8].copy_from_slice(&wall_now_ns().to_le_bytes());
        payload[8..16].copy_from_slice(&seq.to_le_bytes());
        send(&payload)?;
    }
    Ok(start.elapsed())
}

/// Runs `hexa bus raw-burst`.
pub fn burst(a: &RawBurstArgs) -> anyhow::Result<std::process::ExitCode> {
    check(&a.link)?;
    if !(a.rate.is_finite() && a.rate >= 0.0) {
        bail!("--rate {}: a rate ≥ 0 (0: back to back)", a.rate);
    }
    let settle = Duration::from_secs_f64(a.settle.max(0.0));
    let took = match a.link.library {
        RawLibrary::Iceoryx2 => {
            let node = iox_node()?;
            let (data, event) = iox_services(&node, &a.link.name)?;
            let publisher = data
                .publisher_builder()
                .initial_max_slice_len(a.link.bytes)
                .create()
                .map_err(|e| anyhow::anyhow!("creating the publisher: {e:?}"))?;
            let notifier = event
                .notifier_builder()
                .create()
                .map_err(|e| anyhow::anyhow!("creating the notifier: {e:?}"))?;
            std::thread::sleep(settle);
            pace(a.count, a.rate, a.link.bytes, |payload| {
                publisher
                    .loan_slice_uninit(payload.len())
                    .map_err(|e| anyhow::anyhow!("loaning: {e:?}"))?
                    .write_from_slice(payload)
                    .send()
                    .map_err(|e| anyhow::anyhow!("sending: {e:?}"))?;
                notifier
                    .notify()
                    .map_err(|e| anyhow::anyhow!("notifying: {e:?}"))?;
                Ok(())
            })?
        }
        RawLibrary::Zenoh => {
            let session = zenoh_session(&a.link)?;
            let publisher = session
                .declare_publisher(a.link.name.clone())
                .congestion_control(CongestionControl::Block)
                .priority(Priority::RealTime)
                .express(true)
                .wait()
                .map_err(|e| anyhow::anyhow!("declaring the publisher: {e}"))?;
            std::thread::sleep(settle);
            let took = pace(a.count, a.rate, a.link.bytes, |payload| {
                publisher
                    .put(payload.to_vec())
                    .wait()
                    .map_err(|e| anyhow::anyhow!("putting: {e}"))
            })?;
            // Let the session flush before it closes.
            std::thread::sleep(Duration::from_millis(100));
            took
        }
    };
    eprintln!(
        "hexa bus raw-burst: published {} messages in {:.3} s",
        a.count,
        took.as_secs_f64()
    );
    println!("published {} {:.9}", a.count, took.as_secs_f64());
    Ok(std::process::ExitCode::SUCCESS)
}

/// `hexa bus raw-echo` arguments for `link` (the bench spawns it).
pub fn echo_argv(link: &RawLink, count: u64, warmup: u64, spin: bool, idle_s: f64) -> Vec<String> {
    let mut v = vec!["bus".to_string(), "raw-echo".to_string()];
    v.extend(link_argv(link));
    v.extend([
        "--count".into(),
        count.to_string(),
        "--warmup".into(),
        warmup.to_string(),
        "--idle-timeout".into(),
        idle_s.to_string(),
    ]);
    if spin {
        v.push("--spin".into());
    }
    v
}

/// `hexa bus raw-burst` arguments for `link`.
pub fn burst_argv(link: &RawLink, count: u64, rate: f64, settle_s: f64) -> Vec<String> {
    let mut v = vec!["bus".to_string(), "raw-burst".to_string()];
    v.extend(link_argv(link));
    v.extend([
        "--count".into(),
        count.to_string(),
        "--rate".into(),
        rate.to_string(),
        "--settle".into(),
        settle_s.to_string(),
    ]);
    v
}

fn link_argv(link: &RawLink) -> Vec<String> {
    let mut v = vec![
        "--library".to_string(),
        match link.library {
            RawLibrary::Iceoryx2 => "iceoryx2",
            RawLibrary::Zenoh => "zenoh",
        }
        .to_string(),
        "--name".into(),
        link.name.clone(),
        "--mode".into(),
        link.mode.clone(),
        "--bytes".into(),
        link.bytes.to_string(),
    ];
    for e in &link.listen {
        v.extend(["--listen".into(), e.clone()]);
    }
    for e in &link.connect {
        v.extend(["--connect".into(), e.clone()]);
    }
    v
}
