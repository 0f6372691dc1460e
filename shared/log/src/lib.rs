//! The log: an MCAP file with one channel per topic (`/hexa/<vehicle>/<topic>`, as
//! [`hexa_msgs::TopicName::channel`] spells it), each message
//! JSON-encoded with a JSON schema, so Foxglove and the `mcap` CLI open it as it is.
//!
//! Contract: [`Recorder`] finishes a chunk and flushes it to the file at least every
//! `flush_every` (one second by default), so a killed recorder loses at most that much; after
//! every flush the file is a valid MCAP file without a summary (any standard reader opens it,
//! seeking or not) and [`Recorder::finish`] adds the summary. [`read_log`] reads every whole
//! message of a file, including one whose writer was killed or that was cut, and reports
//! whether it was complete (had its summary); [`recover`] rewrites such a file as a complete
//! one.

#![warn(missing_docs)]

mod closed_file;
mod read;
mod recover;
mod schema;
mod write;

pub use read::{Log, LogError, is_finished, read_log, read_run_logs, read_run_logs_by_vehicle};
pub use recover::{Recovery, recover};
pub use schema::for_topic as json_schema;
pub use write::{Channel, EncodedChannel, Recorder, RecorderError};

/// The metadata record holding the scenario a run flew: keys [`SCENARIO_PATH_KEY`] (the file
/// it was loaded from) and [`SCENARIO_TOML_KEY`] (its text).
pub const SCENARIO_METADATA: &str = "hexa.scenario";
/// The scenario file's path in [`SCENARIO_METADATA`].
pub const SCENARIO_PATH_KEY: &str = "path";
/// The scenario file's TOML text in [`SCENARIO_METADATA`].
pub const SCENARIO_TOML_KEY: &str = "toml";
/// The metadata record saying how the run kept time: keys [`CLOCK_KEY`] (`lockstep` or
/// `realtime`) and [`SPEED_KEY`] (the real-time speed-up), so a report pairs a fleet's
/// vehicles by simulated time or by the wall clock as the run did.
pub const RUN_METADATA: &str = "hexa.run";
/// The clock in [`RUN_METADATA`].
pub const CLOCK_KEY: &str = "clock";
/// The speed-up in [`RUN_METADATA`].
pub const SPEED_KEY: &str = "speed";
