//! [`Reader`]: keeps the newest version of one blackboard borrowed in shared memory and hands
//! out views of it, so reading never copies the area.

use std::time::Duration;

use mca_core::{BlackboardReader, BlackboardView};

use crate::error::BlackboardError;
use crate::header::{BoardHeader, MAGIC, monotonic_ns};
use crate::set::Svc;

type Sub = iceoryx2::port::subscriber::Subscriber<Svc, [u8], BoardHeader>;
type Version = iceoryx2::sample::Sample<Svc, [u8], BoardHeader>;

/// Reads one blackboard.
pub struct Reader {
    subscriber: Sub,
    name: String,
    latest: Option<Version>,
    expect_size: Option<usize>,
    refused: u64,
    last_problem: Option<String>,
}

impl Reader {
    pub(crate) fn new(subscriber: Sub, name: &str) -> Reader {
        Reader {
            subscriber,
            name: name.to_string(),
            latest: None,
            expect_size: None,
            refused: 0,
            last_problem: None,
        }
    }

    /// Refuses versions whose size is not `size` (for a reader that casts the area to a type).
    pub fn expect_size(mut self, size: usize) -> Reader {
        self.expect_size = Some(size);
        self
    }

    /// The blackboard's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Versions refused as malformed so far (wrong layout, wrong size).
    pub fn refused(&self) -> u64 {
        self.refused
    }

    /// Why the last version was refused or the last receive failed.
    pub fn last_problem(&self) -> Option<&str> {
        self.last_problem.as_deref()
    }

    /// Takes the newest version if one arrived since the last call. Returns true when it did.
    /// A malformed version is refused (counted, reason kept) and leaves no version held.
    #[inline]
    pub fn poll(&mut self) -> Result<bool, BlackboardError> {
        let fail = |e: &dyn core::fmt::Debug| BlackboardError::Receive {
            name: self.name.clone(),
            detail: format!("{e:?}"),
        };
        if self.latest.is_some() {
            if !self.subscriber.has_samples().map_err(|e| fail(&e))? {
                return Ok(false);
            }
            // One borrow per reader (see the service settings): release the old version first.
            // Only this reader takes from its buffer, so the sample seen above is still there.
            self.latest = None;
        }
        let Some(sample) = self.subscriber.receive().map_err(|e| fail(&e))? else {
            return Ok(false);
        };
        let h = *sample.user_header();
        let len = sample.payload().len();
        let problem = if h.magic != MAGIC {
            Some(format!(
                "version with foreign header layout (magic {:#018x})",
                h.magic
            ))
        } else if h.size != len as u64 {
            Some(format!(
                "version {} has {len} bytes but its header says {}",
                h.version, h.size
            ))
        } else {
            self.expect_size
                .filter(|n| *n != len)
                .map(|n| format!("version {} has {len} bytes, expected {n}", h.version))
        };
        if let Some(p) = problem {
            self.refused += 1;
            self.last_problem = Some(format!("blackboard '{}': refused {p}", self.name));
            return Ok(false);
        }
        self.latest = Some(sample);
        Ok(true)
    }

    /// The version currently held, without looking for a newer one.
    #[inline]
    pub fn view(&self) -> Option<BlackboardView<'_>> {
        let s = self.latest.as_ref()?;
        let h = s.user_header();
        Some(BlackboardView {
            bytes: s.payload(),
            version: h.version,
            age: Duration::from_nanos(monotonic_ns().saturating_sub(h.stamp_ns)),
        })
    }
}

impl BlackboardReader for Reader {
    #[inline]
    fn latest(&mut self) -> Option<BlackboardView<'_>> {
        if let Err(e) = self.poll() {
            // The trait has no error channel: keep the reason for `last_problem` and go on
            // with the version held, which is still consistent.
            self.last_problem = Some(e.to_string());
        }
        self.view()
    }
}
