//! Publish/subscribe for hexa behind one API, over two transports chosen by configuration:
//!
//! * **iceoryx2** — zero-copy shared memory between processes on one host: loaned samples,
//!   an event service beside each topic so subscribers block instead of polling, and a sweep
//!   of dead nodes' resources at start so a service killed with SIGKILL restarts at once;
//! * **Zenoh** — postcard-encoded messages between hosts (peer, client or router sessions from a
//!   json5 file or settings), with liveliness tokens so peers see each other come and go;
//! * a [`Bridge`] forwarding chosen topics between a host's iceoryx2 domain and Zenoh in each
//!   direction without echo loops.
//!
//! Contract: a [`Subscriber`] delivers messages in publication order; it counts what it
//! received, what it dropped as malformed (never a panic) and the sequence-number gaps, and
//! keeps the latest message with its age so callers can refuse stale data. Names and keys are
//! built in `hexa_msgs::topic` only ([`topics`] re-exports it).

#![warn(missing_docs)]

mod bridge;
mod bus;
#[cfg(feature = "cli")]
mod cli;
mod config;
mod error;
mod fleet;
mod iox;
mod stats;
pub mod topics;
mod zenoh_backend;

pub use bridge::{Bridge, BridgeConfig, RouteCounters};
pub use bus::{Bus, Publisher, Subscriber};
#[cfg(feature = "cli")]
pub use cli::TransportArgs;
pub use config::{
    BusConfig, ConfigError, IceoryxSettings, TransportKind, ZenohMode, ZenohSettings,
};
pub use error::BusError;
pub use fleet::FleetSubscriber;
pub use iox::{LOSSLESS_WAIT, SweepReport, list_nodes, readers_given_up, sweep_dead_nodes};
pub use stats::LinkStats;
pub use topics::{Topic, VehicleId};
pub use zenoh_backend::{PeerEvent, PeerWatch};

/// Silences iceoryx2's informational logging (call once at start; errors still print).
pub fn quiet_iceoryx_logs() {
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
}
