//! The iceoryx2 backend: zero-copy publish/subscribe in shared memory, with an event service
//! beside each topic so subscribers block until data arrives instead of polling.
//!
//! Every hexa process opens a topic with the same quality of service (below; a lossless
//! domain's topics do not overflow), so whichever starts first creates it and the others open
//! it. Dead nodes' leftovers are swept when a node
//! is created and when a service is opened, so a service killed with SIGKILL restarts at once.

use crate::VehicleId;
use crate::error::BusError;
use crate::topics::TopicName;
use hexa_msgs::Message;
use iceoryx2::identifiers::UniquePublisherId;
use iceoryx2::node::NodeView;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::{BackpressureAction, BackpressureInfo};
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use iceoryx2::waitset::WaitSetRunResult;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The service flavour: ports may move between threads (the bridge runs one per route).
pub(crate) type Svc = ipc_threadsafe::Service;

/// Publishers per topic: the owner, a restarted owner whose predecessor is not yet swept, a bridge.
const MAX_PUBLISHERS: usize = 8;
/// Subscribers per topic (controller, logger, bridges, tools).
const MAX_SUBSCRIBERS: usize = 16;
/// Subscribers of a vehicle's `plan`: every other vehicle's controller in a fleet, the
/// logger, bridges and tools (a fleet of up to 64 vehicles on one host).
const MAX_PLAN_SUBSCRIBERS: usize = 72;
/// Nodes per topic.
const MAX_NODES: usize = 32;
/// Samples a subscriber can hold unread before the oldest is overwritten (counted as a gap):
/// a topic published once a control period holds 512 periods.
///
/// The slowest reader sets the depth: the logger drains every subscription in passes, and a
/// lockstep run is not paced by it, so the depth is the lag (in control periods) a descheduled
/// logger survives without a loss. A publisher's data segment is sized for every subscriber's
/// full buffer but shared memory is touched only by samples in flight (iceoryx2 reuses the
/// most recently freed sample first), so a deep buffer costs memory only while a reader lags.
const BUFFER: usize = 512;
/// A plan subscriber's buffer (one plan a period): 128 periods. The plan's data segment is
/// sized for [`MAX_PLAN_SUBSCRIBERS`] readers, so 128 keeps sixteen vehicles' plans within a
/// container's 256 MB of shared memory even were every buffer full.
const PLAN_BUFFER: usize = 128;
/// The true-state buffer: the plant publishes one each substep (ten a period at the default
/// rates), so it holds as many periods as the plan's.
const TRUE_STATE_BUFFER: usize = 2048;
/// A late subscriber receives the last sample.
const HISTORY: usize = 1;
/// In a lossless domain, how long a publisher waits for a subscriber whose buffer is full.
/// One that stays full this long (a dead or stopped reader) is given up: the publisher no
/// longer waits for it, and while it is full the new samples are dropped for it alone, so the
/// run goes on.
pub const LOSSLESS_WAIT: Duration = Duration::from_secs(2);
/// Shorter waits are not handed to the wait set (see `IoxSubscriber::recv_timeout`).
const MIN_WAIT: Duration = Duration::from_micros(5);

/// The iceoryx2 side of a process: its node in one domain.
pub(crate) struct IoxContext {
    pub(crate) node: Arc<Node<Svc>>,
}

/// What a sweep of dead nodes found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SweepReport {
    /// Dead nodes whose resources were removed.
    pub cleaned: u64,
    /// Dead nodes that could not be cleaned (permissions, another process cleaning).
    pub failed: u64,
}

/// Removes the stale resources of every dead node in the domain of `config`.
pub fn sweep_dead_nodes(config: &iceoryx2::config::Config) -> Result<SweepReport, BusError> {
    let mut report = SweepReport::default();
    Node::<Svc>::list(config, |state| {
        if let NodeState::Dead(view) = state {
            match view.try_remove_stale_resources() {
                Ok(()) => report.cleaned += 1,
                Err(iceoryx2::node::NodeCleanupFailure::ResourcesAlreadyCleanedUp) => {}
                Err(_) => report.failed += 1,
            }
        }
        CallbackProgression::Continue
    })
    .map_err(|e| BusError::iox("listing nodes", e))?;
    Ok(report)
}

