//! The module API of mca-rs.
//!
//! A [`Module`] is the unit of control code, as in MCA2: it has four edges, each a named list of
//! `f64` elements described by an [`EdgeSpec`]:
//!
//! * control input and control output: commands flowing down towards the hardware,
//! * sensor input and sensor output: measurements flowing up towards deliberation.
//!
//! Every cycle the part runtime calls [`Module::sense`] (lower modules first), then
//! [`Module::control`] (upper modules first). Edges are resolved to element indices once, at
//! wiring time, so module code indexes slices and never looks anything up by string in a cycle.
//!
//! Bulk data (tactile frames, skill objects) goes through blackboards: a module declares
//! blackboard ports in its interface and receives [`BlackboardWriter`] / [`BlackboardReader`]
//! handles in [`Module::attach`].
//!
//! Module *types* are registered in a [`Registry`] with a [`ModuleDescriptor`]: a name, a doc
//! line, the parameters with defaults and ranges ([`ParamSpec`]), and a constructor. Config files
//! then create any number of instances of a type and wire them; nothing is recompiled to rewire.
//!
//! ```
//! use mca_core::*;
//!
//! /// Doubles its control input.
//! struct Gain { k: f64 }
//!
//! impl Module for Gain {
//!     fn interface(&self) -> Interface {
//!         Interface::new()
//!             .control_in(EdgeSpec::new(["x"]))
//!             .control_out(EdgeSpec::new(["y"]))
//!     }
//!     fn control(&mut self, _cx: &Cycle, io: &mut ControlIo<'_>) -> Result<(), ModuleError> {
//!         io.control_out.set(0, self.k * io.control_in.get(0));
//!         Ok(())
//!     }
//! }
//!
//! let mut registry = Registry::new();
//! registry.register(ModuleDescriptor {
//!     type_name: "example.gain",
//!     doc: "multiplies by k",
//!     params: vec![ParamSpec::f64("k", 2.0, "gain factor").range(-10.0, 10.0)],
//!     build: |p| Ok(Box::new(Gain { k: p.f64("k")? })),
//! }).unwrap();
//! let module = registry.build("example.gain", &ParamSet::defaults(&registry.get("example.gain").unwrap().params)).unwrap();
//! assert_eq!(module.interface().control_out.width(), 1);
//! ```

mod blackboard;
mod edge;
mod module;
mod param;
mod registry;

pub use blackboard::{
    BlackboardAccess, BlackboardPort, BlackboardReader, BlackboardView, BlackboardWriter, write_pod,
};
pub use bytemuck;
pub use edge::{EdgeIn, EdgeKind, EdgeOut, EdgeSpec, ElementSpec, Interface};
pub use module::{ControlIo, Cycle, Module, ModuleError, Passes, SenseIo};
pub use param::{ParamError, ParamKind, ParamSet, ParamSpec, ParamValue};
pub use registry::{BuildError, ModuleDescriptor, Registry, RegistryError, near_names};
