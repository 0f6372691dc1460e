//! The logger service: subscribes to every topic and writes an MCAP file (one channel per
//! topic, JSON messages with JSON schemas — Foxglove and the `mcap` CLI open it — and beside
//! them the Foxglove-native view of [`hexa_scene`], drawn with the `--scenario`'s reference
//! and safety radius when one is given), flushed at
//! least every `--flush-s` so a killed logger loses at most that much. On SIGINT/SIGTERM it
//! drains what is queued, writes the summary and prints the message counts.
//!
//! A killed logger's file is never overwritten: if `--out` holds an unfinished log (no MCAP
//! footer), a restarted logger writes `<stem>-1.mcap` (the first free number) beside it and says
//! so in its `ready` line. A finished log at `--out` is replaced, as before.
//!
//! For a fleet (a `--scenario` with `[[vehicles]]`) it records every vehicle's topics, each
//! on its own channels (`/hexa/<vehicle>/<topic>`), and the bus's own vehicle's.

#![warn(missing_docs)]

use hexa_bus::{Bus, LinkStats, Subscriber, VehicleId};
use hexa_log::{Channel, Recorder};
use hexa_msgs::{HealthState, Message, ServiceKind, Topic, TopicName, TopicVisitor};
use hexa_scene::{SceneRecorder, SceneSettings};
use hexa_service::{BusArgs, Heartbeat, StopFlag};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// logger — records every topic to MCAP.
#[derive(Debug, clap::Parser)]
#[command(name = hexa_service::ServiceName::Logger.as_str(), version, about)]
pub struct Args {
    /// The MCAP file to write.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Record this scenario file (path and text) in the log's metadata, so a report of the
    /// log needs nothing else.
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// How the run keeps time (`lockstep` or `realtime`), recorded in the log's metadata so
    /// a report pairs a fleet's vehicles as the run did (by simulated time, or by the wall
    /// clock).
    #[arg(long, value_enum)]
    pub clock: Option<hexa_service::Clock>,
    /// The run's real-time speed-up, recorded with `--clock`.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Flush at least this often \[s\].
    #[arg(long, default_value_t = 1.0)]
    pub flush_s: f64,
    /// The bus: configuration file and transport flags.
    #[command(flatten)]
    pub bus: BusArgs,
}

/// One topic's subscription and its log channel.
struct Tap<T: Message> {
    sub: Subscriber<T>,
    channel: Channel<T>,
}

/// A tap of any topic.
trait Recording {
    /// The topic.
    fn topic(&self) -> TopicName;
    /// Records everything waiting; returns how many.
    fn drain(&mut self, rec: &mut Recorder, view: &mut SceneRecorder) -> anyhow::Result<usize>;
    /// The subscription's counters.
    fn stats(&self) -> &LinkStats;
}

impl<T: Message> Recording for Tap<T> {
    fn topic(&self) -> TopicName {
        self.channel.topic().name()
    }

    fn drain(&mut self, rec: &mut Recorder, view: &mut SceneRecorder) -> anyhow::Result<usize> {
        let mut n = 0;
        while let Some(m) = self.sub.try_recv()? {
            view.record(rec, &self.channel, &m, hexa_msgs::wall_ns())?;
            n += 1;
        }
        Ok(n)
    }

    fn stats(&self) -> &LinkStats {
        self.sub.stats()
    }
}

/// Opens the tap of a vehicle's topic.
struct OpenTap<'a>(&'a Bus, &'a VehicleId);

impl TopicVisitor for OpenTap<'_> {
    type Output = anyhow::Result<Box<dyn Recording>>;
    fn visit<T: Message>(self, topic: Topic<T>) -> Self::Output {
        Ok(Box::new(Tap {
            sub: self.0.subscriber_of(self.1, topic)?,
            channel: Channel::new(self.1, topic),
        }))
    }
}

/// How often every subscription is drained. Each holds hundreds of samples and the busiest
/// topic (the plant's substeps) brings one every 10 ms, so nothing waits long enough to be
/// overwritten; and a pass costs one receive per subscription, so a fleet's logger costs in
/// proportion to its messages, not to its subscriptions times their arrivals (a logger that
/// woke for every vehicle's true state grew with the square of the fleet). A message is
/// logged (MCAP `log_time`) up to this much after it arrived; its `publish_time` is its stamp.
const PASS_PERIOD: Duration = Duration::from_millis(20);

