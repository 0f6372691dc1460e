//! The logger service: subscribes to every topic and writes an MCAP file (one channel per
//! topic, JSON messages with JSON schemas — Foxglove and the `mcap` CLI open it), flushed at
//! least every `--flush-s` so a killed logger loses at most that much. On SIGINT/SIGTERM it
//! drains what is queued, writes the summary and prints the message counts.
//!
//! A killed logger's file is never overwritten: if `--out` holds an unfinished log (no MCAP
//! footer), a restarted logger writes `<stem>-1.mcap` (the first free number) beside it and says
//! so in its `ready` line. A finished log at `--out` is replaced, as before.

#![warn(missing_docs)]

use hexa_bus::{Bus, Subscriber, topics};
use hexa_log::{Recorder, channel_topic};
use hexa_msgs::{HealthState, Message, ServiceKind};
use hexa_service::{Heartbeat, StopFlag};
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// logger — records every topic to MCAP.
#[derive(Debug, clap::Parser)]
#[command(name = "logger", version, about)]
pub struct Args {
    /// The MCAP file to write.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Record this scenario file (path and text) in the log's metadata, so a report of the
    /// log needs nothing else.
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Flush at least this often \[s\].
    #[arg(long, default_value_t = 1.0)]
    pub flush_s: f64,
    /// Service configuration file (TOML with a [bus] table); flags override it.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Transport.
    #[command(flatten)]
    pub transport: hexa_bus::TransportArgs,
}

struct Tap<T: Message> {
    sub: Subscriber<T>,
    topic: String,
}

impl<T: Message> Tap<T> {
    fn new(bus: &Bus, topic: hexa_bus::Topic<T>) -> anyhow::Result<Self> {
        Ok(Self {
            sub: bus.subscriber(topic)?,
            topic: channel_topic(bus.vehicle().as_str(), topic.name()),
        })
    }

    /// Records everything waiting; returns how many.
    fn drain(&mut self, rec: &mut Recorder) -> anyhow::Result<usize> {
        let mut n = 0;
        while let Some(m) = self.sub.try_recv()? {
            rec.record(&self.topic, &m, hexa_msgs::wall_ns())?;
            n += 1;
        }
        Ok(n)
    }
}

/// Runs until SIGINT/SIGTERM.
pub fn run(args: &Args) -> anyhow::Result<()> {
    hexa_bus::quiet_iceoryx_logs();
    let stop = StopFlag::install()?;
    let base = match &args.config {
        Some(p) => hexa_service::ServiceConfig::load(p)?.bus,
        None => hexa_bus::BusConfig::default(),
    };
    let bus = Bus::open(&args.transport.apply(base)?, "logger")?;
    let out = output_path(&args.out);
    let mut rec = Recorder::create(&out, Duration::from_secs_f64(args.flush_s.max(0.01)))?;
    if let Some(path) = &args.scenario {
        let text = std::fs::read_to_string(path)
            .map_err(|e| anyhow::anyhow!("reading the scenario {}: {e}", path.display()))?;
        rec.record_scenario(path, &text)?;
    }
    let mut true_state = Tap::new(&bus, topics::TRUE_STATE)?;
    let mut state = Tap::new(&bus, topics::STATE)?;
    let mut command = Tap::new(&bus, topics::COMMAND)?;
    let mut obstacles = Tap::new(&bus, topics::OBSTACLES)?;
    let mut telemetry = Tap::new(&bus, topics::TELEMETRY)?;
    let mut health = Tap::new(&bus, topics::HEALTH)?;
    let mut heartbeat = Heartbeat::new(&bus, ServiceKind::Logger)?;
    println!("ready: logger → {}", out.display());
    loop {
        let stopping = stop.is_set();
        // The true state comes at the plant's substep rate: block on it for pacing.
        if let Some(m) = true_state.sub.recv_timeout(Duration::from_millis(10))? {
            rec.record(&true_state.topic, &m, hexa_msgs::wall_ns())?;
        }
        let mut n = true_state.drain(&mut rec)?;
        n += state.drain(&mut rec)?;
        n += command.drain(&mut rec)?;
        n += obstacles.drain(&mut rec)?;
        n += telemetry.drain(&mut rec)?;
        n += health.drain(&mut rec)?;
        rec.flush_if_due()?;
        let links = [
            true_state.sub.stats(),
            state.sub.stats(),
            command.sub.stats(),
            obstacles.sub.stats(),
            telemetry.sub.stats(),
            health.sub.stats(),
        ];
        let total: u64 = rec.counts().values().sum();
        heartbeat.beat(0.0, HealthState::Ok, &links, total)?;
        if stopping && n == 0 {
            break;
        }
    }
    let gaps: u64 = [&true_state.sub, &state.sub]
        .iter()
        .map(|s| s.stats().gaps)
        .sum::<u64>()
        + command.sub.stats().gaps
        + telemetry.sub.stats().gaps;
    let counts = rec.finish()?;
    println!("logged {} gaps {gaps}", serde_json_counts(&counts));
    Ok(())
}

/// The MCAP magic a finished file ends with.
const MCAP_MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// True when `path` exists and does not end with the MCAP footer magic (a logger was killed
/// while writing it).
fn is_unfinished_log(path: &Path) -> bool {
    let Ok(mut f) = std::fs::File::open(path) else {
        return false;
    };
    let mut tail = [0u8; 8];
    let ended = f.seek(SeekFrom::End(-8)).is_ok() && f.read_exact(&mut tail).is_ok();
    !(ended && &tail == MCAP_MAGIC)
}

/// `out`, or beside it the first free `<stem>-<n>.<ext>` when `out` is a killed logger's
/// unfinished log (what it holds up to its last flush is kept).
pub fn output_path(out: &Path) -> PathBuf {
    if !is_unfinished_log(out) {
        return out.to_path_buf();
    }
    let stem = out
        .file_stem()
        .map_or_else(String::new, |s| s.to_string_lossy().into_owned());
    let ext = out.extension().map(|e| e.to_string_lossy().into_owned());
    (1u32..)
        .map(|n| {
            let name = match &ext {
                Some(e) => format!("{stem}-{n}.{e}"),
                None => format!("{stem}-{n}"),
            };
            out.with_file_name(name)
        })
        .find(|p| !p.exists())
        .unwrap_or_else(|| out.to_path_buf())
}

fn serde_json_counts(c: &std::collections::BTreeMap<String, u64>) -> String {
    let parts: Vec<String> = c.iter().map(|(k, v)| format!("\"{k}\":{v}")).collect();
    format!("{{{}}}", parts.join(","))
}
