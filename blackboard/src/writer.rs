//! [`Writer`]: publishes versions of one blackboard by filling loaned shared memory in place.

use std::ptr::NonNull;
use std::sync::Arc;

use mca_core::{BlackboardWriter, ModuleError};

use crate::error::BlackboardError;
use crate::header::{BoardHeader, MAGIC, monotonic_ns};
use crate::set::Svc;

pub(crate) type Pub = iceoryx2::port::publisher::Publisher<Svc, [u8], BoardHeader>;

/// Where the previous version lives. It stays valid and unchanged until the next send: the
/// service keeps a history of one, so the publisher holds that sample until a newer one
/// replaces it, and no loan can be handed a sample the publisher still holds.
struct LastSent(NonNull<u8>);

// SAFETY: the pointer is only dereferenced by the `Writer` that owns it, through `&mut self`,
// while the publisher (kept alive by the same `Writer`) holds the sample it points into.
unsafe impl Send for LastSent {}

/// Writes one blackboard. Never waits for readers: a loan always finds a free area, because
/// the publisher's segment holds one area per possible holder (each reader's buffer and borrow,
/// the history, the loan).
pub struct Writer {
    publisher: Arc<Pub>,
    name: String,
    size: usize,
    version: u64,
    last: Option<LastSent>,
}

impl Writer {
    pub(crate) fn new(publisher: Arc<Pub>, name: &str, size: usize) -> Writer {
        Writer {
            publisher,
            name: name.to_string(),
            size,
            version: 0,
            last: None,
        }
    }

    /// The blackboard's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The last version published (0 before the first).
    pub fn version(&self) -> u64 {
        self.version
    }

    /// Publishes a new version: `fill` writes the area in place (older bytes unspecified).
    #[inline]
    pub fn publish(&mut self, fill: &mut dyn FnMut(&mut [u8])) -> Result<u64, BlackboardError> {
        self.send(self.version + 1, None, false, fill)
    }

    /// Publishes a new version starting from a copy of the previous one.
    pub fn publish_update(
        &mut self,
        fill: &mut dyn FnMut(&mut [u8]),
    ) -> Result<u64, BlackboardError> {
        self.send(self.version + 1, None, true, fill)
    }

    /// Publishes a version under another writer's number and stamp (CLOCK_MONOTONIC ns of this
    /// host): a bridge republishes a remote writer's versions, so readers here see that writer's
    /// numbers (versions the link dropped stay skipped) and ages. Version 0 means "none yet" to
    /// readers and is refused. Later [`Writer::publish`] calls count on from `version`.
    pub fn publish_as(
        &mut self,
        version: u64,
        stamp_ns: u64,
        fill: &mut dyn FnMut(&mut [u8]),
    ) -> Result<u64, BlackboardError> {
        if version == 0 {
            return Err(BlackboardError::Send {
                name: self.name.clone(),
                version,
                detail: "version 0 is not a version".into(),
            });
        }
        self.send(version, Some(stamp_ns), false, fill)
    }

    /// Sends `version`, stamped `stamp_ns` or, without one, when `fill` is done.
    #[inline]
    fn send(
        &mut self,
        version: u64,
        stamp_ns: Option<u64>,
        copy_previous: bool,
        fill: &mut dyn FnMut(&mut [u8]),
    ) -> Result<u64, BlackboardError> {
        let fail = |e: &dyn core::fmt::Debug| BlackboardError::Send {
            name: self.name.clone(),
            version,
            detail: format!("{e:?}"),
        };
        let mut sample = self
            .publisher
            .loan_slice_uninit(self.size)
            .map_err(|e| fail(&e))?;
        let payload = sample.payload_mut();
        let len = payload.len();
        let ptr = payload.as_mut_ptr().cast::<u8>();
        // SAFETY: `ptr..ptr+len` is the loaned payload, ours alone until `send`. Treating its
        // `MaybeUninit<u8>` as `u8` is sound because every byte of it is initialised: iceoryx2
        // zeroes a data segment when it creates it, and afterwards only whole `u8` values are
        // ever written into it (by this function), and every bit pattern is a valid `u8`.
        // Handing out the older bytes rather than zeroing them first is what saves a full pass
        // over the area per write.
        let area = unsafe { std::slice::from_raw_parts_mut(ptr, len) };
        if copy_previous {
            match &self.last {
                // SAFETY: see `LastSent`: the previous payload, `len` bytes, held by the
                // publisher's history and never the area just loaned.
                Some(prev) => area
                    .copy_from_slice(unsafe { std::slice::from_raw_parts(prev.0.as_ptr(), len) }),
                None => area.fill(0),
            }
        }
        fill(area);
        *sample.user_header_mut() = BoardHeader {
            magic: MAGIC,
            version,
            stamp_ns: stamp_ns.unwrap_or_else(monotonic_ns),
            size: self.size as u64,
        };
        // SAFETY: every byte is initialised (see above).
        let sample = unsafe { sample.assume_init() };
        match sample.send() {
            Ok(_) => {
                self.version = version;
                self.last = NonNull::new(ptr).map(LastSent);
                Ok(version)
            }
            Err(e) => {
                // Whether the history still holds the old sample is unknown now.
                self.last = None;
                Err(fail(&e))
            }
        }
    }
}

impl BlackboardWriter for Writer {
    fn size(&self) -> usize {
        self.size
    }

    #[inline]
    fn write(&mut self, fill: &mut dyn FnMut(&mut [u8])) -> Result<u64, ModuleError> {
        Ok(self.publish(fill)?)
    }

    fn update(&mut self, fill: &mut dyn FnMut(&mut [u8])) -> Result<u64, ModuleError> {
        Ok(self.publish_update(fill)?)
    }
}
