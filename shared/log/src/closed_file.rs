//! The file under the MCAP writer, kept a valid MCAP file after every flush.
//!
//! The MCAP writer (in buffered-chunk mode) hands its records here. Nothing reaches the file
//! until a flush; then the pending records *and* a closing tail — `DataEnd` (CRC 0: not
//! computed), a `Footer` with no summary (`summary_start = 0`) and the trailing magic — are
//! written at the end of the data section in one positioned write. The next flush writes its
//! records over the previous tail. So between flushes the file on disk is always a complete
//! MCAP file without a summary: a reader that seeks to the footer first (Python `mcap`'s
//! default `make_reader`) finds one, sees there is no summary and reads the data section
//! linearly. A killed writer loses only what came after its last flush.
//!
//! [`ClosedFile::close`] is for the end: the writer's own `DataEnd`, summary and footer follow
//! the data section, with no tail after them, and the file is cut to its length.

use std::fs::File;
use std::io::{self, Seek, SeekFrom, Write};
use std::os::unix::fs::FileExt;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// `DataEnd` (op 0x0F, length 4, CRC 0), `Footer` (op 0x02, length 20, no summary), magic —
/// the MCAP specification's records, little-endian.
fn closing_tail() -> Vec<u8> {
    let mut tail = Vec::with_capacity(1 + 8 + 4 + 1 + 8 + 20 + mcap::MAGIC.len());
    tail.push(mcap::records::op::DATA_END);
    tail.extend_from_slice(&4u64.to_le_bytes());
    tail.extend_from_slice(&0u32.to_le_bytes());
    tail.push(mcap::records::op::FOOTER);
    tail.extend_from_slice(&20u64.to_le_bytes());
    tail.extend_from_slice(&0u64.to_le_bytes()); // summary_start: no summary
    tail.extend_from_slice(&0u64.to_le_bytes()); // summary_offset_start
    tail.extend_from_slice(&0u32.to_le_bytes()); // summary_crc
    tail.extend_from_slice(mcap::MAGIC);
    tail
}

/// Tells a [`ClosedFile`] that the writer is finishing: its next flush writes no tail.
#[derive(Debug, Clone, Default)]
pub(crate) struct Finishing(Arc<AtomicBool>);

impl Finishing {
    /// From now on, flushes write the records only.
    pub(crate) fn set(&self) {
        self.0.store(true, Ordering::Release);
    }

    fn is_set(&self) -> bool {
        self.0.load(Ordering::Acquire)
    }
}

/// A log file that is a valid MCAP file after every flush (see the module doc).
#[derive(Debug)]
pub(crate) struct ClosedFile {
    file: File,
    /// Bytes of records on disk (the data section so far, where the tail starts).
    on_disk: u64,
    pending: Vec<u8>,
    tail: Vec<u8>,
    finishing: Finishing,
}

impl ClosedFile {
    pub(crate) fn new(file: File, finishing: Finishing) -> Self {
        Self {
            file,
            on_disk: 0,
            pending: Vec::new(),
            tail: closing_tail(),
            finishing,
        }
    }

    /// After the writer's summary and footer: cuts the file at their end (a longer earlier tail
    /// may lie beyond it) and syncs it.
    pub(crate) fn close(mut self) -> io::Result<()> {
        self.flush()?;
        self.file.set_len(self.on_disk)?;
        self.file.sync_all()
    }
}

impl Write for ClosedFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.pending.extend_from_slice(buf);
        Ok(buf.len())
    }

    fn flush(&mut self) -> io::Result<()> {
        let records = self.pending.len() as u64;
        if !self.finishing.is_set() {
            self.pending.extend_from_slice(&self.tail);
        }
        // One positioned write: records and tail land together.
        self.file.write_all_at(&self.pending, self.on_disk)?;
        self.on_disk += records;
        self.pending.clear();
        Ok(())
    }
}

impl Seek for ClosedFile {
    /// Only the position can be asked: the writer in buffered-chunk mode never moves back.
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        let here = self.on_disk + self.pending.len() as u64;
        match pos {
            SeekFrom::Current(0) | SeekFrom::End(0) => Ok(here),
            SeekFrom::Start(p) if p == here => Ok(here),
            _ => Err(io::Error::new(
                io::ErrorKind::Unsupported,
                "the log file is written forwards only",
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The tail alone after a header is an MCAP file with no messages, and its footer says
    /// there is no summary.
    #[test]
    fn the_tail_closes_a_file() {
        let dir = std::env::temp_dir().join(format!("hexa-closed-file-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let path = dir.join("empty.mcap");
        let finishing = Finishing::default();
        let sink = ClosedFile::new(File::create(&path).expect("create"), finishing.clone());
        let mut writer = mcap::WriteOptions::new()
            .disable_seeking(true)
            .create(sink)
            .expect("writer");
        writer.flush().expect("flush");
        let bytes = std::fs::read(&path).expect("read");
        let footer = mcap::read::footer(&bytes).expect("a footer");
        assert_eq!(footer.summary_start, 0);
        assert_eq!(mcap::MessageStream::new(&bytes).expect("stream").count(), 0);
        finishing.set();
        writer.finish().expect("finish");
        writer.into_inner().close().expect("close");
        let bytes = std::fs::read(&path).expect("read");
        assert_ne!(mcap::read::footer(&bytes).expect("footer").summary_start, 0);
        std::fs::remove_dir_all(&dir).ok();
    }
}
