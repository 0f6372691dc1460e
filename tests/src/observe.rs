//! An observer inside the test process: a real bus node (iceoryx2 or Zenoh) subscribed to every
//! topic on a thread, recording what it sees so a fault test can measure detection and recovery
//! from the messages' simulated-time stamps. Used by `tests/faults.rs`, `tests/bad_input.rs`
//! and `tests/soak.rs`.

use hexa_bus::{Bus, BusConfig, IceoryxSettings, LinkStats, TransportKind, topics};
use hexa_msgs::{
    ControllerTelemetry, Health, HealthState, ServiceKind, TopicName, VehicleState, VelocityCommand,
};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// An obstacle set without its payload (stamp, sequence, count, first radius).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObstacleSeen {
    /// Simulated time of the set \[s\].
    pub stamp_s: f64,
    /// Sequence number.
    pub seq: u64,
    /// Obstacles in use.
    pub count: u32,
}

/// Everything seen so far, per topic, in arrival order.
#[derive(Debug, Default, Clone)]
pub struct Seen {
    /// `true_state` (every plant substep).
    pub true_state: Vec<VehicleState>,
    /// `state` (measured, each control period).
    pub state: Vec<VehicleState>,
    /// `command`.
    pub command: Vec<VelocityCommand>,
    /// `telemetry`.
    pub telemetry: Vec<ControllerTelemetry>,
    /// `health` of every service.
    pub health: Vec<Health>,
    /// `obstacles`.
    pub obstacles: Vec<ObstacleSeen>,
    /// `plan`: the stamp and the number of points of each.
    pub plan: Vec<(f64, u32)>,
    /// The observer's link counters, one per topic of [`STAT_TOPICS`] in its order.
    pub stats: [LinkStats; 7],
}

/// The topics of [`Seen::stats`], in its order.
pub const STAT_TOPICS: [TopicName; 7] = TopicName::ALL;

impl Seen {
    /// The simulated time now: the newest true-state stamp (0 before the plant starts).
    pub fn now_s(&self) -> f64 {
        self.true_state.last().map_or(0.0, |s| s.stamp_s)
    }

    /// Ticks on which the controller refused the state (non-finite, implausible or stale).
    pub fn refused_ticks(&self) -> usize {
        self.telemetry
            .iter()
            .filter(|t| t.outcome == hexa_msgs::SolveOutcome::StateRefused.code())
            .count()
    }

    /// The link counters of every topic but `health`, with the topic's name: health has one
    /// publisher per service, so its sequence numbers interleave and its gaps count nothing.
    pub fn sequenced_stats(&self) -> impl Iterator<Item = (TopicName, &LinkStats)> {
        STAT_TOPICS
            .into_iter()
            .zip(&self.stats)
            .filter(|(name, _)| *name != TopicName::Health)
    }

    /// Health messages of one service.
    pub fn health_of(&self, kind: ServiceKind) -> impl Iterator<Item = &Health> {
        self.health
            .iter()
            .filter(move |h| h.service().is_ok_and(|k| k == kind))
    }

    /// The first health message of `kind` in `state` published after wall time `after_ns`.
    pub fn first_health(
        &self,
        kind: ServiceKind,
        state: HealthState,
        after_ns: u64,
    ) -> Option<&Health> {
        self.health_of(kind)
            .find(|h| h.wall_ns > after_ns && h.state().is_ok_and(|s| s == state))
    }
}

/// The observer thread and what it has seen.
pub struct Observer {
    seen: Arc<Mutex<Seen>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<anyhow::Result<()>>>,
}

/// The bus configuration of an iceoryx2 domain.
pub fn iceoryx(domain: &str) -> BusConfig {
    BusConfig {
        transport: TransportKind::Iceoryx2,
        iceoryx2: IceoryxSettings::new(domain, false),
        ..BusConfig::default()
    }
}

/// The bus configuration of a Zenoh peer connecting to `endpoint`.
pub fn zenoh_peer(endpoint: &str) -> BusConfig {
    BusConfig {
        transport: TransportKind::Zenoh,
        zenoh: hexa_bus::ZenohSettings {
            mode: Some(hexa_bus::ZenohMode::Peer),
            connect: vec![endpoint.to_string()],
            ..Default::default()
        },
        ..BusConfig::default()
    }
}

