//! Helpers shared by the system tests.

#![allow(dead_code)]

use std::path::PathBuf;
use std::process::Command;

/// The `mca` binary built for these tests.
pub fn mca() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mca"))
}

/// The repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `../shared/data/...` beside the repository, when present.
pub fn shared_data(rel: &str) -> Option<PathBuf> {
    let p = root().join("..").join("shared").join("data").join(rel);
    p.exists().then_some(p)
}
