//! Helpers for the cross-process tests in `tests/*.rs`: where the built binaries are, unique
//! names per test, and reading `hexa bus echo` output.
//!
//! The tests run the release binaries that `cargo test --workspace --release` builds beside
//! them (`target/release/hexa`).

#![warn(missing_docs)]

pub mod compose;
pub mod observe;
pub mod python;
pub mod stack;

pub use hexa::procs::{Proc, free_port};
use std::path::PathBuf;
use std::time::Duration;

/// The `hexa` binary next to the running test executable.
pub fn hexa_exe() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    // target/<profile>/deps/<test> → target/<profile>/hexa
    let dir = exe.parent().and_then(|d| d.parent()).expect("target dir");
    let bin = dir.join("hexa");
    assert!(
        bin.exists(),
        "{} is missing: run the tests with `cargo test --workspace --release` (it builds the binaries)",
        bin.display()
    );
    bin
}

/// Spawns `hexa ARGS…`.
pub fn hexa(name: &str, args: &[&str]) -> Proc {
    let args: Vec<String> = args.iter().map(|a| a.to_string()).collect();
    Proc::spawn_exe(&hexa_exe(), name, &args).expect("spawn hexa")
}

/// Spawns `hexa ARGV…` (a command line built by `hexa::topology` or `hexa::launch`).
pub fn spawn(name: &str, argv: &[String]) -> Proc {
    Proc::spawn_exe(&hexa_exe(), name, argv).expect("spawn hexa")
}

/// A name unique to this test process and `tag` (iceoryx2 domains, Zenoh node names).
pub fn unique(tag: &str) -> String {
    format!("t{}{}", std::process::id(), tag)
}

/// Waits for `hexa bus echo`'s summary line and parses it.
pub fn summary(echo: &mut Proc, timeout: Duration) -> serde_json::Value {
    let line = echo.wait_line("summary ", timeout).expect("echo summary");
    serde_json::from_str(&line["summary ".len()..]).expect("summary JSON")
}

/// A message line of `hexa bus echo` (without --quiet), or `None` for other lines.
pub fn message(line: &str) -> Option<serde_json::Value> {
    line.starts_with('{')
        .then(|| serde_json::from_str(line).ok())
        .flatten()
}