impl IoxContext {
    pub(crate) fn open(
        config: &iceoryx2::config::Config,
        node_name: &str,
    ) -> Result<Self, BusError> {
        sweep_dead_nodes(config)?;
        let name = NodeName::new(node_name).map_err(|e| BusError::iox("node name", e))?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Svc>()
            .map_err(|e| BusError::iox("creating the node", e))?;
        restrict_node_counter(config);
        Ok(Self {
            node: Arc::new(node),
        })
    }

    /// False in a lossless domain (its topics do not overwrite a full subscriber's oldest sample).
    fn safe_overflow(&self) -> bool {
        self.node
            .config()
            .defaults
            .publish_subscribe
            .enable_safe_overflow
    }

    fn service_name(&self, vehicle: &VehicleId, topic: TopicName) -> Result<ServiceName, BusError> {
        ServiceName::new(&topic.key(vehicle)).map_err(|e| BusError::iox("service name", e))
    }

    fn pubsub<T: Message>(
        &self,
        vehicle: &VehicleId,
        topic: TopicName,
    ) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<Svc, T, ()>, BusError>
    {
        let name = self.service_name(vehicle, topic)?;
        // Every process opens a topic with the same quality of service; a fleet's plans are
        // read by every other vehicle.
        let (max_subscribers, buffer) = match topic {
            TopicName::Plan => (MAX_PLAN_SUBSCRIBERS, PLAN_BUFFER),
            TopicName::TrueState => (MAX_SUBSCRIBERS, TRUE_STATE_BUFFER),
            _ => (MAX_SUBSCRIBERS, BUFFER),
        };
        // A crash during another process's creation of this service can leave it half made
        // for a moment (iceoryx2#1584): retry briefly after sweeping dead nodes.
        let mut last = None;
        for attempt in 0..5 {
            match self
                .node
                .service_builder(&name)
                .publish_subscribe::<T>()
                .max_publishers(MAX_PUBLISHERS)
                .max_subscribers(max_subscribers)
                .max_nodes(MAX_NODES.max(max_subscribers + MAX_PUBLISHERS))
                .subscriber_max_buffer_size(buffer)
                .history_size(HISTORY)
                .enable_safe_overflow(self.safe_overflow())
                .open_or_create()
            {
                Ok(f) => return Ok(f),
                Err(PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
                    PublishSubscribeOpenError::IncompatibleOverflowBehavior,
                )) => {
                    return Err(BusError::iox(
                        "opening the topic",
                        format!(
                            "{name} is {} in this domain, and this process is not: every \
                             process of a domain passes --lossless (hexa run does in lockstep), \
                             or none does",
                            if self.safe_overflow() {
                                "lossless"
                            } else {
                                "overflowing"
                            }
                        ),
                    ));
                }
                Err(e) => {
                    last = Some(e);
                    let _ = sweep_dead_nodes(self.node.config());
                    std::thread::sleep(Duration::from_millis(20 << attempt));
                }
            }
        }
        Err(BusError::iox(
            "opening the topic",
            last.map_or_else(|| "unknown".to_string(), |e| format!("{e:?}")),
        ))
    }

    fn event(
        &self,
        vehicle: &VehicleId,
        topic: TopicName,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<Svc>, BusError> {
        let name = self.service_name(vehicle, topic)?;
        self.node
            .service_builder(&name)
            .event()
            .max_notifiers(MAX_PUBLISHERS * 2)
            .max_listeners(MAX_PLAN_SUBSCRIBERS.max(MAX_SUBSCRIBERS * 2))
            .max_nodes(MAX_NODES.max(MAX_PLAN_SUBSCRIBERS + MAX_PUBLISHERS))
            .open_or_create()
            .map_err(|e| BusError::iox("opening the topic's event service", e))
    }

    /// A publisher on `vehicle`'s `topic`.
    pub(crate) fn publisher_of<T: Message>(
        &self,
        vehicle: &VehicleId,
        topic: TopicName,
    ) -> Result<IoxPublisher<T>, BusError> {
        let service = self.pubsub::<T>(vehicle, topic)?;
        let builder = service.publisher_builder().max_loaned_samples(4);
        let builder = if self.safe_overflow() {
            builder
        } else {
            let given_up = GivenUp::default();
            builder
                .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
                .set_backpressure_handler(move |info: &BackpressureInfo| given_up.action(info))
        };
        let publisher = builder
            .create()
            .map_err(|e| BusError::iox("creating a publisher", e))?;
        let notifier = self
            .event(vehicle, topic)?
            .notifier_builder()
            .create()
            .map_err(|e| BusError::iox("creating a notifier", e))?;
        Ok(IoxPublisher {
            publisher,
            notifier,
            _node: self.node.clone(),
        })
    }

    /// A subscriber to `vehicle`'s `topic`.
    pub(crate) fn subscriber_of<T: Message>(
        &self,
        vehicle: &VehicleId,
        topic: TopicName,
    ) -> Result<IoxSubscriber<T>, BusError> {
        let subscriber = self
            .pubsub::<T>(vehicle, topic)?
            .subscriber_builder()
            .create()
            .map_err(|e| BusError::iox("creating a subscriber", e))?;
        let listener = self
            .event(vehicle, topic)?
            .listener_builder()
            .create()
            .map_err(|e| BusError::iox("creating a listener", e))?;
        let waitset = WaitSetBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Svc>()
            .map_err(|e| BusError::iox("creating a wait set", e))?;
        Ok(IoxSubscriber {
            subscriber,
            listener,
            waitset,
            _node: self.node.clone(),
        })
    }
}

