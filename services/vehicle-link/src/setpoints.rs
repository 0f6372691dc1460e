//! hexa's `command` → the autopilot's body-velocity setpoints.
//!
//! Each valid command is sent at once, and the newest is repeated every `1 / rate` so the
//! autopilot stays in offboard (PX4 needs more than 2 Hz) even when the controller is slower.
//! A command older than the watchdog time `T` (or a `Hover` command) becomes zero velocity; after
//! `2 T` without a command nothing is sent, so the autopilot's own offboard-loss failsafe takes
//! over (PX4 `COM_OF_LOSS_T`, ArduPilot `GUID_TIMEOUT`). Nothing is sent while the autopilot is
//! unknown, silent or disarmed. Commands pass the vehicle's command gate
//! (`hexa_service::CommandGate`) first: one source at a time (another is refused and counted
//! foreign until the one in control has been silent for `T`), a value that is not finite or
//! beyond twice the scenario's input bounds is refused, and the rest is clamped to the bounds.
//! The gate does not ramp: the autopilot applies its own acceleration limits. NaN never
//! reaches the autopilot.

use crate::status::Status;
use hexa_bus::{Bus, BusConfig, LinkStats, topics};
use hexa_mavlink::LinkSender;
use hexa_mavlink::frames::setpoint_from_command;
use hexa_mavlink::messages::body_velocity_setpoint;
use hexa_msgs::{CommandMode, VelocityCommand};
use hexa_service::{CommandEnvelope, CommandGate, GateCounts, StopFlag, Verdict};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// What to stream now.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Decision {
    /// This command, answering the state of this autopilot time.
    Command([f64; 4], u32),
    /// Zero velocity (the command is stale or asks for hover).
    Zero(u32),
    /// Nothing: the autopilot's own failsafe is in charge.
    Silent,
}

/// The streaming policy, without I/O.
#[derive(Debug, Clone)]
pub struct Policy {
    /// The watchdog time `T`.
    pub watchdog: Duration,
    newest: Option<(Instant, [f64; 4], u32, bool)>,
    gate: CommandGate,
    start: Instant,
}

impl Policy {
    /// A policy with watchdog time `watchdog`, for a vehicle whose commands are bounded by
    /// `input_max` (`|u_i| ≤ input_max_i`).
    pub fn new(watchdog: Duration, input_max: [f64; 4]) -> Self {
        let envelope = CommandEnvelope {
            input_max,
            // No ramp here: the autopilot limits its own accelerations.
            rate_max: [f64::INFINITY; 4],
        };
        Self {
            watchdog,
            newest: None,
            gate: CommandGate::new(envelope, watchdog.as_secs_f64()),
            start: Instant::now(),
        }
    }

    /// Takes a command received at `at`: `u` (or hover) answering autopilot time `echo_ms`.
    /// `false` when the gate refuses it (another source, not finite, beyond the envelope,
    /// unknown mode).
    pub fn offer(&mut self, at: Instant, c: &VelocityCommand, echo_ms: u32) -> bool {
        let now_s = at.saturating_duration_since(self.start).as_secs_f64();
        match self.gate.offer(c, now_s) {
            Verdict::Accepted { u, .. } => {
                let hover = c.mode().is_ok_and(|m| m == CommandMode::Hover);
                self.newest = Some((at, u, echo_ms, hover));
                true
            }
            Verdict::Refused(_) => false,
        }
    }

    /// What the gate did so far.
    pub fn gate_counts(&self) -> GateCounts {
        self.gate.counts()
    }

    /// What to send at `now`.
    pub fn decide(&self, now: Instant) -> Decision {
        match self.newest {
            Some((at, u, ms, hover)) => {
                let age = now.saturating_duration_since(at);
                if age <= self.watchdog && !hover {
                    Decision::Command(u, ms)
                } else if age <= 2 * self.watchdog {
                    Decision::Zero(ms)
                } else {
                    Decision::Silent
                }
            }
            None => Decision::Silent,
        }
    }
}

/// What the streaming thread reports.
#[derive(Debug, Clone, Default)]
pub struct StreamCounts {
    /// The command subscription's counters.
    pub commands: LinkStats,
    /// Commands refused (for their values, or from a source not in control).
    pub refused: u64,
    /// The command gate's counts.
    pub gate: GateCounts,
    /// Setpoints sent.
    pub sent: u64,
    /// Zero-velocity setpoints among them.
    pub zero: u64,
}

/// How the streaming thread runs.
#[derive(Debug, Clone)]
pub struct StreamConfig {
    /// Its bus.
    pub bus: BusConfig,
    /// Its node name.
    pub node: String,
    /// The watchdog time `T`.
    pub watchdog: Duration,
    /// Keep-alive rate \[Hz\].
    pub rate_hz: f64,
    /// The vehicle's command bounds (the scenario's input limits).
    pub input_max: [f64; 4],
}