fn lock(seen: &Mutex<Seen>) -> std::sync::MutexGuard<'_, Seen> {
    // A panic elsewhere in the test poisons the lock; the data is still what was seen.
    seen.lock().unwrap_or_else(|e| e.into_inner())
}

impl Observer {
    /// Opens node `node` on `config` and starts recording every topic.
    pub fn start(config: BusConfig, node: &str) -> Self {
        hexa_bus::quiet_iceoryx_logs();
        let seen = Arc::new(Mutex::new(Seen::default()));
        let stop = Arc::new(AtomicBool::new(false));
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        let (s, st, node) = (seen.clone(), stop.clone(), node.to_string());
        let thread = std::thread::spawn(move || -> anyhow::Result<()> {
            let bus = Bus::open(&config, &node)?;
            let mut true_state = bus.subscriber(topics::TRUE_STATE)?;
            let mut state = bus.subscriber(topics::STATE)?;
            let mut command = bus.subscriber(topics::COMMAND)?;
            let mut telemetry = bus.subscriber(topics::TELEMETRY)?;
            let mut health = bus.subscriber(topics::HEALTH)?;
            let mut obstacles = bus.subscriber(topics::OBSTACLES)?;
            let mut plan = bus.subscriber(topics::PLAN)?;
            let _ = ready_tx.send(());
            while !st.load(Ordering::Relaxed) {
                let first = true_state.recv_timeout(Duration::from_millis(5))?;
                let mut g = lock(&s);
                g.true_state.extend(first);
                while let Some(m) = true_state.try_recv()? {
                    g.true_state.push(m);
                }
                while let Some(m) = state.try_recv()? {
                    g.state.push(m);
                }
                while let Some(m) = command.try_recv()? {
                    g.command.push(m);
                }
                while let Some(m) = telemetry.try_recv()? {
                    g.telemetry.push(m);
                }
                while let Some(m) = health.try_recv()? {
                    g.health.push(m);
                }
                while let Some(m) = obstacles.try_recv()? {
                    g.obstacles.push(ObstacleSeen {
                        stamp_s: m.stamp_s,
                        seq: m.seq,
                        count: m.count,
                    });
                }
                while let Some(m) = plan.try_recv()? {
                    g.plan.push((m.stamp_s, m.count));
                }
                g.stats = STAT_TOPICS.map(|topic| match topic {
                    TopicName::State => state.stats().clone(),
                    TopicName::TrueState => true_state.stats().clone(),
                    TopicName::Command => command.stats().clone(),
                    TopicName::Obstacles => obstacles.stats().clone(),
                    TopicName::Telemetry => telemetry.stats().clone(),
                    TopicName::Health => health.stats().clone(),
                    TopicName::Plan => plan.stats().clone(),
                });
            }
            Ok(())
        });
        ready_rx
            .recv_timeout(Duration::from_secs(20))
            .expect("the observer's bus node opens");
        Self {
            seen,
            stop,
            thread: Some(thread),
        }
    }

    /// Runs `f` on what has been seen so far.
    pub fn with<R>(&self, f: impl FnOnce(&Seen) -> R) -> R {
        f(&lock(&self.seen))
    }

    /// A copy of what has been seen so far.
    pub fn snapshot(&self) -> Seen {
        lock(&self.seen).clone()
    }

    /// Polls `f` every 10 ms until it returns `Some`, for at most `timeout` (a guard against a
    /// hang, not a timing claim); panics with `what` on the deadline.
    pub fn wait_for<R>(
        &self,
        what: &str,
        timeout: Duration,
        mut f: impl FnMut(&Seen) -> Option<R>,
    ) -> R {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(r) = f(&lock(&self.seen)) {
                return r;
            }
            assert!(
                Instant::now() < deadline,
                "timed out ({timeout:?}) waiting for {what}"
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Waits until the simulated time reaches `t_s`.
    pub fn wait_sim(&self, t_s: f64, timeout: Duration) -> f64 {
        self.wait_for(&format!("simulated time {t_s} s"), timeout, |s| {
            (s.now_s() >= t_s).then(|| s.now_s())
        })
    }

    /// Stops the thread and returns everything seen.
    pub fn finish(mut self) -> Seen {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            match t.join() {
                Ok(r) => r.expect("the observer ran without a bus error"),
                Err(_) => panic!("the observer thread panicked"),
            }
        }
        lock(&self.seen).clone()
    }
}

impl Drop for Observer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
