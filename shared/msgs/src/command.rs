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
    /// Reserved, zero.
    pub reserved: u32,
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
}
