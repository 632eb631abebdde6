//! Named shared-memory blackboards: areas for data too large or too structured for edges
//! (tactile frames, images, skill objects), as in MCA2.
//!
//! A [`BlackboardSet`] holds the blackboards of one system prefix. It hands out a [`Writer`]
//! (`set.writer(name, size)`) and any number of [`Reader`]s (`set.reader(name)`), which
//! implement mca-core's [`BlackboardWriter`](mca_core::BlackboardWriter) and
//! [`BlackboardReader`](mca_core::BlackboardReader), so module code never names iceoryx2.
//! [`Bindings`] turns the config's port-to-blackboard binding into the
//! [`BlackboardAccess`](mca_core::BlackboardAccess) a module receives in `attach`.
//! `set.list()` and `set.peek(name, wait)` serve the admin tool.
//!
//! Underneath each blackboard is an iceoryx2 publish-subscribe service of `[u8]` with a
//! [`BoardHeader`] (version from 1, CLOCK_MONOTONIC stamp): a write loans an area, lets the
//! caller fill it in place and sends it; a reader keeps the newest version borrowed and returns
//! a view into shared memory. Nothing is copied by the framework, the writer never waits for
//! readers, and a reader never sees a version being written.
//!
//! ```
//! use mca_core::{BlackboardReader, BlackboardWriter};
//! # let prefix = format!("doc-{}", std::process::id());
//! let set = mca_blackboard::BlackboardSet::new(&prefix)?;
//! let mut w = set.writer("frame", 64)?;
//! let mut r = set.reader("frame")?;
//! w.write(&mut |area| area.fill(7))?;
//! let v = r.latest().expect("a version");
//! assert_eq!((v.version, v.bytes.len(), v.bytes[63]), (1, 64, 7));
//! # drop((r, w, set));
//! # mca_blackboard::BlackboardSet::remove_idle_leftovers(&prefix);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod access;
pub mod bench;
mod error;
mod header;
pub mod modules;
pub mod pattern;
mod reader;
mod set;
mod writer;

#[cfg(test)]
mod tests;

pub use access::Bindings;
pub use error::BlackboardError;
pub use header::{BoardHeader, file_prefix, monotonic_ns};
pub use modules::register;
pub use reader::Reader;
pub use set::{BlackboardSet, BoardInfo, Options};
pub use writer::Writer;
