//! What the link knows of its autopilot, shared by the receiving loop and the streaming thread.

use hexa_mavlink::{Firmware, FlightMode};
use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// The autopilot the link talks to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Target {
    /// Its system id.
    pub system: u8,
    /// Its component id.
    pub component: u8,
    /// Its firmware.
    pub firmware: Firmware,
}

/// The autopilot's state as its heartbeats report it.
#[derive(Debug, Clone)]
pub struct Status {
    /// The autopilot, once its first heartbeat came.
    pub target: Option<Target>,
    /// When its last heartbeat came.
    pub last_heartbeat: Option<Instant>,
    /// Heartbeat silence after which it counts as lost.
    pub timeout: Duration,
    /// Armed, per its heartbeat.
    pub armed: bool,
    /// Its mode, per its heartbeat.
    pub mode: Option<FlightMode>,
    /// `(state seq, time_boot_ms)` of recent states, so a setpoint echoes the autopilot time of
    /// the state its command answers.
    echoes: VecDeque<(u64, u32)>,
}

impl Status {
    /// Nothing known yet.
    pub fn new(timeout: Duration) -> Self {
        Self {
            target: None,
            last_heartbeat: None,
            timeout,
            armed: false,
            mode: None,
            echoes: VecDeque::new(),
        }
    }

    /// True while heartbeats come.
    pub fn alive(&self) -> bool {
        self.last_heartbeat
            .is_some_and(|t| t.elapsed() <= self.timeout)
    }

    /// The target, when setpoints may go to it: known, alive and armed.
    pub fn may_stream(&self) -> Option<Target> {
        self.target.filter(|_| self.alive() && self.armed)
    }

    /// Remembers the autopilot time of state `seq`.
    pub fn published(&mut self, seq: u64, time_boot_ms: u32) {
        self.echoes.push_back((seq, time_boot_ms));
        if self.echoes.len() > 64 {
            self.echoes.pop_front();
        }
    }

    /// The autopilot time of state `seq` (the newest known if it is not remembered).
    pub fn echo_for(&self, seq: u64) -> u32 {
        self.echoes
            .iter()
            .rev()
            .find(|(s, _)| *s == seq)
            .or(self.echoes.back())
            .map_or(0, |(_, ms)| *ms)
    }
}
