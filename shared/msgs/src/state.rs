//! The vehicle's state.

use crate::{UnknownCode, code_enum};
use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

code_enum!(
    /// Where a state comes from.
    StateSource, "state.source" {
        /// What the sensors report (with noise): what the controller uses.
        Measured = 0,
        /// The simulator's exact state (for logging and metrics only).
        True = 1,
        /// A filtered estimate.
        Estimated = 2,
    }
);

/// `x = [x, y, z, ψ, μ_l, μ_m, μ_n, ω]` at simulated time `stamp_s`.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[repr(C)]
#[type_name("hexa::VehicleState")]
pub struct VehicleState {
    /// Simulated (or sensor) time of the state \[s\].
    pub stamp_s: f64,
    /// Wall-clock time of publication \[ns since the epoch\] (latency measurement).
    pub wall_ns: u64,
    /// Sequence number, consecutive per publisher.
    pub seq: u64,
    /// The state.
    pub x: [f64; 8],
    /// [`StateSource`] code.
    pub source: u32,
    /// Reserved, zero.
    pub reserved: u32,
}

impl VehicleState {
    /// A state message.
    pub fn new(stamp_s: f64, seq: u64, x: [f64; 8], source: StateSource) -> Self {
        Self {
            stamp_s,
            wall_ns: crate::wall_ns(),
            seq,
            x,
            source: source.code(),
            reserved: 0,
        }
    }

    /// The source.
    pub fn source(&self) -> Result<StateSource, UnknownCode> {
        StateSource::from_code(self.source)
    }

    /// True when the stamp and every state component are finite.
    pub fn is_finite(&self) -> bool {
        self.stamp_s.is_finite() && self.x.iter().all(|v| v.is_finite())
    }
}
