//! The peer controllers hexa is measured against, flown in the same lockstep loop: today the
//! IPOPT reference, the paper's OCP in CasADi (`services/ipopt-reference/ipopt_reference.py`,
//! built into this binary so it runs from anywhere), in a Python process speaking
//! [`hexa_sim::ExternalController`]'s protocol.

use hexa_scenario::Scenario;
use hexa_sim::{ExternalController, SimError};
use std::ffi::OsString;
use std::process::Command;

/// The reference controller's source.
pub const IPOPT_REFERENCE_PY: &str = include_str!("../../ipopt-reference/ipopt_reference.py");

/// Obstacles the reference considers per tick (the nearest; the paper's OCP has them all, and
/// no generated scenario holds more).
pub const REFERENCE_OBSTACLE_SLOTS: usize = 8;

/// A peer controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ReferenceKind {
    /// The paper's OCP (soft L1 obstacle rows, no margin, no estimator) solved to convergence by
    /// IPOPT through CasADi at every tick; needs `python3 -m pip install casadi`.
    Ipopt,
}

impl ReferenceKind {
    /// The name printed in tables.
    pub fn label(self) -> &'static str {
        match self {
            ReferenceKind::Ipopt => "ipopt",
        }
    }

    /// Starts the peer for `scenario`, with `python` as the interpreter.
    pub fn spawn(
        self,
        python: &std::path::Path,
        scenario: &Scenario,
    ) -> Result<ExternalController, SimError> {
        match self {
            ReferenceKind::Ipopt => {
                let mut command = Command::new(python);
                command.arg("-c").arg(OsString::from(IPOPT_REFERENCE_PY));
                ExternalController::spawn(
                    "ipopt reference",
                    command,
                    scenario,
                    REFERENCE_OBSTACLE_SLOTS,
                )
            }
        }
    }
}
