//! The peer controllers hexa is measured against, flown in the same lockstep loop: today the
//! IPOPT reference, the paper's OCP in CasADi (`services/ipopt-reference/ipopt_reference.py`,
//! built into this binary so it runs from anywhere), in a Python process speaking
//! [`hexa_sim::ExternalController`]'s protocol.

use hexa_scenario::Scenario;
use hexa_sim::{ExternalController, SimError};
use std::path::{Path, PathBuf};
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
                let script = ipopt_reference_script()
                    .map_err(|e| SimError::External(format!("ipopt reference: {e}")))?;
                let mut command = Command::new(python);
                command.arg(script);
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

/// The reference's source written once to the temporary folder (named by its content, so
/// every process and version finds its own), for the interpreter to run.
pub fn ipopt_reference_script() -> std::io::Result<PathBuf> {
    static PATH: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    if let Some(p) = PATH.get() {
        return Ok(p.clone());
    }
    let hash = fnv1a(IPOPT_REFERENCE_PY.as_bytes());
    let dir = std::env::temp_dir();
    let path = dir.join(format!("hexa-ipopt-reference-{hash:016x}.py"));
    if !path.exists() {
        write_atomically(&dir, &path)?;
    }
    Ok(PATH.get_or_init(|| path).clone())
}

fn write_atomically(dir: &Path, path: &Path) -> std::io::Result<()> {
    let staging = dir.join(format!(
        ".hexa-ipopt-reference-{}-{:?}.py",
        std::process::id(),
        std::thread::current().id()
    ));
    std::fs::write(&staging, IPOPT_REFERENCE_PY)?;
    std::fs::rename(&staging, path)
}

/// FNV-1a of `bytes`: a name for content that is the same in every Rust version (unlike
/// `DefaultHasher`).
pub fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325_u64, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}
