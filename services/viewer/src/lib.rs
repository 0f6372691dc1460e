//! The viewer service: reads every topic of the bus like the logger and serves the flight live
//! over the Foxglove WebSocket protocol (the official SDK's server), so Foxglove connects to
//! `ws://HOST:PORT` and sees it as it happens.
//!
//! Channels: every hexa topic as `/hexa/<vehicle>/<topic>`, JSON with the log's JSON schemas
//! (the same channels a log holds), and the Foxglove-native view of [`hexa_scene`] (poses,
//! transforms, the 3-D scene), drawn with the `--scenario`'s reference and safety radius when
//! one is given.
//!
//! Contract: the viewer never holds anything up. It is a bus reader like the logger (its
//! subscriptions are bounded; a backlog is the viewer's loss, never the publisher's wait); it
//! works in the control loop's idle time (woken by each command, it waits `--defer-ms` and
//! then forwards everything that came, so it does not compete with the solve for the CPU); a
//! hexa topic is JSON-encoded only when a client subscribes to its channel (the 3-D view is
//! built from every message, as it keeps the flown path); and each client has a
//! bounded queue (`--backlog` messages) whose oldest messages are dropped when the client
//! reads too slowly. It binds to localhost unless told otherwise.

#![warn(missing_docs)]

use anyhow::Context as _;
use foxglove::{ChannelBuilder, Context, PartialMetadata, RawChannel, Schema, WebSocketServer};
use hexa_bus::{Bus, LinkStats, Subscriber};
use hexa_msgs::{HealthState, Message, ServiceKind, Topic, TopicName, TopicVisitor};
use hexa_scene::{SceneBuilder, SceneChannel, SceneMessage, SceneSettings};
use hexa_service::{BusArgs, Heartbeat, StopFlag};
use std::sync::Arc;
use std::time::Duration;

/// viewer — the flight live in Foxglove (Foxglove WebSocket protocol).
#[derive(Debug, clap::Parser)]
#[command(name = hexa_service::ServiceName::Viewer.as_str(), version, about)]
pub struct Args {
    /// Where to listen, HOST:PORT (port 0: any free port, printed in the ready line). The
    /// default is reachable from this host only.
    #[arg(long, value_name = "HOST:PORT", default_value = DEFAULT_LISTEN)]
    pub listen: String,
    /// Draw this scenario's reference and safety spheres in the 3-D scene.
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<std::path::PathBuf>,
    /// Messages queued per client before its oldest are dropped.
    #[arg(long, default_value_t = 256)]
    pub backlog: usize,
    /// After each command, wait this long before forwarding what came \[ms\]: the viewer then
    /// works while the control loop is idle, not beside the solve and the command's delivery.
    #[arg(long, default_value_t = 3.0)]
    pub defer_ms: f64,
    /// The bus: configuration file and transport flags.
    #[command(flatten)]
    pub bus: BusArgs,
}

/// Foxglove's default port, on loopback.
pub const DEFAULT_LISTEN: &str = "127.0.0.1:8765";

/// `HOST:PORT` split, or an error naming the flag.
pub fn parse_listen(s: &str) -> anyhow::Result<(String, u16)> {
    let (host, port) = s
        .rsplit_once(':')
        .with_context(|| format!("--listen {s:?}: expected HOST:PORT"))?;
    let port: u16 = port
        .parse()
        .with_context(|| format!("--listen {s:?}: the port must be 0..65535"))?;
    let host = host.trim_start_matches('[').trim_end_matches(']');
    if host.is_empty() {
        anyhow::bail!("--listen {s:?}: the host is empty (use 127.0.0.1 or 0.0.0.0)");
    }
    Ok((host.to_string(), port))
}

/// One topic's subscription and its live channel.
struct Tap<T: Message> {
    sub: Subscriber<T>,
    channel: Arc<RawChannel>,
    topic: TopicName,
    /// A message waited for and not yet forwarded.
    pending: Option<T>,
}

/// A tap of any topic.
trait Forwarding {
    /// The topic.
    fn topic(&self) -> TopicName;
    /// Waits up to `timeout` for a message and keeps it for the next drain; true when one came.
    fn wait(&mut self, timeout: Duration) -> anyhow::Result<bool>;
    /// Forwards everything waiting; returns how many.
    fn drain(&mut self, view: &mut View) -> anyhow::Result<usize>;
    /// The subscription's counters.
    fn stats(&self) -> &LinkStats;
}

impl<T: Message> Tap<T> {
    fn forward(&self, view: &mut View, m: &T) {
        if self.channel.has_sinks() {
            // Plain data always serialises.
            if let Ok(json) = serde_json::to_vec(m) {
                self.channel.log_with_meta(&json, at(m.wall_ns()));
                view.published += 1;
            }
        }
        let scene = view.builder.feed(self.topic, m);
        view.publish(&scene);
    }
}

impl<T: Message> Forwarding for Tap<T> {
    fn topic(&self) -> TopicName {
        self.topic
    }

    fn wait(&mut self, timeout: Duration) -> anyhow::Result<bool> {
        if self.pending.is_none() {
            self.pending = self.sub.recv_timeout(timeout)?;
        }
        Ok(self.pending.is_some())
    }

    fn drain(&mut self, view: &mut View) -> anyhow::Result<usize> {
        let mut n = 0;
        if let Some(m) = self.pending.take() {
            self.forward(view, &m);
            n += 1;
        }
        while let Some(m) = self.sub.try_recv()? {
            self.forward(view, &m);
            n += 1;
        }
        Ok(n)
    }

    fn stats(&self) -> &LinkStats {
        self.sub.stats()
    }
}

fn at(ns: u64) -> PartialMetadata {
    PartialMetadata { log_time: Some(ns) }
}

