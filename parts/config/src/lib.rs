//! System configuration: TOML files in, a checked [`System`] graph out.
//!
//! Loading runs in two stages, as the style guide asks: [`raw`] holds serde structs that reject
//! unknown fields (with their line), then [`check`](check::check) cross-checks names, types, widths and
//! thread loops into a [`System`] where every reference is an index. Every error is a
//! [`ConfigError`] naming file, line and column. [`render`] draws the graph as text, dot, JSON or
//! mermaid.
//!
//! ```
//! use mca_config::{load_str, render::Format};
//! let registry = mca_core::Registry::new();
//! let err = load_str("demo.toml", "[system]\nname = \"x\"\n[parts.p]\n", &registry).unwrap_err();
//! assert!(err.to_string().starts_with("demo.toml:3:"));
//! ```

pub mod check;
pub mod duration;
mod error;
pub mod graph;
pub mod raw;
pub mod render;
pub mod source;

use std::path::{Path, PathBuf};

use mca_core::Registry;

pub use duration::{format_duration, parse_duration};
pub use error::{ConfigError, ConfigErrorKind, ConfigErrors, Loc};
pub use graph::*;
pub use source::{FsLoader, Loader, MemLoader};

/// Loads and checks a config file and its includes from disk.
pub fn load(path: &Path, registry: &Registry) -> Result<System, ConfigErrors> {
    load_with(&FsLoader, path, registry)
}

/// Loads and checks a config through any loader (e.g. embedded files).
pub fn load_with(
    loader: &dyn Loader,
    path: &Path,
    registry: &Registry,
) -> Result<System, ConfigErrors> {
    let files = source::load_all(loader, path)?;
    check::check(&files, registry)
}

/// Checks config text held in memory under a display name (no includes beyond that name).
pub fn load_str(name: &str, text: &str, registry: &Registry) -> Result<System, ConfigErrors> {
    let loader = MemLoader(vec![(PathBuf::from(name), text.to_string())]);
    load_with(&loader, Path::new(name), registry)
}

#[cfg(test)]
mod tests;
