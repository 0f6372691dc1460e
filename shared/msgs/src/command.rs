//! The velocity command from the controller to the vehicle.

use crate::{UnknownCode, code_enum};
use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

code_enum!(
    /// What kind of command it is.
    CommandMode, "command.mode" {
        /// The first input of a fresh NMPC plan.
        Tracking = 0,
        /// The previous plan's next input (the solver failed this tick).
        Fallback = 1,
        /// Zero velocity.
        Hover = 2,
    }
);

/// `u = [μ_l,ref, μ_m,ref, μ_n,ref, ω_ref]`, computed from the state `state_seq` stamped
/// `stamp_s`.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[repr(C)]
#[type_name("hexa::VelocityCommand")]
pub struct VelocityCommand {
    /// Simulated time of the state it answers \[s\].
    pub stamp_s: f64,
    /// Wall-clock time of publication \[ns since the epoch\].
    pub wall_ns: u64,
    /// Sequence number, consecutive per publisher.
    pub seq: u64,
    /// Sequence number of the state it was computed from.
    pub state_seq: u64,
    /// Wall-clock time the answered state was published \[ns\] (control-loop latency).
    pub state_wall_ns: u64,
    /// The inputs \[m/s, m/s, m/s, rad/s\].
    pub u: [f64; 4],
    /// [`CommandMode`] code.
    pub mode: u32,
    /// Who commands: an id the commanding process draws at its start ([`new_source_id`]; 0
    /// when not identified). A vehicle follows one source at a time, and sequence numbers are
    /// consecutive per source.
    #[serde(alias = "reserved")]
    pub source: u32,
}

/// A channel beyond this many times its input bound is refused rather than clamped.
pub const IMPLAUSIBLE_FACTOR: f64 = 2.0;

/// A command source id for this process: non-zero, different for each process start (the
/// process id and the start time mixed), so a restarted controller is a new source.
pub fn new_source_id() -> u32 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in crate::wall_ns()
        .to_le_bytes()
        .into_iter()
        .chain(std::process::id().to_le_bytes())
    {
        h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
    }
    let id = (h ^ (h >> 32)) as u32;
    id.max(1)
}

impl VelocityCommand {
    /// The mode.
    pub fn mode(&self) -> Result<CommandMode, UnknownCode> {
        CommandMode::from_code(self.mode)
    }

    /// True when the stamp and every input are finite.
    pub fn is_finite(&self) -> bool {
        self.stamp_s.is_finite() && self.u.iter().all(|v| v.is_finite())
    }

    /// The first channel beyond [`IMPLAUSIBLE_FACTOR`] × its bound in `input_max`, if any: a
    /// value no controller obeying those bounds sends (other units, or garbage such as `1e300`),
    /// which a vehicle refuses rather than clamps.
    pub fn implausible_channel(&self, input_max: &[f64; 4]) -> Option<usize> {
        (0..4).find(|&i| self.u[i].abs() > IMPLAUSIBLE_FACTOR * input_max[i])
    }
}
