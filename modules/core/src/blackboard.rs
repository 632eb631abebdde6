//! Blackboards as modules see them: named shared-memory areas for bulk data (tactile frames,
//! skill objects), declared as ports in a module's [`Interface`](crate::Interface) and bound to
//! system-wide blackboards by the config. The part runtime hands a module its handles through
//! [`Module::attach`](crate::Module::attach); module code never sees the transport behind them.

use std::time::Duration;

use crate::ModuleError;

/// A blackboard port a module declares.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct BlackboardPort {
    /// The port name, unique within the module (config binds `module.port` to a blackboard).
    pub port: String,
    /// Size of the area in bytes (the writer's declaration is the blackboard's size).
    pub size: usize,
}

/// The latest consistent version of a blackboard, borrowed without copying.
pub struct BlackboardView<'a> {
    /// The whole area, exactly as the writer left it when it published this version.
    pub bytes: &'a [u8],
    /// Counts writes from 1.
    pub version: u64,
    /// Time since the writer published this version.
    pub age: Duration,
}

impl BlackboardView<'_> {
    /// The area as a `#[repr(C)]` plain-data value, when size and alignment fit.
    pub fn as_pod<T: bytemuck::AnyBitPattern>(&self) -> Option<&T> {
        bytemuck::try_from_bytes(self.bytes.get(..std::mem::size_of::<T>())?).ok()
    }

    /// The area as a slice of plain-data values (as many whole values as fit).
    pub fn as_pod_slice<T: bytemuck::AnyBitPattern>(&self) -> Option<&[T]> {
        let n = self.bytes.len() / std::mem::size_of::<T>().max(1);
        bytemuck::try_cast_slice(self.bytes.get(..n * std::mem::size_of::<T>())?).ok()
    }
}

/// Writes one blackboard. Writing never waits for readers.
pub trait BlackboardWriter: Send {
    /// Size of the area in bytes.
    fn size(&self) -> usize;
    /// Fills a fresh version of the whole area in place and publishes it; returns its version.
    /// `fill` gets the area where the new version will live, holding unspecified older bytes
    /// (zeros or some earlier version), and must write every byte it cares about: handing over
    /// the previous version would cost a full copy of the area on every write. Use
    /// [`update`](BlackboardWriter::update) to change only part of the latest version.
    fn write(&mut self, fill: &mut dyn FnMut(&mut [u8])) -> Result<u64, ModuleError>;

    /// Like [`write`](BlackboardWriter::write), but `fill` gets the area initialised with the
    /// latest version's bytes (zeros before the first), so a partial update only writes what
    /// changed. Costs one copy of the area. The default refuses: a writer that cannot read back
    /// what it published must not pretend to.
    fn update(&mut self, fill: &mut dyn FnMut(&mut [u8])) -> Result<u64, ModuleError> {
        let _ = fill;
        Err(ModuleError::failed(
            "this blackboard writer cannot update in place; use write",
        ))
    }
}

/// Reads one blackboard.
pub trait BlackboardReader: Send {
    /// The latest version, if the writer published one; never a torn write.
    fn latest(&mut self) -> Option<BlackboardView<'_>>;
}

/// What the runtime offers a module in [`Module::attach`](crate::Module::attach).
pub trait BlackboardAccess {
    /// The writer for a port the module declared with `Interface::writes`.
    fn writer(&mut self, port: &str) -> Result<Box<dyn BlackboardWriter>, ModuleError>;
    /// The reader for a port the module declared with `Interface::reads`.
    fn reader(&mut self, port: &str) -> Result<Box<dyn BlackboardReader>, ModuleError>;
}

/// Writes a plain-data value as the whole content of a blackboard.
pub fn write_pod<T: bytemuck::NoUninit>(
    w: &mut dyn BlackboardWriter,
    value: &T,
) -> Result<u64, ModuleError> {
    let src = bytemuck::bytes_of(value);
    w.write(&mut |area: &mut [u8]| {
        let n = src.len().min(area.len());
        area[..n].copy_from_slice(&src[..n]);
        // `write` hands over an area with older bytes: a reader must not see them past the value.
        area[n..].fill(0);
    })
}