/// The 3-D view and its live channels.
struct View {
    builder: SceneBuilder,
    channels: Vec<(SceneChannel, Arc<RawChannel>)>,
    published: u64,
}

impl View {
    fn publish(&mut self, messages: &[SceneMessage]) {
        for m in messages {
            if let Some((_, ch)) = self.channels.iter().find(|(c, _)| *c == m.channel)
                && ch.has_sinks()
            {
                ch.log_with_meta(&m.data, at(m.stamp_ns));
                self.published += 1;
            }
        }
    }
}

/// Opens the tap of a topic.
struct OpenTap<'a> {
    bus: &'a Bus,
    ctx: &'a Arc<Context>,
}

impl TopicVisitor for OpenTap<'_> {
    type Output = anyhow::Result<Box<dyn Forwarding>>;
    fn visit<T: Message>(self, topic: Topic<T>) -> Self::Output {
        let name = topic.name();
        let (schema_name, schema) = hexa_log::json_schema(name);
        let channel = ChannelBuilder::new(name.channel(self.bus.vehicle()))
            .context(self.ctx)
            .message_encoding("json")
            .schema(Schema::new(
                schema_name,
                "jsonschema",
                schema.to_string().into_bytes(),
            ))
            .build_raw()
            .with_context(|| format!("declaring the live channel of {name}"))?;
        Ok(Box::new(Tap {
            sub: self.bus.subscriber(topic)?,
            channel,
            topic: name,
            pending: None,
        }))
    }
}

/// The topic whose arrivals pace the loop: a command ends a control tick's critical path (state
/// → solve → command), so the viewer's work starts when the loop has nothing to do.
const PACING: TopicName = TopicName::Command;

/// The longest wait for a command (without one, the viewer still forwards at this rate).
const PACING_TIMEOUT: Duration = Duration::from_millis(50);

/// Runs until SIGINT/SIGTERM.
pub fn run(args: &Args) -> anyhow::Result<()> {
    hexa_bus::quiet_iceoryx_logs();
    let (host, port) = parse_listen(&args.listen)?;
    if args.backlog == 0 {
        anyhow::bail!("--backlog must be at least 1");
    }
    if !(args.defer_ms.is_finite() && (0.0..=1000.0).contains(&args.defer_ms)) {
        anyhow::bail!("--defer-ms must be in [0, 1000]");
    }
    let defer = Duration::from_secs_f64(args.defer_ms * 1e-3);
    let stop = StopFlag::install()?;
    let bus = Bus::open(
        &args.bus.bus_config()?,
        hexa_service::ServiceName::Viewer.as_str(),
    )?;
    let settings = match &args.scenario {
        Some(path) => {
            SceneSettings::from_scenario(&hexa_scenario::Scenario::load(path)?, bus.vehicle())
        }
        None => SceneSettings::bare(bus.vehicle()),
    };
    let ctx = Context::new();
    let channels = SceneChannel::ALL
        .into_iter()
        .map(|c| {
            let spec = c.spec(bus.vehicle());
            ChannelBuilder::new(spec.topic)
                .context(&ctx)
                .message_encoding(spec.message_encoding)
                .schema(Schema::new(
                    spec.schema_name,
                    spec.schema_encoding,
                    spec.schema,
                ))
                .build_raw()
                .map(|ch| (c, ch))
                .with_context(|| format!("declaring the live channel {}", c.name()))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let mut view = View {
        builder: SceneBuilder::new(settings),
        channels,
        published: 0,
    };
    let mut taps = TopicName::ALL
        .into_iter()
        .map(|t| {
            t.visit(OpenTap {
                bus: &bus,
                ctx: &ctx,
            })
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let server = WebSocketServer::new()
        .name(format!("hexa {}", bus.vehicle()))
        .bind(host.clone(), port)
        .context(&ctx)
        .message_backlog_size(args.backlog)
        .start_blocking()
        .with_context(|| format!("--listen {}: cannot serve there", args.listen))?;
    let mut heartbeat = Heartbeat::new(&bus, ServiceKind::Viewer)?;
    let url_host = if host.contains(':') {
        format!("[{host}]")
    } else {
        host.clone()
    };
    println!(
        "ready: viewer on ws://{url_host}:{} (vehicle {})",
        server.port(),
        bus.vehicle()
    );
    let mut last_s = 0.0;
    while !stop.is_set() {
        let mut commanded = false;
        for tap in taps.iter_mut().filter(|t| t.topic() == PACING) {
            commanded |= tap.wait(PACING_TIMEOUT)?;
        }
        if commanded && !defer.is_zero() {
            std::thread::sleep(defer);
        }
        for tap in &mut taps {
            tap.drain(&mut view)?;
        }
        if let Some(t) = view.builder.last_stamp_s() {
            last_s = t;
        }
        let links: Vec<&LinkStats> = taps.iter().map(|t| t.stats()).collect();
        heartbeat.beat(last_s, HealthState::Ok, &links, view.published)?;
    }
    // Stop accepting and close the connections, but wait for none of them: a client that
    // stopped reading could hold a graceful close forever.
    server.stop().detach_all();
    println!("viewer: published {} messages", view.published);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn listen_addresses_parse_or_name_the_flag() {
        assert_eq!(
            parse_listen("127.0.0.1:8765").expect("valid"),
            ("127.0.0.1".to_string(), 8765)
        );
        assert_eq!(parse_listen("[::1]:0").expect("valid").0, "::1");
        for bad in ["8765", "host:", "host:99999", ":80"] {
            let e = parse_listen(bad).expect_err(bad).to_string();
            assert!(e.contains("--listen"), "{bad}: {e}");
        }
    }
}
