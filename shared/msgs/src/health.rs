//! Heartbeats: each service says who it is, how it is, and what its links have seen.

use crate::{UnknownCode, code_enum};
use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

code_enum!(
    /// Which service.
    ServiceKind, "health.service" {
        /// The simulator.
        PlantSim = 0,
        /// The obstacle publisher.
        ObstacleGen = 1,
        /// The NMPC.
        Controller = 2,
        /// The recorder.
        Logger = 3,
        /// An iceoryx2 ⇄ Zenoh bridge.
        Bridge = 4,
        /// The launcher and supervisor.
        Launcher = 5,
        /// The MAVLink link to an autopilot.
        VehicleLink = 6,
    }
);

code_enum!(
    /// How it is.
    HealthState, "health.state" {
        /// Starting up.
        Starting = 0,
        /// Working normally.
        Ok = 1,
        /// Working with stale or missing inputs.
        Degraded = 2,
        /// In its safe behaviour (the plant's hover on a command timeout).
        Failsafe = 3,
        /// Shutting down.
        Stopping = 4,
    }
);

/// A heartbeat.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[repr(C)]
#[type_name("hexa::Health")]
pub struct Health {
    /// Simulated time \[s\].
    pub stamp_s: f64,
    /// Wall-clock time of publication \[ns since the epoch\].
    pub wall_ns: u64,
    /// Sequence number, consecutive per publisher.
    pub seq: u64,
    /// Messages received on all subscriptions.
    pub received: u64,
    /// Messages dropped as malformed.
    pub malformed: u64,
    /// Messages missing by sequence gaps.
    pub gaps: u64,
    /// Messages published.
    pub published: u64,
    /// The plant's control-loop latency so far: commands received, each measured from the
    /// publication of the state it answers (solve and both transports included); zero for
    /// every other service. The four figures below are only meaningful when this is not zero.
    #[serde(default)]
    pub loop_latency_samples: u64,
    /// Median control-loop latency so far \[ms\].
    #[serde(default)]
    pub loop_latency_p50_ms: f64,
    /// 99th percentile of the control-loop latency so far \[ms\].
    #[serde(default)]
    pub loop_latency_p99_ms: f64,
    /// Largest control-loop latency so far \[ms\].
    #[serde(default)]
    pub loop_latency_max_ms: f64,
    /// Mean control-loop latency so far \[ms\].
    #[serde(default)]
    pub loop_latency_mean_ms: f64,
    /// [`ServiceKind`] code.
    pub service: u32,
    /// [`HealthState`] code.
    pub state: u32,
    /// Process id.
    pub pid: u32,
    /// Reserved, zero.
    pub reserved: u32,
}

impl Health {
    /// A heartbeat of `service` in `state` from process `pid`, stamped `stamp_s`, with every
    /// count and figure zero (the publisher fills in its own).
    pub fn new(service: ServiceKind, state: HealthState, pid: u32, stamp_s: f64) -> Self {
        Self {
            stamp_s,
            wall_ns: 0,
            seq: 0,
            received: 0,
            malformed: 0,
            gaps: 0,
            published: 0,
            loop_latency_samples: 0,
            loop_latency_p50_ms: 0.0,
            loop_latency_p99_ms: 0.0,
            loop_latency_max_ms: 0.0,
            loop_latency_mean_ms: 0.0,
            service: service.code(),
            state: state.code(),
            pid,
            reserved: 0,
        }
    }

    /// The service.
    pub fn service(&self) -> Result<ServiceKind, UnknownCode> {
        ServiceKind::from_code(self.service)
    }

    /// The state.
    pub fn state(&self) -> Result<HealthState, UnknownCode> {
        HealthState::from_code(self.state)
    }
}
