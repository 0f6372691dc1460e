//! The Zenoh wire form: `postcard(SCHEMA_VERSION, tag, message)`, one encoder and one decoder.

use crate::{
    ControllerTelemetry, Health, OBSTACLE_CAPACITY, ObstacleSet, Plan, VehicleState,
    VelocityCommand,
};
use serde::Serialize;
use serde::de::DeserializeOwned;

/// The wire schema version; a decoder refuses any other. 2: the health message carries the
/// plant's control-loop latency. 3: the telemetry carries the margin, the sides tried and the
/// dead time. 4: the health message carries the vehicle's mode and arming (vehicle link).
/// 5: the plan message.
pub const SCHEMA_VERSION: u16 = 7;

/// What every message type provides.
pub trait Message:
    Copy
    + std::fmt::Debug
    + Serialize
    + DeserializeOwned
    + iceoryx2::prelude::ZeroCopySend
    + Send
    + 'static
{
    /// Distinguishes message types on the wire.
    const TAG: u8;
    /// Short name (topic listings, logs).
    const NAME: &'static str;
    /// The sequence number, consecutive per publisher.
    fn seq(&self) -> u64;
    /// Which publisher it came from, where a topic can have several (0 otherwise): sequence
    /// numbers are counted per publisher.
    fn publisher(&self) -> u64;
    /// The simulated-time stamp \[s\].
    fn stamp_s(&self) -> f64;
    /// The publication wall-clock stamp \[ns\].
    fn wall_ns(&self) -> u64;
    /// Structural checks a decoded message must pass (codes, counts).
    fn check(&self) -> Result<(), DecodeError>;
}

/// Why bytes were refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// Another schema version.
    #[error("schema version {found}, expected {SCHEMA_VERSION}")]
    Version {
        /// The version found.
        found: u16,
    },
    /// Another message type.
    #[error("message tag {found}, expected {expected} ({name})")]
    Tag {
        /// The tag found.
        found: u8,
        /// The tag expected.
        expected: u8,
        /// The expected type.
        name: &'static str,
    },
    /// Not a valid postcard encoding of the message.
    #[error("malformed payload: {0}")]
    Malformed(String),
    /// Bytes after the message.
    #[error("{0} trailing bytes")]
    Trailing(usize),
    /// A field out of its domain.
    #[error("invalid field: {0}")]
    Invalid(String),
}

/// Encodes a message for the wire.
pub fn encode<T: Message>(msg: &T) -> Vec<u8> {
    // Serialising plain data into a Vec cannot fail.
    postcard::to_allocvec(&(SCHEMA_VERSION, T::TAG, msg)).unwrap_or_default()
}

/// Decodes wire bytes; refuses other versions and tags, malformed and trailing bytes, and
/// out-of-domain fields.
pub fn decode<T: Message>(bytes: &[u8]) -> Result<T, DecodeError> {
    let malformed = |e: postcard::Error| DecodeError::Malformed(e.to_string());
    let (version, rest): (u16, _) = postcard::take_from_bytes(bytes).map_err(malformed)?;
    if version != SCHEMA_VERSION {
        return Err(DecodeError::Version { found: version });
    }
    let (tag, rest): (u8, _) = postcard::take_from_bytes(rest).map_err(malformed)?;
    if tag != T::TAG {
        return Err(DecodeError::Tag {
            found: tag,
            expected: T::TAG,
            name: T::NAME,
        });
    }
    let (msg, rest): (T, _) = postcard::take_from_bytes(rest).map_err(malformed)?;
    if !rest.is_empty() {
        return Err(DecodeError::Trailing(rest.len()));
    }
    msg.check()?;
    Ok(msg)
}

fn code<E>(r: Result<E, crate::UnknownCode>) -> Result<(), DecodeError> {
    r.map(|_| ())
        .map_err(|e| DecodeError::Invalid(e.to_string()))
}

macro_rules! message {
    ($t:ty, $tag:literal, $name:literal, |$m:ident| $check:expr, publisher $publisher:expr) => {
        impl Message for $t {
            const TAG: u8 = $tag;
            const NAME: &'static str = $name;
            fn seq(&self) -> u64 {
                self.seq
            }
            #[allow(unused_variables)]
            fn publisher(&self) -> u64 {
                let $m = self;
                $publisher
            }
            fn stamp_s(&self) -> f64 {
                self.stamp_s
            }
            fn wall_ns(&self) -> u64 {
                self.wall_ns
            }
            fn check(&self) -> Result<(), DecodeError> {
                let $m = self;
                $check
            }
        }
    };
    ($t:ty, $tag:literal, $name:literal, |$m:ident| $check:expr) => {
        message!($t, $tag, $name, |$m| $check, publisher 0);
    };
}

message!(VehicleState, 1, "state", |m| code(m.source()));
message!(VelocityCommand, 2, "command", |m| code(m.mode()), publisher u64::from(m.source));
message!(
    ObstacleSet,
    3,
    "obstacles",
    |m| if m.count as usize <= OBSTACLE_CAPACITY {
        Ok(())
    } else {
        Err(DecodeError::Invalid(format!("obstacle count {}", m.count)))
    }
);
message!(ControllerTelemetry, 4, "telemetry", |m| code(m.outcome())
    .and(code(crate::CommandMode::from_code(m.mode))));
message!(
    Health,
    5,
    "health",
    |m| code(m.service())
        .and(code(m.state()))
        .and(code(m.vehicle_mode()))
        .and(if m.vehicle_armed <= 1 {
            Ok(())
        } else {
            Err(DecodeError::Invalid(format!(
                "health.vehicle_armed {}",
                m.vehicle_armed
            )))
        }),
    publisher(u64::from(m.service) << 32) | u64::from(m.pid)
);
message!(Plan, 6, "plan", |m| match m.problem() {
    None => Ok(()),
    Some(p) => Err(DecodeError::Invalid(p)),
});
