//! Python packages for the tests that check hexa against third-party readers and clients (the
//! `mcap` reader today), installed by the tests themselves: `cargo test` needs nothing but
//! `python3` with `pip` on the machine.
//!
//! The packages go into `target/python/<name>` (`pip install --target`), made once per set of
//! pinned requirements and reused by every later run; a half-made folder is never seen, because
//! it is built under a temporary name and renamed into place (concurrent test processes race
//! harmlessly: the first rename wins, the others drop their copy).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The requirements of the tests' Python environment, pinned so every machine runs the same
/// reader: `mcap` (the reference MCAP reader, Foxglove's).
pub const REQUIREMENTS: &[&str] = &["mcap==1.6.0"];

/// CasADi (its wheel ships IPOPT) and numpy, for the IPOPT reference controller.
pub const CASADI_REQUIREMENTS: &[&str] = &["casadi==3.8.2", "numpy==2.4.6"];

/// A folder of installed Python packages and the interpreter to run with it.
#[derive(Debug, Clone)]
pub struct PythonEnv {
    site: PathBuf,
}

/// Why the tests' Python environment could not be made.
#[derive(Debug, thiserror::Error)]
pub enum PythonEnvError {
    /// `python3` is not on the PATH.
    #[error("python3 is not on the PATH: the tests need Python 3 with pip ({0})")]
    NoPython(std::io::Error),
    /// pip failed (offline, or the package index refused).
    #[error(
        "`python3 -m pip install --target {dir} {packages}` failed (the tests need PyPI once, then reuse {dir}):\n{stderr}"
    )]
    Pip {
        /// The folder being made.
        dir: String,
        /// The requirements.
        packages: String,
        /// What pip said.
        stderr: String,
    },
    /// The folder could not be made or moved.
    #[error("{what} {path}: {source}")]
    Io {
        /// The operation.
        what: &'static str,
        /// The path.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}

impl PythonEnv {
    /// The environment with [`REQUIREMENTS`] under `target_dir/python`, installed on first use.
    pub fn get(target_dir: &Path) -> Result<Self, PythonEnvError> {
        Self::with(target_dir, REQUIREMENTS)
    }

    /// An environment with `requirements` (pip requirement strings) under `target_dir/python`.
    pub fn with(target_dir: &Path, requirements: &[&str]) -> Result<Self, PythonEnvError> {
        let name = folder_name(requirements);
        let site = target_dir.join("python").join(&name);
        if site.join(".complete").exists() {
            return Ok(Self { site });
        }
        let parent = target_dir.join("python");
        std::fs::create_dir_all(&parent).map_err(|source| PythonEnvError::Io {
            what: "creating",
            path: parent.clone(),
            source,
        })?;
        // Unique per process and thread: concurrent installers never share a staging folder.
        static INSTALLS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let install = INSTALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let staging = parent.join(format!(".{name}.{}.{install}", std::process::id()));
        let _ = std::fs::remove_dir_all(&staging);
        let out = Command::new("python3")
            .args([
                "-m",
                "pip",
                "install",
                "--quiet",
                "--disable-pip-version-check",
                "--no-input",
                "--target",
            ])
            .arg(&staging)
            .args(requirements)
            .output()
            .map_err(PythonEnvError::NoPython)?;
        if !out.status.success() {
            let _ = std::fs::remove_dir_all(&staging);
            return Err(PythonEnvError::Pip {
                dir: site.display().to_string(),
                packages: requirements.join(" "),
                stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
            });
        }
        let marker = staging.join(".complete");
        std::fs::write(&marker, requirements.join("\n")).map_err(|source| PythonEnvError::Io {
            what: "writing",
            path: marker,
            source,
        })?;
        if std::fs::rename(&staging, &site).is_err() {
            // Another test process installed the same set first: use its folder.
            let _ = std::fs::remove_dir_all(&staging);
            if !site.join(".complete").exists() {
                return Err(PythonEnvError::Io {
                    what: "moving the packages into",
                    path: site,
                    source: std::io::Error::other("the folder exists but is incomplete"),
                });
            }
        }
        Ok(Self { site })
    }

    /// The environment for tests, beside the running test's `target/<profile>`; panics with
    /// what to do when it cannot be made.
    pub fn for_tests() -> Self {
        Self::for_tests_with(REQUIREMENTS)
    }

    /// [`for_tests`](Self::for_tests) with other `requirements`.
    pub fn for_tests_with(requirements: &[&str]) -> Self {
        let target = crate::hexa_exe()
            .parent()
            .and_then(Path::parent)
            .map(Path::to_path_buf)
            .expect("target dir");
        Self::with(&target, requirements)
            .unwrap_or_else(|e| panic!("the tests' Python packages: {e}"))
    }

    /// The folder holding the packages.
    pub fn site(&self) -> &Path {
        &self.site
    }

    /// `python3 -c SCRIPT ARGS…` with the packages importable.
    pub fn run_script(&self, script: &str, args: &[&std::ffi::OsStr]) -> std::io::Result<Output> {
        Command::new("python3")
            .arg("-c")
            .arg(script)
            .args(args)
            .env("PYTHONPATH", &self.site)
            .env("PYTHONDONTWRITEBYTECODE", "1")
            .output()
    }

    /// Runs the script file `script` with `args` and parses what it prints as JSON; panics with
    /// its stderr when it fails.
    pub fn run_json(&self, script: &Path, args: &[&std::ffi::OsStr]) -> serde_json::Value {
        let text =
            std::fs::read_to_string(script).unwrap_or_else(|e| panic!("{}: {e}", script.display()));
        let out = self.run_script(&text, args).expect("python3 runs");
        assert!(
            out.status.success(),
            "{} failed on {args:?}:\n{}",
            script.display(),
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice(&out.stdout).expect("the script's JSON")
    }
}

/// A folder name for a set of requirements: readable, and another set gets another folder.
fn folder_name(requirements: &[&str]) -> String {
    let joined = requirements.join(" ");
    let hash = hexa::reference::fnv1a(joined.as_bytes());
    format!("env-{hash:016x}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn another_set_of_requirements_gets_another_folder() {
        assert_eq!(folder_name(&["mcap==1.6.0"]), folder_name(&["mcap==1.6.0"]));
        assert_ne!(folder_name(&["mcap==1.6.0"]), folder_name(&["mcap==1.3.0"]));
        assert_ne!(folder_name(&["a", "b"]), folder_name(&["ab"]));
    }
}