/// Subscribers given up by this process's lossless publishers, all topics together
/// ([`readers_given_up`]).
static READERS_GIVEN_UP: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// How many subscribers this process's lossless publishers have given up waiting for (each
/// stayed full for [`LOSSLESS_WAIT`]); a service's heartbeat carries it.
pub fn readers_given_up() -> u64 {
    READERS_GIVEN_UP.load(std::sync::atomic::Ordering::Relaxed)
}

/// A lossless publisher's patience: it waits for a full subscriber up to [`LOSSLESS_WAIT`],
/// then gives that subscriber up for good (it no longer waits for it; what it does not read
/// is discarded for it alone, the publisher warns once, and [`readers_given_up`] counts it).
#[derive(Default)]
struct GivenUp {
    subscribers: std::sync::Mutex<Vec<u128>>,
}

impl GivenUp {
    fn action(&self, info: &BackpressureInfo) -> BackpressureAction {
        let Ok(mut given_up) = self.subscribers.lock() else {
            return BackpressureAction::DiscardData;
        };
        if given_up.contains(&info.receiver_port_id) {
            return BackpressureAction::DiscardData;
        }
        if info.elapsed_time < LOSSLESS_WAIT {
            return BackpressureAction::Retry;
        }
        given_up.push(info.receiver_port_id);
        READERS_GIVEN_UP.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        // On a line of its own: a progress line may be open on the same terminal.
        eprintln!(
            "\nhexa-bus: a subscriber stayed full for {:.1} s: no longer waiting for it (its \
             samples are dropped from now on)",
            info.elapsed_time.as_secs_f64()
        );
        BackpressureAction::DiscardData
    }
}

/// Publishes `T` on one topic and wakes the listeners.
pub(crate) struct IoxPublisher<T: Message> {
    publisher: Publisher<Svc, T, ()>,
    notifier: Notifier<Svc>,
    _node: Arc<Node<Svc>>,
}

impl<T: Message> IoxPublisher<T> {
    pub(crate) fn publish(&self, msg: &T) -> Result<(), BusError> {
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| BusError::iox("loaning a sample", e))?;
        sample
            .write_payload(*msg)
            .send()
            .map_err(|e| BusError::iox("sending", e))?;
        self.notifier
            .notify()
            .map_err(|e| BusError::iox("notifying", e))?;
        Ok(())
    }

    pub(crate) fn id(&self) -> UniquePublisherId {
        self.publisher.id()
    }
}

