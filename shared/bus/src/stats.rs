//! Per-subscriber counters: what arrived, what was refused, what went missing.

use serde::{Deserialize, Serialize};

/// Counters of one subscription.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct LinkStats {
    /// Messages delivered to the caller.
    pub received: u64,
    /// Messages dropped as malformed (undecodable bytes, out-of-domain fields).
    pub malformed: u64,
    /// Messages missing by sequence number (lost or overwritten before being read).
    pub gaps: u64,
    /// Sequence numbers that went backwards: a publisher restarted (or duplicated).
    pub restarts: u64,
    /// The last sequence number seen.
    pub last_seq: Option<u64>,
}

impl LinkStats {
    /// Accounts for a delivered message with sequence number `seq`.
    pub fn on_message(&mut self, seq: u64) {
        self.received += 1;
        match self.last_seq {
            Some(last) if seq == last.wrapping_add(1) => {}
            Some(last) if seq > last => self.gaps += seq - last - 1,
            Some(_) => self.restarts += 1,
            None => {}
        }
        self.last_seq = Some(seq);
    }
}
