//! The messages hexa's services exchange, defined once.
//!
//! Every payload is a `#[repr(C)]`, fixed-size, `ZeroCopySend` struct with an explicit iceoryx2
//! type name, so it travels through shared memory without serialisation. Enumerations are
//! carried as `u32` codes with typed accessors (a rogue writer cannot plant an invalid enum).
//!
//! On the Zenoh wire a message is `postcard(SCHEMA_VERSION: u16, tag: u8, fields…)`; [`decode`]
//! is the one decoder: it rejects another schema version, another message's tag, malformed
//! bytes, trailing bytes and out-of-domain codes or counts, so a bad sample is counted and
//! dropped by the caller, never a panic.
//!
//! [`TopicName`] names every topic once ([`topic`] builds every key from it and a
//! [`VehicleId`]); [`Topic<T>`] pairs a name with its message type.

#![warn(missing_docs)]

mod command;
mod health;
mod obstacles;
mod plan;
mod state;
mod telemetry;
pub mod topic;
mod wire;

pub use command::{CommandMode, IMPLAUSIBLE_FACTOR, VelocityCommand, new_source_id};
pub use health::{Health, HealthState, ServiceKind, VehicleMode};
pub use obstacles::{OBSTACLE_CAPACITY, Obstacle, ObstacleSet};
pub use plan::{PLAN_CAPACITY, Plan, PlanTooLong};
pub use state::{StateSource, VehicleState};
pub use telemetry::{ControllerTelemetry, SolveOutcome};
pub use topic::{InvalidName, Topic, TopicName, TopicVisitor, VehicleId};
pub use wire::{DecodeError, Message, SCHEMA_VERSION, decode, encode};

/// A `u32` code that names no variant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("{what}: unknown code {code}")]
pub struct UnknownCode {
    /// The field.
    pub what: &'static str,
    /// The value found.
    pub code: u32,
}

/// Wall-clock time now in nanoseconds since the Unix epoch (for latency stamps; every process on
/// one host reads the same clock).
pub fn wall_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

macro_rules! code_enum {
    ($(#[$m:meta])* $name:ident, $what:literal { $($(#[$vm:meta])* $var:ident = $code:literal),+ $(,)? }) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
        #[serde(rename_all = "kebab-case")]
        pub enum $name { $($(#[$vm])* $var),+ }
        impl $name {
            /// The wire and shared-memory code.
            pub fn code(self) -> u32 { match self { $($name::$var => $code),+ } }
            /// The variant for a code.
            pub fn from_code(code: u32) -> Result<Self, $crate::UnknownCode> {
                match code { $($code => Ok($name::$var),)+ _ => Err($crate::UnknownCode { what: $what, code }) }
            }
        }
    };
}
pub(crate) use code_enum;