/// Receives `T` from one topic, blocking on the topic's event service.
///
/// The wait goes through a [`WaitSet`] (iceoryx2's reactor: `epoll_wait`, whole milliseconds
/// rounded up, on high-resolution timers), not `Listener::timed_wait`: that one sets
/// `SO_RCVTIMEO`, which the kernel rounds up to whole scheduler ticks (HZ), so a plant pacing
/// 2 ms substeps would oversleep and integrate them in bursts. `hexa bench-transport
/// --probe-only` prints what a wait takes on the machine at hand.
pub(crate) struct IoxSubscriber<T: Message> {
    subscriber: Subscriber<Svc, T, ()>,
    listener: Listener<Svc>,
    waitset: WaitSet<Svc>,
    _node: Arc<Node<Svc>>,
}

impl<T: Message> IoxSubscriber<T> {
    /// The next sample and its publisher, if one is waiting.
    pub(crate) fn try_recv(&self) -> Result<Option<(T, UniquePublisherId)>, BusError> {
        match self.subscriber.receive() {
            Ok(Some(sample)) => Ok(Some((*sample.payload(), sample.origin()))),
            Ok(None) => Ok(None),
            Err(e) => Err(BusError::iox("receiving", e)),
        }
    }

    /// The next sample, waiting up to `timeout` for one.
    pub(crate) fn recv_timeout(
        &self,
        timeout: Duration,
    ) -> Result<Option<(T, UniquePublisherId)>, BusError> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(s) = self.try_recv()? {
                return Ok(Some(s));
            }
            let now = Instant::now();
            // A wait shorter than a few microseconds is not worth a system call.
            if now + MIN_WAIT >= deadline {
                return Ok(None);
            }
            let woke = {
                let _attached = self
                    .waitset
                    .attach_notification(&self.listener)
                    .map_err(|e| BusError::iox("attaching the listener", e))?;
                self.waitset.wait_and_process_once_with_timeout(
                    |_| CallbackProgression::Stop,
                    deadline - now,
                )
            };
            match woke {
                // A signal (SIGTERM, SIGINT) interrupted the wait: return so the caller can
                // look at its stop flag.
                Ok(WaitSetRunResult::Interrupt | WaitSetRunResult::TerminationRequest) => {
                    return self.try_recv();
                }
                Ok(_) => {}
                Err(e) => return Err(BusError::iox("waiting", e)),
            }
            // Consume the wake-ups, so the next wait blocks until a new one.
            self.listener
                .try_wait(|_| {})
                .map_err(|e| BusError::iox("consuming wake-ups", e))?;
        }
    }
}

/// The ids of live and dead nodes in a domain (for tools and tests).
pub fn list_nodes(config: &iceoryx2::config::Config) -> Result<(usize, usize), BusError> {
    let (mut alive, mut dead) = (0, 0);
    Node::<Svc>::list(config, |state| {
        match state {
            NodeState::Alive(v) => {
                let _ = v.id();
                alive += 1
            }
            NodeState::Dead(_) => dead += 1,
            _ => {}
        }
        CallbackProgression::Continue
    })
    .map_err(|e| BusError::iox("listing nodes", e))?;
    Ok((alive, dead))
}

/// iceoryx2 keeps a domain's node counter in a file of its root path
/// (`<prefix>node.<version>.global_mgmt` in `/dev/shm`) that it creates writable by every user,
/// so that any user's processes can create nodes in the domain. Every hexa service of a
/// domain runs as one user, so the file is closed to the others (mode 0600) by whichever
/// service owns it: a stranger could otherwise reset the counter and make node creation fail
/// (`UnableToGenerateUniqueNodeId`). Best effort: a file this user does not own is left alone.
fn restrict_node_counter(config: &iceoryx2::config::Config) {
    use std::os::unix::fs::PermissionsExt;
    let root = std::path::PathBuf::from(config.global.root_path().to_string());
    let prefix = config.global.prefix.to_string();
    let Ok(entries) = std::fs::read_dir(&root) else {
        return;
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let name = name.to_string_lossy();
        if name.starts_with(&prefix) && name.ends_with(".global_mgmt") {
            let path = entry.path();
            let open_to_others =
                std::fs::metadata(&path).is_ok_and(|m| m.permissions().mode() & 0o077 != 0);
            if open_to_others {
                let _ = std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600));
            }
        }
    }
}
