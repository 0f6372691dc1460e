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
        /// The live viewer (Foxglove WebSocket server).
        Viewer = 7,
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

code_enum!(
    /// A vehicle's flight mode, as its autopilot reports it (PX4 and ArduPilot modes mapped to
    /// what they do), in the health of the services that speak to one.
    VehicleMode, "health.vehicle_mode" {
        /// Not a vehicle's health (every service but the vehicle link and a simulated
        /// autopilot).
        None = 0,
        /// No heartbeat from the autopilot yet.
        Unknown = 1,
        /// Manual or assisted flight (PX4 MANUAL, POSCTL, …; ArduPilot STABILIZE, …).
        Manual = 2,
        /// Position hold (PX4 Hold, ArduPilot LOITER or BRAKE).
        Hold = 3,
        /// Flying external setpoints (PX4 OFFBOARD, ArduPilot GUIDED).
        Offboard = 4,
        /// Taking off.
        Takeoff = 5,
        /// Landing.
        Land = 6,
        /// Returning to launch.
        ReturnToLaunch = 7,
        /// Any other mode.
        Other = 8,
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
    /// [`VehicleMode`] code: the vehicle's mode per its autopilot (`None` for services that
    /// speak to no vehicle).
    #[serde(default)]
    pub vehicle_mode: u32,
    /// 1 when the autopilot reports the vehicle armed, else 0.
    #[serde(default)]
    pub vehicle_armed: u32,
    /// Distinct command sources seen (the services that take commands; zero elsewhere).
    #[serde(default)]
    pub command_sources: u32,
    /// Inputs refused for their values: non-finite, or a command beyond its envelope.
    #[serde(default)]
    pub refused: u64,
    /// Commands bounded to the vehicle's envelope (input limits, rate limits) before use.
    #[serde(default)]
    pub clamped: u64,
    /// Commands from a source other than the one in control, ignored.
    #[serde(default)]
    pub foreign: u64,
    /// Subscribers this process's lossless publishers gave up waiting for: each stayed full
    /// for the bus's lossless wait (a stopped or dead reader) and misses what follows.
    #[serde(default)]
    pub readers_given_up: u64,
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
            vehicle_mode: VehicleMode::None.code(),
            vehicle_armed: 0,
            command_sources: 0,
            refused: 0,
            clamped: 0,
            foreign: 0,
            readers_given_up: 0,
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

    /// The vehicle's mode.
    pub fn vehicle_mode(&self) -> Result<VehicleMode, UnknownCode> {
        VehicleMode::from_code(self.vehicle_mode)
    }
}