/// Streams setpoints until `stop`; its own bus node subscribes to `command`.
pub fn stream(
    config: &StreamConfig,
    tx: LinkSender,
    status: Arc<Mutex<Status>>,
    counts: Arc<Mutex<StreamCounts>>,
    stop: StopFlag,
) -> anyhow::Result<()> {
    let bus = Bus::open(&config.bus, &config.node)?;
    let mut commands = bus.subscriber(topics::COMMAND)?;
    let mut policy = Policy::new(config.watchdog, config.input_max);
    let period = Duration::from_secs_f64(1.0 / config.rate_hz);
    let mut last_sent = Instant::now();
    let mut local = StreamCounts::default();
    while !stop.is_set() {
        let wait = period.saturating_sub(last_sent.elapsed());
        let fresh = match commands.recv_timeout(wait.max(Duration::from_micros(100)))? {
            Some(c) => {
                let echo = status
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .echo_for(c.state_seq);
                if policy.offer(Instant::now(), &c, echo) {
                    true
                } else {
                    local.refused += 1;
                    false
                }
            }
            None => false,
        };
        if fresh || last_sent.elapsed() >= period {
            let st = status.lock().unwrap_or_else(|e| e.into_inner()).clone();
            if let Some(target) = st.may_stream() {
                let (u, ms) = match policy.decide(Instant::now()) {
                    Decision::Command(u, ms) => (Some(u), ms),
                    Decision::Zero(ms) => (Some([0.0; 4]), ms),
                    Decision::Silent => (None, 0),
                };
                if let Some(u) = u {
                    let msg = body_velocity_setpoint(
                        (target.system, target.component),
                        target.firmware,
                        ms,
                        &setpoint_from_command(&u),
                    );
                    if tx.send(&msg).is_ok() {
                        local.sent += 1;
                        if u == [0.0; 4] {
                            local.zero += 1;
                        }
                    }
                }
            }
            last_sent = Instant::now();
        }
        local.commands = commands.stats().clone();
        local.gate = policy.gate_counts();
        *counts.lock().unwrap_or_else(|e| e.into_inner()) = local.clone();
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const BOUNDS: [f64; 4] = [1.0, 1.0, 1.0, 1.5];

    fn command(u: [f64; 4], mode: CommandMode) -> VelocityCommand {
        VelocityCommand {
            stamp_s: 0.0,
            wall_ns: 0,
            seq: 0,
            state_seq: 0,
            state_wall_ns: 0,
            u,
            mode: mode.code(),
            source: 0,
        }
    }

    #[test]
    fn a_stale_command_becomes_zero_then_silence() {
        let t0 = Instant::now();
        let w = Duration::from_millis(300);
        let mut p = Policy::new(w, BOUNDS);
        assert_eq!(
            p.decide(t0),
            Decision::Silent,
            "nothing before the first command"
        );
        assert!(p.offer(t0, &command([1.0, 0.0, 0.0, 0.0], CommandMode::Tracking), 7));
        assert_eq!(
            p.decide(t0 + w / 2),
            Decision::Command([1.0, 0.0, 0.0, 0.0], 7)
        );
        assert_eq!(p.decide(t0 + w + w / 2), Decision::Zero(7));
        assert_eq!(p.decide(t0 + 3 * w), Decision::Silent);
        assert!(p.offer(t0, &command([1.0, 0.0, 0.0, 0.0], CommandMode::Hover), 8));
        assert_eq!(p.decide(t0), Decision::Zero(8));
    }

    #[test]
    fn nan_and_absurd_commands_are_refused_and_the_last_good_one_stays() {
        let t0 = Instant::now();
        let mut p = Policy::new(Duration::from_millis(300), BOUNDS);
        assert!(p.offer(t0, &command([0.5, 0.0, 0.0, 0.0], CommandMode::Tracking), 1));
        assert!(!p.offer(
            t0,
            &command([f64::NAN, 0.0, 0.0, 0.0], CommandMode::Tracking),
            2
        ));
        assert!(!p.offer(t0, &command([1e6, 0.0, 0.0, 0.0], CommandMode::Tracking), 3));
        let mut bad_mode = command([0.0; 4], CommandMode::Tracking);
        bad_mode.mode = 99;
        assert!(!p.offer(t0, &bad_mode, 4));
        assert_eq!(p.decide(t0), Decision::Command([0.5, 0.0, 0.0, 0.0], 1));
        // Beyond the bound but plausible: clamped, not ramped.
        assert!(p.offer(t0, &command([1.6, 0.0, 0.0, 0.0], CommandMode::Tracking), 5));
        assert_eq!(p.decide(t0), Decision::Command([1.0, 0.0, 0.0, 0.0], 5));
        assert_eq!(p.gate_counts().refused, 3);
    }

    #[test]
    fn a_second_source_is_refused_while_the_first_commands() {
        let t0 = Instant::now();
        let w = Duration::from_millis(300);
        let mut p = Policy::new(w, BOUNDS);
        assert!(p.offer(t0, &command([0.5, 0.0, 0.0, 0.0], CommandMode::Tracking), 1));
        let mut other = command([-0.5, 0.0, 0.0, 0.0], CommandMode::Tracking);
        other.source = 9;
        assert!(!p.offer(t0 + w / 3, &other, 2));
        assert_eq!(
            p.decide(t0 + w / 2),
            Decision::Command([0.5, 0.0, 0.0, 0.0], 1)
        );
        // The first source silent for longer than T: the other takes over.
        assert!(p.offer(t0 + 2 * w, &other, 3));
        assert_eq!(p.gate_counts().foreign, 1);
    }
}
