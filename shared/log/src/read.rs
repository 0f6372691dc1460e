//! Reading the log back into typed messages.

use hexa_msgs::{
    ControllerTelemetry, Health, ObstacleSet, Plan, TopicName, VehicleState, VelocityCommand,
};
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
    /// The NMPC's plans.
    pub plan: Vec<Plan>,
    /// Messages per MCAP topic.
    pub counts: BTreeMap<String, u64>,
    /// Metadata records by name (the last of each name wins).
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// Messages that did not parse (should be 0).
    pub unreadable: u64,
    /// False when the file ends without its summary: the writer was killed (its file then
    /// closes at the last flush, with no summary) or the file was cut.
    pub complete: bool,
}

/// Reads a run's log at `path` together with the files a restarted logger wrote beside it
/// (`<stem>-1.mcap`, `<stem>-2.mcap`, … while they exist), merged in time order.
pub fn read_run_logs(path: &Path) -> Result<Log, LogError> {
    let mut files = run_log_files(path).into_iter();
    let mut log = read_log(&files.next().unwrap_or_else(|| path.to_path_buf()))?;
    for next in files {
        log.append(read_log(&next)?);
    }
    Ok(log)
}

/// True when the file at `path` is a finished log: it ends with a footer that points to a
/// summary. False for a missing file, a killed writer's (its footer has no summary) and a cut
/// one. Reads only the file's last bytes.
pub fn is_finished(path: &Path) -> bool {
    use std::io::{Read, Seek, SeekFrom};
    // Footer record: opcode, length (u64), summary_start (u64), summary_offset_start (u64),
    // summary_crc (u32); then the magic.
    const TAIL: usize = 1 + 8 + 20 + 8;
    let Ok(mut f) = std::fs::File::open(path) else {
        return false;
    };
    let mut tail = [0u8; TAIL];
    if f.seek(SeekFrom::End(-(TAIL as i64))).is_err() || f.read_exact(&mut tail).is_err() {
        return false;
    }
    let summary_start = u64::from_le_bytes(tail[9..17].try_into().expect("8 bytes"));
    tail[0] == mcap::records::op::FOOTER && &tail[TAIL - 8..] == mcap::MAGIC && summary_start != 0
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
        log.take(&msg.channel.topic, &msg.data);
    }
    // Flushed but never finished (the writer was killed): the file closes with a footer but
    // has no summary.
    if mcap::read::footer(&bytes).is_ok_and(|f| f.summary_start == 0) {
        log.complete = false;
    }
    log.metadata = read_metadata(&bytes);
    Ok(log)
}

/// A fleet's log: each vehicle's messages (channels `/hexa/<vehicle>/…`) as a [`Log`] of
/// its own, keyed by vehicle id, with the run's other logger files merged as
/// [`read_run_logs`] does; every vehicle's log has the file's metadata and completeness.
/// Messages on channels naming no vehicle (the Foxglove view) are counted in no vehicle's.
pub fn read_run_logs_by_vehicle(path: &Path) -> Result<BTreeMap<String, Log>, LogError> {
    let mut by_vehicle: BTreeMap<String, Log> = BTreeMap::new();
    for file in run_log_files(path) {
        let bytes = std::fs::read(&file).map_err(|source| LogError::Io {
            path: file.clone(),
            source,
        })?;
        let stream = mcap::MessageStream::new(&bytes).map_err(|e| LogError::Format {
            path: file.clone(),
            message: e.to_string(),
        })?;
        let mut complete = !mcap::read::footer(&bytes).is_ok_and(|f| f.summary_start == 0);
        let mut these: BTreeMap<String, Log> = BTreeMap::new();
        for item in stream {
            let Ok(msg) = item else {
                complete = false;
                break;
            };
            if let Some((vehicle, _)) = TopicName::split_key(&msg.channel.topic) {
                these
                    .entry(vehicle.as_str().to_owned())
                    .or_default()
                    .take(&msg.channel.topic, &msg.data);
            }
        }
        let metadata = read_metadata(&bytes);
        for (vehicle, mut log) in these {
            log.complete = complete;
            log.metadata = metadata.clone();
            match by_vehicle.get_mut(&vehicle) {
                Some(earlier) => earlier.append(log),
                None => {
                    by_vehicle.insert(vehicle, log);
                }
            }
        }
    }
    Ok(by_vehicle)
}

