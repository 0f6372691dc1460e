//! Reading the log back into typed messages.

use hexa_msgs::{ControllerTelemetry, Health, ObstacleSet, VehicleState, VelocityCommand};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Why a log could not be read.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// The file could not be read.
    #[error("cannot read log {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// Not an MCAP file.
    #[error("log {path} is not an MCAP file: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// The reader's message.
        message: String,
    },
}

/// A log's messages by topic (the last path segment), in file order.
#[derive(Debug, Default)]
pub struct Log {
    /// Measured states.
    pub state: Vec<VehicleState>,
    /// True states.
    pub true_state: Vec<VehicleState>,
    /// Commands.
    pub command: Vec<VelocityCommand>,
    /// Obstacle sets.
    pub obstacles: Vec<ObstacleSet>,
    /// Controller telemetry.
    pub telemetry: Vec<ControllerTelemetry>,
    /// Heartbeats.
    pub health: Vec<Health>,
    /// Messages per MCAP topic.
    pub counts: BTreeMap<String, u64>,
    /// Metadata records by name (the last of each name wins).
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// Messages that did not parse (should be 0).
    pub unreadable: u64,
    /// False when the file ends without its summary (the writer was killed).
    pub complete: bool,
}

/// Reads every whole message of the log at `path`.
pub fn read_log(path: &Path) -> Result<Log, LogError> {
    let bytes = std::fs::read(path).map_err(|source| LogError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let stream = mcap::MessageStream::new(&bytes).map_err(|e| LogError::Format {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let mut log = Log {
        complete: true,
        ..Log::default()
    };
    for item in stream {
        let msg = match item {
            Ok(m) => m,
            Err(_) => {
                // A truncated tail (killed writer): keep what was read.
                log.complete = false;
                break;
            }
        };
        let topic = msg.channel.topic.clone();
        *log.counts.entry(topic.clone()).or_insert(0) += 1;
        let last = topic.rsplit('/').next().unwrap_or_default();
        let ok = match last {
            "state" => push(&mut log.state, &msg.data),
            "true_state" => push(&mut log.true_state, &msg.data),
            "command" => push(&mut log.command, &msg.data),
            "obstacles" => push(&mut log.obstacles, &msg.data),
            "telemetry" => push(&mut log.telemetry, &msg.data),
            "health" => push(&mut log.health, &msg.data),
            _ => true,
        };
        log.unreadable += u64::from(!ok);
    }
    log.metadata = read_metadata(&bytes);
    Ok(log)
}

impl Log {
    /// The scenario text the run recorded, with the path it was loaded from.
    pub fn scenario(&self) -> Option<(&str, &str)> {
        let m = self.metadata.get(crate::SCENARIO_METADATA)?;
        let text = m.get(crate::SCENARIO_TOML_KEY)?;
        let path = m.get(crate::SCENARIO_PATH_KEY).map_or("", String::as_str);
        Some((path, text))
    }
}

/// Every whole metadata record, in file order, up to the first unreadable record.
fn read_metadata(bytes: &[u8]) -> BTreeMap<String, BTreeMap<String, String>> {
    let mut out = BTreeMap::new();
    let options = mcap::read::Options::IgnoreEndMagic.into();
    let Ok(reader) = mcap::read::LinearReader::new_with_options(bytes, options) else {
        return out;
    };
    for record in reader {
        match record {
            Ok(mcap::records::Record::Metadata(m)) => {
                out.insert(m.name, m.metadata);
            }
            Ok(_) => {}
            Err(_) => break,
        }
    }
    out
}

fn push<T: serde::de::DeserializeOwned>(v: &mut Vec<T>, data: &[u8]) -> bool {
    match serde_json::from_slice(data) {
        Ok(m) => {
            v.push(m);
            true
        }
        Err(_) => false,
    }
}
