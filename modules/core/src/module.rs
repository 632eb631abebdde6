//! The [`Module`] trait and what a module sees in a cycle.

use std::time::Duration;

use crate::BlackboardAccess;
use crate::edge::{EdgeIn, EdgeOut, Interface};
use crate::param::{ParamSet, ParamValue};

/// Timing facts of the current cycle, the same for every module of a thread.
#[derive(Debug, Clone, Copy)]
pub struct Cycle {
    /// Cycle counter of the thread, from 0.
    pub count: u64,
    /// Monotonic time at which this cycle was due, measured from the part's start.
    pub now: Duration,
    /// The thread's cycle time (zero for an input-triggered thread).
    pub period: Duration,
}

impl Cycle {
    /// Seconds since the part started, at the cycle's deadline.
    pub fn t(&self) -> f64 {
        self.now.as_secs_f64()
    }

    /// The cycle time in seconds.
    pub fn dt(&self) -> f64 {
        self.period.as_secs_f64()
    }
}

/// The edges during the sense pass: read every input, write the sensor output.
pub struct SenseIo<'a> {
    pub sensor_in: EdgeIn<'a>,
    pub control_in: EdgeIn<'a>,
    pub sensor_out: EdgeOut<'a>,
}

/// The edges during the control pass: read every input and the own sensor output,
/// write the control output.
pub struct ControlIo<'a> {
    pub control_in: EdgeIn<'a>,
    pub sensor_in: EdgeIn<'a>,
    pub sensor_out: &'a [f64],
    pub control_out: EdgeOut<'a>,
}

/// Why a module's cycle failed. The thread's supervisor policy decides what happens next.
#[derive(Debug, thiserror::Error)]
pub enum ModuleError {
    /// A transient problem; the module can go on next cycle.
    #[error("{0}")]
    Failed(String),
    /// The module cannot go on (hardware lost, invariant broken).
    #[error("fatal: {0}")]
    Fatal(String),
}

impl ModuleError {
    pub fn failed(msg: impl Into<String>) -> ModuleError {
        ModuleError::Failed(msg.into())
    }
    pub fn fatal(msg: impl Into<String>) -> ModuleError {
        ModuleError::Fatal(msg.into())
    }
}

/// Which of the two passes of a cycle a module takes part in ([`Module::passes`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Passes {
    /// `sense` and `control`, the default.
    #[default]
    Both,
    /// Only `sense`: the module has no control output.
    Sense,
    /// Only `control`: the module has no sensor output.
    Control,
}

impl Passes {
    /// True when the runtime calls `sense`.
    pub fn sense(self) -> bool {
        self != Passes::Control
    }
    /// True when the runtime calls `control`.
    pub fn control(self) -> bool {
        self != Passes::Sense
    }
}

/// A controller module: the user trait of the framework.
///
/// Every hook has a default, so a module implements only what it needs. Hooks run on the module's
/// thread; none runs concurrently with another hook of the same module.
pub trait Module: Send {
    /// The four edges of this instance. Called once after construction; the answer must not change.
    fn interface(&self) -> Interface;

    /// Runs once in the part process before the first cycle: open hardware, allocate buffers.
    /// An error here stops the part before any cycle ran.
    fn init(&mut self) -> Result<(), ModuleError> {
        Ok(())
    }

    /// Runs once on the module's own thread before the first cycle, after `init`, for modules
    /// that declared blackboard ports: take the writer and reader handles here and keep them.
    fn attach(&mut self, _blackboards: &mut dyn BlackboardAccess) -> Result<(), ModuleError> {
        Ok(())
    }

    /// Answers a text request from outside (the admin tool's `mca admin request`, a dialog
    /// utterance from `mca say`). Runs between cycles on the module's thread. Modules without a
    /// text interface keep the default, which refuses.
    fn request(&mut self, _text: &str) -> Result<String, ModuleError> {
        Err(ModuleError::failed("this module takes no requests"))
    }

    /// The passes this module implements; the runtime calls only those. A pass left out costs
    /// nothing in the cycle, which counts where a sample's way through a part is a few hundred
    /// nanoseconds (an input-triggered relay, a driver). A module that leaves out `sense` takes
    /// all its inputs at its `control` call and must have no sensor output; one that leaves out
    /// `control` must have no control output (the config check refuses either). Called once after
    /// construction; the answer must not change. A module that wraps another keeps the default
    /// unless neither it nor the module it wraps does anything in the pass it leaves out.
    fn passes(&self) -> Passes {
        Passes::Both
    }

    /// Computes the sensor output from the sensor input. Runs every cycle, lower modules first.
    fn sense(&mut self, _cycle: &Cycle, _io: &mut SenseIo<'_>) -> Result<(), ModuleError> {
        Ok(())
    }

    /// Computes the control output from the control input. Runs every cycle after the whole
    /// sense pass, upper modules first.
    fn control(&mut self, _cycle: &Cycle, _io: &mut ControlIo<'_>) -> Result<(), ModuleError> {
        Ok(())
    }

    /// A parameter was changed at run time (already checked against its spec). Runs between
    /// cycles, before the next `sense`. `params` holds every current value.
    fn param_changed(
        &mut self,
        _name: &str,
        _value: &ParamValue,
        _params: &ParamSet,
    ) -> Result<(), ModuleError> {
        Ok(())
    }

    /// Runs once when the part stops in order: bring hardware to a safe state, flush logs.
    fn shutdown(&mut self) {}
}
