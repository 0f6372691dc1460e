//! The health message each service publishes once per second (and on every state change).

use hexa_bus::{Bus, LinkStats, Publisher, topics};
use hexa_msgs::{Health, HealthState, ServiceKind, wall_ns};
use std::time::{Duration, Instant};

/// Publishes a service's heartbeat.
pub struct Heartbeat {
    publisher: Publisher<Health>,
    service: ServiceKind,
    state: HealthState,
    seq: u64,
    last: Option<Instant>,
}

impl Heartbeat {
    /// A heartbeat for `service` on `bus`.
    pub fn new(bus: &Bus, service: ServiceKind) -> Result<Self, hexa_bus::BusError> {
        Ok(Self {
            publisher: bus.publisher(topics::HEALTH)?,
            service,
            state: HealthState::Starting,
            seq: 0,
            last: None,
        })
    }

    /// Publishes when a second has passed or the state changed. `links` are the service's
    /// subscriptions' counters; `published` its messages sent.
    pub fn beat(
        &mut self,
        stamp_s: f64,
        state: HealthState,
        links: &[&LinkStats],
        published: u64,
    ) -> Result<(), hexa_bus::BusError> {
        self.beat_with(stamp_s, state, links, published, |_| {})
    }

    /// [`beat`](Self::beat), with `fill` adding the service's own figures to the message (the
    /// plant's control-loop latency); it runs only when a heartbeat is published.
    pub fn beat_with(
        &mut self,
        stamp_s: f64,
        state: HealthState,
        links: &[&LinkStats],
        published: u64,
        fill: impl FnOnce(&mut Health),
    ) -> Result<(), hexa_bus::BusError> {
        let due = self
            .last
            .is_none_or(|t| t.elapsed() >= Duration::from_secs(1));
        if !due && state == self.state {
            return Ok(());
        }
        self.state = state;
        self.last = Some(Instant::now());
        let mut msg = Health {
            wall_ns: wall_ns(),
            seq: self.seq,
            received: links.iter().map(|l| l.received).sum(),
            malformed: links.iter().map(|l| l.malformed).sum(),
            gaps: links.iter().map(|l| l.gaps).sum(),
            published,
            readers_given_up: hexa_bus::readers_given_up(),
            ..Health::new(self.service, state, std::process::id(), stamp_s)
        };
        fill(&mut msg);
        self.seq += 1;
        self.publisher.publish(&msg)
    }
}
