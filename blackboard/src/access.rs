//! [`Bindings`]: the config's binding of module ports to blackboards, offered to a module in
//! `Module::attach` as mca-core's [`BlackboardAccess`].

use std::collections::BTreeMap;

use mca_core::{BlackboardAccess, BlackboardReader, BlackboardWriter, ModuleError};

use crate::set::BlackboardSet;

/// The blackboards one module's ports are bound to.
pub struct Bindings<'a> {
    set: &'a BlackboardSet,
    module: String,
    writes: BTreeMap<String, (String, usize)>,
    reads: BTreeMap<String, String>,
}

impl<'a> Bindings<'a> {
    /// No bindings yet, for the module named `module` (used in error messages).
    pub fn new(set: &'a BlackboardSet, module: &str) -> Bindings<'a> {
        Bindings {
            set,
            module: module.to_string(),
            writes: BTreeMap::new(),
            reads: BTreeMap::new(),
        }
    }

    /// Binds a written port (declared with `size` bytes) to a blackboard.
    pub fn write(mut self, port: &str, blackboard: &str, size: usize) -> Bindings<'a> {
        self.writes
            .insert(port.to_string(), (blackboard.to_string(), size));
        self
    }

    /// Binds a read port to a blackboard.
    pub fn read(mut self, port: &str, blackboard: &str) -> Bindings<'a> {
        self.reads.insert(port.to_string(), blackboard.to_string());
        self
    }
}

/// The error for a port the config did not bind, with near port names.
fn unbound<'k>(
    module: &str,
    kind: &str,
    port: &str,
    known: impl Iterator<Item = &'k String>,
) -> ModuleError {
    let near = mca_core::near_names(port, known.map(String::as_str));
    let hint = if near.is_empty() {
        String::new()
    } else {
        format!(" (did you mean {}?)", near.join(" or "))
    };
    ModuleError::failed(format!(
        "module '{module}' asked for {kind} port '{port}', which the config binds to no blackboard{hint}"
    ))
}

impl BlackboardAccess for Bindings<'_> {
    fn writer(&mut self, port: &str) -> Result<Box<dyn BlackboardWriter>, ModuleError> {
        match self.writes.get(port) {
            Some((board, size)) => Ok(Box::new(self.set.writer(board, *size)?)),
            None => Err(unbound(&self.module, "written", port, self.writes.keys())),
        }
    }

    fn reader(&mut self, port: &str) -> Result<Box<dyn BlackboardReader>, ModuleError> {
        match self.reads.get(port) {
            Some(board) => Ok(Box::new(self.set.reader(board)?)),
            None => Err(unbound(&self.module, "read", port, self.reads.keys())),
        }
    }
}
