//! Every iceoryx2 service name and Zenoh key expression, built here and nowhere else.
//!
//! Layout: `hexa/<vehicle>/<topic>` for data and `hexa/<vehicle>/alive/<node>` for liveliness,
//! the same strings on both transports.

use hexa_msgs::{ControllerTelemetry, Health, Message, ObstacleSet, VehicleState, VelocityCommand};
use serde::{Deserialize, Serialize};
use std::marker::PhantomData;

/// A vehicle's identifier: `[A-Za-z0-9_-]{1,32}`.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct VehicleId(String);

/// An identifier with characters outside `[A-Za-z0-9_-]` or of a bad length.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid name {0:?}: use 1 to 32 characters of [A-Za-z0-9_-]")]
pub struct InvalidName(pub String);

pub(crate) fn check_name(s: &str) -> Result<(), InvalidName> {
    let ok = !s.is_empty()
        && s.len() <= 32
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
    if ok {
        Ok(())
    } else {
        Err(InvalidName(s.to_string()))
    }
}

impl VehicleId {
    /// Checks and wraps a vehicle id.
    pub fn new(s: &str) -> Result<Self, InvalidName> {
        check_name(s)?;
        Ok(Self(s.to_string()))
    }

    /// The id.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl Default for VehicleId {
    fn default() -> Self {
        Self("hexa1".to_string())
    }
}

impl TryFrom<String> for VehicleId {
    type Error = InvalidName;
    fn try_from(s: String) -> Result<Self, InvalidName> {
        Self::new(&s)
    }
}

impl From<VehicleId> for String {
    fn from(v: VehicleId) -> String {
        v.0
    }
}

impl std::fmt::Display for VehicleId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// A topic carrying messages of type `T`.
#[derive(Debug)]
pub struct Topic<T> {
    name: &'static str,
    _type: PhantomData<fn() -> T>,
}

impl<T> Clone for Topic<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for Topic<T> {}

impl<T: Message> Topic<T> {
    const fn new(name: &'static str) -> Self {
        Self {
            name,
            _type: PhantomData,
        }
    }

    /// The topic's last path segment.
    pub fn name(&self) -> &'static str {
        self.name
    }
}

/// The measured state, plant → controller.
pub const STATE: Topic<VehicleState> = Topic::new("state");
/// The true state, plant → logger (metrics).
pub const TRUE_STATE: Topic<VehicleState> = Topic::new("true_state");
/// The velocity command, controller → plant.
pub const COMMAND: Topic<VelocityCommand> = Topic::new("command");
/// The obstacles, obstacle-gen → controller.
pub const OBSTACLES: Topic<ObstacleSet> = Topic::new("obstacles");
/// The NMPC's telemetry, controller → logger.
pub const TELEMETRY: Topic<ControllerTelemetry> = Topic::new("telemetry");
/// Heartbeats of every service.
pub const HEALTH: Topic<Health> = Topic::new("health");

/// Names of every topic, for configuration files and the bridge.
pub const ALL_TOPICS: [&str; 6] = [
    "state",
    "true_state",
    "command",
    "obstacles",
    "telemetry",
    "health",
];

/// `hexa/<vehicle>/<topic>`: the iceoryx2 service name and the Zenoh key expression.
pub fn data_key(vehicle: &VehicleId, topic: &str) -> String {
    format!("hexa/{vehicle}/{topic}")
}

/// `hexa/<vehicle>/alive/<node>`: a node's liveliness token.
pub fn liveliness_key(vehicle: &VehicleId, node: &str) -> String {
    format!("hexa/{vehicle}/alive/{node}")
}

/// `hexa/<vehicle>/alive/*`: every node of a vehicle.
pub fn liveliness_pattern(vehicle: &VehicleId) -> String {
    format!("hexa/{vehicle}/alive/*")
}

/// The node name at the end of a liveliness key.
pub fn node_of_liveliness_key(key: &str) -> Option<&str> {
    key.rsplit_once("/alive/").map(|(_, node)| node)
}