/// `path` and the files a restarted logger wrote beside it (`<stem>-1.mcap`, … while they
/// exist).
fn run_log_files(path: &Path) -> Vec<PathBuf> {
    let mut files = vec![path.to_path_buf()];
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned());
    let ext = path.extension().map(|e| e.to_string_lossy().into_owned());
    if let Some(stem) = stem {
        for n in 1.. {
            let name = match &ext {
                Some(e) => format!("{stem}-{n}.{e}"),
                None => format!("{stem}-{n}"),
            };
            let next = path.with_file_name(name);
            if !next.exists() {
                break;
            }
            files.push(next);
        }
    }
    files
}

impl Log {
    /// Takes one message of the log channel `channel` (counted; unparsable data counted as
    /// unreadable; a channel of no topic only counted).
    fn take(&mut self, channel: &str, data: &[u8]) {
        *self.counts.entry(channel.to_owned()).or_insert(0) += 1;
        let ok = match TopicName::of_channel(channel) {
            Some(TopicName::State) => push(&mut self.state, data),
            Some(TopicName::TrueState) => push(&mut self.true_state, data),
            Some(TopicName::Command) => push(&mut self.command, data),
            Some(TopicName::Obstacles) => push(&mut self.obstacles, data),
            Some(TopicName::Telemetry) => push(&mut self.telemetry, data),
            Some(TopicName::Health) => push(&mut self.health, data),
            Some(TopicName::Plan) => push(&mut self.plan, data),
            None => true,
        };
        self.unreadable += u64::from(!ok);
    }

    /// Appends the messages of `later`, a log written after this one by the same run (a
    /// restarted logger's file), keeping every topic in time order.
    pub fn append(&mut self, later: Log) {
        fn join<T>(a: &mut Vec<T>, b: Vec<T>, stamp: impl Fn(&T) -> f64) {
            a.extend(b);
            a.sort_by(|x, y| stamp(x).total_cmp(&stamp(y)));
        }
        join(&mut self.state, later.state, |m| m.stamp_s);
        join(&mut self.true_state, later.true_state, |m| m.stamp_s);
        join(&mut self.command, later.command, |m| m.stamp_s);
        join(&mut self.obstacles, later.obstacles, |m| m.stamp_s);
        join(&mut self.telemetry, later.telemetry, |m| m.stamp_s);
        join(&mut self.health, later.health, |m| m.stamp_s);
        join(&mut self.plan, later.plan, |m| m.stamp_s);
        for (topic, n) in later.counts {
            *self.counts.entry(topic).or_insert(0) += n;
        }
        for (name, entries) in later.metadata {
            self.metadata.entry(name).or_insert(entries);
        }
        self.unreadable += later.unreadable;
        self.complete &= later.complete;
    }

    /// The scenario text the run recorded, with the path it was loaded from.
    pub fn scenario(&self) -> Option<(&str, &str)> {
        let m = self.metadata.get(crate::SCENARIO_METADATA)?;
        let text = m.get(crate::SCENARIO_TOML_KEY)?;
        let path = m.get(crate::SCENARIO_PATH_KEY).map_or("", String::as_str);
        Some((path, text))
    }
}

impl Log {
    /// How the run kept time, as the logger recorded it: the clock (`lockstep` or `realtime`)
    /// and the speed-up; `None` in a log that does not say.
    pub fn clock(&self) -> Option<(&str, f64)> {
        let m = self.metadata.get(crate::RUN_METADATA)?;
        let clock = m.get(crate::CLOCK_KEY)?;
        let speed = m
            .get(crate::SPEED_KEY)
            .and_then(|s| s.parse().ok())
            .unwrap_or(1.0);
        Some((clock, speed))
    }
}

/// Every whole metadata record, in file order, up to the first unreadable record.
pub(crate) fn read_metadata(bytes: &[u8]) -> BTreeMap<String, BTreeMap<String, String>> {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_heartbeat_logged_before_the_latency_fields_still_reads() {
        let old = br#"{"stamp_s":1.5,"wall_ns":2,"seq":3,"received":4,"malformed":0,"gaps":0,
            "published":7,"service":0,"state":1,"pid":42,"reserved":0}"#;
        let mut health: Vec<Health> = Vec::new();
        assert!(push(&mut health, old));
        assert_eq!(health[0].published, 7);
        assert_eq!(health[0].loop_latency_samples, 0);
        assert!(!push(&mut health, br#"{"stamp_s":"x"}"#));
        assert_eq!(health.len(), 1);
    }
}
