//! A flight's messages as a system-identification data set: each measured state joined with
//! the command that answered it (by the command's `state_seq`), in time order.
//!
//! A state no command answered (the last one of a flight, or one the controller refused) is
//! left out. With [`StateSource::True`] the velocities come from the plant's true state at the
//! same instant (to the microsecond), for simulated flights.

use hexa_msgs::{VehicleState, VelocityCommand};
use hexa_sysid::{Dataset, SysidError};
use nalgebra::Vector4;
use std::collections::HashMap;

/// Which state the data set's velocities are.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StateSource {
    /// What the sensor reported (with noise): what a real flight gives.
    Measured,
    /// The simulator's exact state at the same instants (simulated logs only).
    True,
}

/// Why a flight's messages make no data set.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// A topic the join needs is empty.
    #[error("log {origin}: {states} state and {commands} command messages; both topics are needed")]
    MissingTopics {
        /// The log.
        origin: String,
        /// Measured states found.
        states: usize,
        /// Commands found.
        commands: usize,
    },
    /// `StateSource::True` and no true state at a measured state's instant.
    #[error("log {origin}: no true_state at t = {t_s} s (use --source measured)")]
    NoTrueState {
        /// The log.
        origin: String,
        /// The instant \[s\].
        t_s: f64,
    },
    /// The joined samples are no valid data set.
    #[error(transparent)]
    Data(#[from] SysidError),
}

/// The data set of a flight's measured states, true states and commands (`origin` names the
/// log in messages).
pub fn dataset(
    origin: &str,
    state: &[VehicleState],
    true_state: &[VehicleState],
    command: &[VelocityCommand],
    source: StateSource,
) -> Result<Dataset, DatasetError> {
    if state.is_empty() || command.is_empty() {
        return Err(DatasetError::MissingTopics {
            origin: origin.to_string(),
            states: state.len(),
            commands: command.len(),
        });
    }
    let instant = |t_s: f64| (t_s * 1e6).round() as i64;
    let commands: HashMap<u64, [f64; 4]> = command.iter().map(|c| (c.state_seq, c.u)).collect();
    let truth: HashMap<i64, [f64; 8]> = true_state
        .iter()
        .map(|s| (instant(s.stamp_s), s.x))
        .collect();
    let mut rows: Vec<(f64, [f64; 8], [f64; 4])> = Vec::new();
    for s in state {
        let Some(u) = commands.get(&s.seq) else {
            continue;
        };
        let x = match source {
            StateSource::Measured => s.x,
            StateSource::True => {
                *truth
                    .get(&instant(s.stamp_s))
                    .ok_or_else(|| DatasetError::NoTrueState {
                        origin: origin.to_string(),
                        t_s: s.stamp_s,
                    })?
            }
        };
        rows.push((s.stamp_s, x, *u));
    }
    rows.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(Dataset::new(
        origin.to_string(),
        rows.iter().map(|r| r.0).collect(),
        rows.iter()
            .map(|r| Vector4::new(r.1[4], r.1[5], r.1[6], r.1[7]))
            .collect(),
        rows.iter().map(|r| Vector4::from(r.2)).collect(),
    )?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use hexa_msgs::{CommandMode, StateSource as MsgSource};

    fn state(t: f64, seq: u64, v: f64, source: MsgSource) -> VehicleState {
        let mut x = [0.0; 8];
        x[4] = v;
        VehicleState::new(t, seq, x, source)
    }

    fn command(state_seq: u64, u0: f64) -> VelocityCommand {
        VelocityCommand {
            stamp_s: 0.0,
            wall_ns: 0,
            seq: state_seq,
            state_seq,
            state_wall_ns: 0,
            u: [u0, 0.0, 0.0, 0.0],
            mode: CommandMode::Tracking.code(),
            source: 0,
        }
    }

    #[test]
    fn states_join_the_commands_that_answered_them_in_time_order() {
        let n = 30;
        // Published out of order; the last state was never answered.
        let states: Vec<VehicleState> = (0..n)
            .rev()
            .map(|k| state(0.1 * k as f64, k, k as f64, MsgSource::Measured))
            .collect();
        let truth: Vec<VehicleState> = (0..n)
            .map(|k| state(0.1 * k as f64, k, -(k as f64), MsgSource::True))
            .collect();
        let commands: Vec<VelocityCommand> = (0..n)
            .filter(|&k| k != n - 1)
            .map(|k| command(k, 10.0 * k as f64))
            .collect();
        let d = dataset("f", &states, &truth, &commands, StateSource::Measured).expect("a set");
        assert_eq!(d.len(), n as usize - 1);
        assert!(d.t.windows(2).all(|w| w[0] < w[1]));
        assert_eq!((d.mu[3][0], d.u[3][0]), (3.0, 30.0));
        let t = dataset("f", &states, &truth, &commands, StateSource::True).expect("a set");
        assert_eq!(t.mu[3][0], -3.0);
    }

    #[test]
    fn missing_topics_and_true_states_are_named() {
        let s = [state(0.0, 0, 0.0, MsgSource::Measured)];
        let e = dataset("f.mcap", &s, &[], &[], StateSource::Measured).expect_err("no commands");
        assert!(e.to_string().contains("f.mcap"), "{e}");
        let e = dataset("f.mcap", &s, &[], &[command(0, 0.0)], StateSource::True)
            .expect_err("no truth");
        assert!(e.to_string().contains("no true_state"), "{e}");
    }
}
