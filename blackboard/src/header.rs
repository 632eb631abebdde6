//! What travels beside every blackboard version: the [`BoardHeader`] iceoryx2 carries as user
//! header, and the clock its stamps come from.

use iceoryx2::prelude::ZeroCopySend;

/// Identifies samples written by this crate's layout. A reader refuses anything else, so a
/// sample from another build with a different header never reaches module code.
pub(crate) const MAGIC: u64 = u64::from_le_bytes(*b"mcaBB\x00\x01\x00");

/// The header of one blackboard version.
#[derive(Debug, Default, Clone, Copy, ZeroCopySend)]
#[repr(C)]
pub struct BoardHeader {
    /// [`MAGIC`]: the layout this header was written with.
    pub magic: u64,
    /// Counts the writer's versions from 1.
    pub version: u64,
    /// CLOCK_MONOTONIC when the version was published, in ns: one clock for every process of
    /// the host, so a reader in another part gets a true age.
    pub stamp_ns: u64,
    /// The size the writer declared; a payload of any other length is refused.
    pub size: u64,
}

/// CLOCK_MONOTONIC in ns.
#[inline]
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes only the timespec we pass; CLOCK_MONOTONIC always exists on Linux.
    unsafe {
        libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts);
    }
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// The iceoryx2 file prefix of a system prefix. Must stay equal to the runtime's
/// `Transport::file_prefix` (mca-runtime depends on this crate, not the other way round), so the
/// edges and blackboards of one system share one namespace in /dev/shm and one cleanup.
pub fn file_prefix(prefix: &str) -> String {
    let clean: String = prefix
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .take(40)
        .collect();
    format!("mca_{clean}_")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monotonic_clock_advances() {
        let a = monotonic_ns();
        std::thread::sleep(std::time::Duration::from_millis(2));
        let b = monotonic_ns();
        assert!(b >= a + 2_000_000, "{a} then {b}");
    }

    #[test]
    fn file_prefix_is_clean() {
        assert_eq!(file_prefix("mca"), "mca_mca_");
        assert_eq!(file_prefix("a/b c"), "mca_a_b_c_");
    }
}
