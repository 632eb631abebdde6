//! Framework adapters of this crate:
//!
//! * `robot.sim` ([`sim`]): the simulated robot, setpoints in, state out ([`crate::edges`]).
//! * `robot.skills` ([`skills`]): the arm and hand planners executing skill objects; requests
//!   in and signals out in the layouts of [`crate::skill::wire`], the robot state in and the
//!   setpoints out in the layouts of [`crate::edges`].
//! * `robot.guard` ([`guard`]): the stop line between the skills and the driver.

pub mod guard;
pub mod harness;
pub mod sim;
pub mod skills;

use mca_core::{Registry, RegistryError};

/// Registers `robot.sim` and `robot.skills`.
pub fn register(r: &mut Registry) -> Result<(), RegistryError> {
    r.register(sim::descriptor())?;
    r.register(skills::descriptor())?;
    r.register(guard::descriptor())?;
    Ok(())
}
