//! What every hexa service shares:
//!
//! * [`ServiceArgs`] — the common flags (`--scenario`, `--clock`, `--speed`, `--config`, the
//!   transport flags) and the service configuration file they override;
//! * [`Clock`] — `realtime` (wall clock, optionally `--speed K` faster) or `lockstep` (the
//!   plant steps only when the command for the current tick has arrived);
//! * [`StopFlag`] — SIGINT/SIGTERM turn into a flag, so services stop cleanly and exit 0;
//! * [`Heartbeat`] — the health message each service publishes once per second;
//! * [`CommandGate`] — what a vehicle lets through of its commands: one source at a time,
//!   inside its envelope;
//! * [`defaults`] — the services' default settings, named once;
//! * [`ServiceName`] — the stack's services: names, start/stop order, restart policy.
//!
//! Conversions between messages and the numerics live in `hexa-convert`, not here.

#![warn(missing_docs)]

mod args;
mod command_gate;
pub mod defaults;
mod heartbeat;
mod service_name;

pub use args::{BusArgs, Clock, ServiceArgs, ServiceConfig};
pub use command_gate::{CommandEnvelope, CommandGate, GateCounts, Refusal, TOLERANCE, Verdict};
pub use heartbeat::Heartbeat;
pub use service_name::{RestartPolicy, ServiceName};

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Set when SIGINT or SIGTERM arrives.
#[derive(Clone)]
pub struct StopFlag(Arc<AtomicBool>);

impl StopFlag {
    /// Registers SIGINT and SIGTERM.
    pub fn install() -> anyhow::Result<Self> {
        let flag = Arc::new(AtomicBool::new(false));
        signal_hook::flag::register(signal_hook::consts::SIGTERM, flag.clone())?;
        signal_hook::flag::register(signal_hook::consts::SIGINT, flag.clone())?;
        Ok(Self(flag))
    }

    /// True once a stop was requested.
    pub fn is_set(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }

    /// Requests a stop from inside the process.
    pub fn set(&self) {
        self.0.store(true, Ordering::Relaxed);
    }
}

/// Runs a service's `run` and maps the result to an exit code: errors go to stderr and exit 1
/// (a failed service never looks healthy to a supervisor).
pub fn exit_with(name: &str, result: anyhow::Result<()>) -> std::process::ExitCode {
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{name}: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
