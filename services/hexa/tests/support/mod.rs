//! What the `hexa` binary's tests share: the binary, run from the repository's root, and a
//! scratch folder per test process.

// Each test binary compiles this module and uses its own part of it.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::Command;

/// The `hexa` binary cargo built for these tests, run from the repository's root.
pub fn hexa() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_hexa"));
    c.current_dir(root());
    c
}

/// The repository's root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A scratch folder `hexa-<suite>-<pid>-<name>` in the system's temporary folder.
pub fn tmp(suite: &str, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hexa-{suite}-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp dir");
    dir
}
