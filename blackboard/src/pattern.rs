//! The test pattern of this crate's tests, benchmark and check modules: the version number in
//! every 8-byte word (low byte in a shorter tail), so a torn read shows as disagreeing words.

/// Writes `version` into every word of `area`.
#[inline]
pub fn fill(area: &mut [u8], version: u64) {
    let word = version.to_le_bytes();
    let mut words = area.chunks_exact_mut(8);
    for w in &mut words {
        w.copy_from_slice(&word);
    }
    for (b, v) in words.into_remainder().iter_mut().zip(word) {
        *b = v;
    }
}

/// The version every word of `bytes` holds, or None when they disagree (a torn version) or
/// the area is empty.
pub fn check(bytes: &[u8]) -> Option<u64> {
    let first: [u8; 8] = match bytes.get(..8) {
        Some(w) => w.try_into().ok()?,
        None => {
            let mut w = [0u8; 8];
            w[..bytes.len()].copy_from_slice(bytes);
            if bytes.is_empty() {
                return None;
            }
            return Some(u64::from_le_bytes(w));
        }
    };
    let mut words = bytes.chunks_exact(8);
    if !words.by_ref().all(|w| w == first) {
        return None;
    }
    let tail = words.remainder();
    if tail != &first[..tail.len()] {
        return None;
    }
    Some(u64::from_le_bytes(first))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn fill_then_check_gives_the_version(len in 1usize..200, version in 1u64..u64::MAX) {
            let mut area = vec![0u8; len];
            fill(&mut area, version);
            let expected = if len >= 8 { version } else {
                let mut w = [0u8; 8];
                w[..len].copy_from_slice(&version.to_le_bytes()[..len]);
                u64::from_le_bytes(w)
            };
            prop_assert_eq!(check(&area), Some(expected));
        }

        #[test]
        fn a_changed_word_is_torn(len in 16usize..200, version in 1u64..1000, at in 0usize..200) {
            let mut area = vec![0u8; len];
            fill(&mut area, version);
            let at = at % len;
            area[at] ^= 0x5a;
            prop_assert_eq!(check(&area), None);
        }
    }

    #[test]
    fn empty_is_no_version() {
        assert_eq!(check(&[]), None);
    }
}
