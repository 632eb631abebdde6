//! Every module type the `mca` binary can instantiate. Each crate registers its own types.

use mca_core::Registry;

/// The registry of all module types linked into this binary.
pub fn registry() -> anyhow::Result<Registry> {
    let mut r = Registry::new();
    // One line per module crate.
    mca_proactive::register(&mut r)?;
    mca_demo_modules::register(&mut r)?;
    mca_symbols::register(&mut r)?;
    mca_language::register(&mut r)?;
    mca_tactile::register(&mut r)?;
    mca_robot::register(&mut r)?;
    mca_planner::register(&mut r)?;
    mca_blackboard::register(&mut r)?;
    let _ = &mut r;
    Ok(r)
}
