//! The modules of the small default control system and of the framework benchmarks.
//!
//! * [`Plant`] (`demo.plant`): a simulated mass on a damped slide, driven by a force, measured with
//!   Gaussian sensor noise; meant for a 1 kHz thread.
//! * [`Pid`] (`demo.pid`): a PID position controller with anti-windup, meant for 100 Hz.
//! * [`Supervisor`] (`demo.supervisor`): switches the setpoint between two values and reports how
//!   well the plant follows, meant for 10 Hz.
//! * [`Echo`] and [`Ping`] (`bench.echo`, `bench.ping`): the two ends of the edge benchmark.
//!
//! Together the first three make a real closed loop across three parts at three rates.

mod bench;
mod pid;
mod plant;
mod supervisor;

pub use bench::{Echo, Ping, PingStats, ping_stats, reserve_ping_stats};
pub use pid::Pid;
pub use plant::Plant;
pub use supervisor::Supervisor;

use mca_core::{Registry, RegistryError};

/// Registers every module type of this crate.
pub fn register(r: &mut Registry) -> Result<(), RegistryError> {
    r.register(plant::descriptor())?;
    r.register(pid::descriptor())?;
    r.register(supervisor::descriptor())?;
    r.register(bench::echo_descriptor())?;
    r.register(bench::ping_descriptor())?;
    Ok(())
}