/// Topics whose sequence gaps the logger reports at exit: one publisher each (health has one
/// per service, so its sequence numbers interleave; obstacles are recomputed per state).
fn reports_gaps(topic: TopicName) -> bool {
    !matches!(topic, TopicName::Health | TopicName::Obstacles)
}

/// Runs until SIGINT/SIGTERM.
pub fn run(args: &Args) -> anyhow::Result<()> {
    hexa_bus::quiet_iceoryx_logs();
    let stop = StopFlag::install()?;
    let bus = Bus::open(
        &args.bus.bus_config()?,
        hexa_service::ServiceName::Logger.as_str(),
    )?;
    let out = output_path(&args.out);
    let mut rec = Recorder::create(&out, Duration::from_secs_f64(args.flush_s.max(0.01)))?;
    if let Some(clock) = args.clock {
        rec.record_clock(&clock.flag_value(), args.speed)?;
    }
    // The vehicles recorded: a fleet's every vehicle (and the bus's own, where the ground
    // services beat), or the bus's vehicle.
    let mut vehicles: Vec<(VehicleId, SceneSettings)> = Vec::new();
    if let Some(path) = &args.scenario {
        let text = std::fs::read_to_string(path)
            .map_err(|e| anyhow::anyhow!("reading the scenario {}: {e}", path.display()))?;
        rec.record_scenario(path, &text)?;
        let scenario = hexa_scenario::Scenario::load(path)?;
        for (id, own) in scenario.vehicles() {
            let id = VehicleId::new(&id)?;
            let settings = SceneSettings::from_scenario(&own, &id);
            vehicles.push((id, settings));
        }
        if !scenario.is_fleet() {
            vehicles.push((
                bus.vehicle().clone(),
                SceneSettings::from_scenario(&scenario, bus.vehicle()),
            ));
        }
    }
    if !vehicles.iter().any(|(v, _)| v == bus.vehicle()) {
        vehicles.push((bus.vehicle().clone(), SceneSettings::bare(bus.vehicle())));
    }
    let mut views: Vec<SceneRecorder> = Vec::with_capacity(vehicles.len());
    let mut taps: Vec<(usize, Box<dyn Recording>)> = Vec::new();
    for (i, (vehicle, settings)) in vehicles.iter().enumerate() {
        views.push(SceneRecorder::new(settings.clone()));
        for t in TopicName::ALL {
            taps.push((i, t.visit(OpenTap(&bus, vehicle))?));
        }
    }
    let mut heartbeat = Heartbeat::new(&bus, ServiceKind::Logger)?;
    // The file last: tools read it from after the arrow.
    println!(
        "ready: logger of {} → {}",
        vehicles
            .iter()
            .map(|(v, _)| v.as_str())
            .collect::<Vec<_>>()
            .join(" "),
        out.display()
    );
    let mut next_pass = Instant::now();
    loop {
        // Only a pass that drained nothing ends a stopping logger.
        let stopping = stop.is_set();
        let mut n = 0;
        for (i, tap) in &mut taps {
            n += tap.drain(&mut rec, &mut views[*i])?;
        }
        rec.flush_if_due()?;
        let links: Vec<&LinkStats> = taps.iter().map(|(_, t)| t.stats()).collect();
        let total: u64 = rec.counts().values().sum();
        heartbeat.beat(0.0, HealthState::Ok, &links, total)?;
        if stopping && n == 0 {
            break;
        }
        next_pass += PASS_PERIOD;
        let now = Instant::now();
        match next_pass.checked_duration_since(now) {
            Some(rest) => std::thread::sleep(rest),
            None => next_pass = now,
        }
    }
    let gaps: u64 = taps
        .iter()
        .filter(|(_, t)| reports_gaps(t.topic()))
        .map(|(_, t)| t.stats().gaps)
        .sum();
    let counts = rec.finish()?;
    println!("logged {} gaps {gaps}", serde_json_counts(&counts));
    Ok(())
}

/// True when `path` exists and is not a finished log (a logger was killed while writing it:
/// its file closes at its last flush without a summary).
fn is_unfinished_log(path: &Path) -> bool {
    path.exists() && !hexa_log::is_finished(path)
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
