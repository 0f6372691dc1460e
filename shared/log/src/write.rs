//! Writing the log.

use crate::closed_file::{ClosedFile, Finishing};
use crate::schema;
use hexa_msgs::{Message, Topic, VehicleId};
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Why the log could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RecorderError {
    /// The file could not be created.
    #[error("cannot create log {path}: {source}")]
    Create {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// MCAP writing failed (disk full, closed file).
    #[error("writing log {path}: {message}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The writer's message.
        message: String,
    },
}

/// A log channel: a vehicle's topic, typed by its message.
#[derive(Debug, Clone)]
pub struct Channel<T> {
    topic: Topic<T>,
    name: String,
}

impl<T: Message> Channel<T> {
    /// The channel of `vehicle`'s `topic` (`/hexa/<vehicle>/<topic>`).
    pub fn new(vehicle: &VehicleId, topic: Topic<T>) -> Self {
        Self {
            topic,
            name: topic.name().channel(vehicle),
        }
    }

    /// The MCAP topic.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The hexa topic.
    pub fn topic(&self) -> Topic<T> {
        self.topic
    }
}

/// A channel whose messages arrive encoded by someone else (Foxglove's protobuf schemas, for
/// one), declared with its own schema.
#[derive(Debug, Clone, Copy)]
pub struct EncodedChannel<'a> {
    /// The MCAP topic.
    pub topic: &'a str,
    /// The schema's name.
    pub schema_name: &'a str,
    /// The schema's encoding (`protobuf`, `jsonschema`).
    pub schema_encoding: &'a str,
    /// The schema.
    pub schema: &'a [u8],
    /// The messages' encoding (`protobuf`, `json`).
    pub message_encoding: &'a str,
}

/// An MCAP recorder. Its file is a valid MCAP file (without a summary) after every flush, and
/// gets its summary at [`Recorder::finish`].
pub struct Recorder {
    writer: mcap::Writer<ClosedFile>,
    finishing: Finishing,
    path: PathBuf,
    channels: HashMap<String, u16>,
    sequence: HashMap<u16, u32>,
    counts: BTreeMap<String, u64>,
    last_flush: Instant,
    flush_every: Duration,
    dirty: bool,
}

impl Recorder {
    /// Creates `path` (overwriting it).
    pub fn create(path: &Path, flush_every: Duration) -> Result<Self, RecorderError> {
        let file = File::create(path).map_err(|source| RecorderError::Create {
            path: path.to_path_buf(),
            source,
        })?;
        let finishing = Finishing::default();
        let writer = mcap::WriteOptions::new()
            .compression(None)
            .profile("")
            // Chunks are closed by the flush timer; this is only an upper bound.
            .chunk_size(Some(4 << 20))
            // Chunks built in memory and written whole at a flush, never a half-written chunk
            // on disk (see closed_file.rs).
            .disable_seeking(true)
            .create(ClosedFile::new(file, finishing.clone()))
            .map_err(|e| RecorderError::Write {
                path: path.to_path_buf(),
                message: e.to_string(),
            })?;
        let mut recorder = Self {
            writer,
            finishing,
            path: path.to_path_buf(),
            channels: HashMap::new(),
            sequence: HashMap::new(),
            counts: BTreeMap::new(),
            last_flush: Instant::now(),
            flush_every,
            dirty: false,
        };
        // A valid (empty) MCAP file from the start.
        recorder.flush()?;
        Ok(recorder)
    }

    fn err(&self, e: mcap::McapError) -> RecorderError {
        RecorderError::Write {
            path: self.path.clone(),
            message: e.to_string(),
        }
    }

    /// Records `msg` on `channel`, logged at `log_time_ns` (the recorder's clock) and
    /// published at the message's own stamp.
    pub fn record<T: Message>(
        &mut self,
        channel: &Channel<T>,
        msg: &T,
        log_time_ns: u64,
    ) -> Result<(), RecorderError> {
        let (topic, topic_name) = (channel.name.as_str(), channel.topic.name());
        let channel = match self.channels.get(topic) {
            Some(&c) => c,
            None => {
                let (name, schema) = schema::for_topic(topic_name);
                let schema_id = self
                    .writer
                    .add_schema(&name, "jsonschema", schema.to_string().as_bytes())
                    .map_err(|e| self.err(e))?;
                let c = self
                    .writer
                    .add_channel(schema_id, topic, "json", &BTreeMap::new())
                    .map_err(|e| self.err(e))?;
                self.channels.insert(topic.to_string(), c);
                c
            }
        };
        let data = serde_json::to_vec(msg).map_err(|e| RecorderError::Write {
            path: self.path.clone(),
            message: e.to_string(),
        })?;
        self.write(channel, topic, &data, log_time_ns, msg.wall_ns())
    }

