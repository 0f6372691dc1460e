//! Rewriting a damaged log (cut, or written by a killed recorder) as a complete MCAP file:
//! every whole message up to the first unreadable record, on the same channels and schemas,
//! with the metadata records, and a summary with its indexes.

use crate::LogError;
use std::collections::HashMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

/// What [`recover`] found and wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Recovery {
    /// Messages written.
    pub messages: u64,
    /// Channels written.
    pub channels: usize,
    /// Metadata records written.
    pub metadata: usize,
    /// True when the input already had its summary (nothing was missing).
    pub was_complete: bool,
    /// True when reading stopped at a damaged record (rather than at the end of the data).
    pub stopped_at_damage: bool,
}

/// Reads `input` as far as it is readable and writes the result to `output` as a complete
/// file.
pub fn recover(input: &Path, output: &Path) -> Result<Recovery, LogError> {
    let bytes = std::fs::read(input).map_err(|source| LogError::Io {
        path: input.to_path_buf(),
        source,
    })?;
    let stream = mcap::MessageStream::new(&bytes).map_err(|e| LogError::Format {
        path: input.to_path_buf(),
        message: e.to_string(),
    })?;
    let was_complete = mcap::read::footer(&bytes).is_ok_and(|f| f.summary_start != 0);
    let write_err = |e: &dyn std::fmt::Display| LogError::Format {
        path: output.to_path_buf(),
        message: format!("writing: {e}"),
    };
    let file = File::create(output).map_err(|source| LogError::Io {
        path: output.to_path_buf(),
        source,
    })?;
    let mut writer = mcap::WriteOptions::new()
        .compression(None)
        .profile("")
        .create(BufWriter::new(file))
        .map_err(|e| write_err(&e))?;
    let metadata = crate::read::read_metadata(&bytes);
    for (name, entries) in &metadata {
        writer
            .write_metadata(&mcap::records::Metadata {
                name: name.clone(),
                metadata: entries.clone(),
            })
            .map_err(|e| write_err(&e))?;
    }
    let mut channels: HashMap<u16, u16> = HashMap::new();
    let mut messages = 0u64;
    let mut stopped_at_damage = false;
    for item in stream {
        let Ok(msg) = item else {
            stopped_at_damage = true;
            break;
        };
        let id = match channels.get(&msg.channel.id) {
            Some(&id) => id,
            None => {
                let schema_id = match &msg.channel.schema {
                    Some(s) => writer
                        .add_schema(&s.name, &s.encoding, &s.data)
                        .map_err(|e| write_err(&e))?,
                    None => 0,
                };
                let id = writer
                    .add_channel(
                        schema_id,
                        &msg.channel.topic,
                        &msg.channel.message_encoding,
                        &msg.channel.metadata,
                    )
                    .map_err(|e| write_err(&e))?;
                channels.insert(msg.channel.id, id);
                id
            }
        };
        let header = mcap::records::MessageHeader {
            channel_id: id,
            sequence: msg.sequence,
            log_time: msg.log_time,
            publish_time: msg.publish_time,
        };
        writer
            .write_to_known_channel(&header, &msg.data)
            .map_err(|e| write_err(&e))?;
        messages += 1;
    }
    writer.finish().map_err(|e| write_err(&e))?;
    let mut file = writer.into_inner();
    std::io::Write::flush(&mut file).map_err(|e| write_err(&e))?;
    Ok(Recovery {
        messages,
        channels: channels.len(),
        metadata: metadata.len(),
        was_complete,
        stopped_at_damage,
    })
}
