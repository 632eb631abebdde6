//! Every module type the `mca` binary can instantiate. Each crate registers its own types.

use mca_core::Registry;

/// The registry of all module types linked into this binary.
pub fn registry() -> anyhow::Result<Registry> {
    let mut r = Registry::new();
    // One line per module crate.
    let _ = &mut r;
    Ok(r)
}