    /// Records `data`, already encoded, on `channel` (declared on first use), logged at
    /// `log_time_ns` and published at `publish_time_ns`.
    pub fn record_encoded(
        &mut self,
        channel: &EncodedChannel<'_>,
        data: &[u8],
        log_time_ns: u64,
        publish_time_ns: u64,
    ) -> Result<(), RecorderError> {
        let id = match self.channels.get(channel.topic) {
            Some(&c) => c,
            None => {
                let schema_id = self
                    .writer
                    .add_schema(channel.schema_name, channel.schema_encoding, channel.schema)
                    .map_err(|e| self.err(e))?;
                let c = self
                    .writer
                    .add_channel(
                        schema_id,
                        channel.topic,
                        channel.message_encoding,
                        &BTreeMap::new(),
                    )
                    .map_err(|e| self.err(e))?;
                self.channels.insert(channel.topic.to_string(), c);
                c
            }
        };
        self.write(id, channel.topic, data, log_time_ns, publish_time_ns)
    }

    fn write(
        &mut self,
        channel: u16,
        topic: &str,
        data: &[u8],
        log_time: u64,
        publish_time: u64,
    ) -> Result<(), RecorderError> {
        let seq = self.sequence.entry(channel).or_insert(0);
        *seq = seq.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: *seq,
            log_time,
            publish_time,
        };
        self.writer
            .write_to_known_channel(&header, data)
            .map_err(|e| self.err(e))?;
        *self.counts.entry(topic.to_string()).or_insert(0) += 1;
        self.dirty = true;
        self.flush_if_due()
    }

    /// Flushes when `flush_every` has passed since the last flush.
    pub fn flush_if_due(&mut self) -> Result<(), RecorderError> {
        if self.dirty && self.last_flush.elapsed() >= self.flush_every {
            self.flush()?;
        }
        Ok(())
    }

    /// Closes the current chunk and writes it to the file.
    pub fn flush(&mut self) -> Result<(), RecorderError> {
        self.writer.flush().map_err(|e| self.err(e))?;
        self.last_flush = Instant::now();
        self.dirty = false;
        Ok(())
    }

    /// Writes a metadata record `name` with string `entries` (e.g. [`SCENARIO_METADATA`]: the
    /// scenario the run flew, so a report needs nothing but the log). It closes the current
    /// chunk, so write metadata before the messages or rarely.
    ///
    /// [`SCENARIO_METADATA`]: crate::SCENARIO_METADATA
    pub fn write_metadata(
        &mut self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), RecorderError> {
        let record = mcap::records::Metadata {
            name: name.to_string(),
            metadata: entries,
        };
        self.writer
            .write_metadata(&record)
            .map_err(|e| self.err(e))?;
        self.flush()
    }

    /// Records the scenario a run flies (the file it was read from and its text) as the
    /// [`SCENARIO_METADATA`](crate::SCENARIO_METADATA) record.
    pub fn record_scenario(&mut self, path: &Path, text: &str) -> Result<(), RecorderError> {
        let entries = BTreeMap::from([
            (
                crate::SCENARIO_PATH_KEY.to_string(),
                path.display().to_string(),
            ),
            (crate::SCENARIO_TOML_KEY.to_string(), text.to_string()),
        ]);
        self.write_metadata(crate::SCENARIO_METADATA, entries)
    }

    /// Records how the run keeps time (`clock` as `--clock` spells it, its `speed`) as the
    /// [`RUN_METADATA`](crate::RUN_METADATA) record.
    pub fn record_clock(&mut self, clock: &str, speed: f64) -> Result<(), RecorderError> {
        let entries = BTreeMap::from([
            (crate::CLOCK_KEY.to_string(), clock.to_string()),
            (crate::SPEED_KEY.to_string(), speed.to_string()),
        ]);
        self.write_metadata(crate::RUN_METADATA, entries)
    }

    /// Messages recorded per topic.
    pub fn counts(&self) -> &BTreeMap<String, u64> {
        &self.counts
    }

    /// Writes the summary and closes the file.
    pub fn finish(mut self) -> Result<BTreeMap<String, u64>, RecorderError> {
        self.finishing.set();
        self.writer.finish().map_err(|e| self.err(e))?;
        let Self {
            writer,
            path,
            counts,
            ..
        } = self;
        writer
            .into_inner()
            .close()
            .map_err(|e| RecorderError::Write {
                path,
                message: e.to_string(),
            })?;
        Ok(counts)
    }
}
