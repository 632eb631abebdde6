//! The wire format between bridges: length-prefixed frames carrying one bincode-2 [`Message`].
//!
//! ```text
//! offset 0  magic    4 bytes  "MCAB"
//! offset 4  version  u16 LE   PROTOCOL_VERSION; a peer with another version is refused
//! offset 6  length   u32 LE   payload bytes, at most MAX_PAYLOAD
//! offset 10 payload  bincode 2, standard config with fixed-width integers
//! ```
//!
//! The header is checked before the payload is read, so a peer of another version, a stray
//! client or an oversized frame is rejected before anything is allocated for it.

use std::borrow::Cow;

use serde::{Deserialize, Serialize};

/// First bytes of every frame.
pub const MAGIC: [u8; 4] = *b"MCAB";
/// Bumped on every incompatible change of [`Message`].
pub const PROTOCOL_VERSION: u16 = 1;
/// Bytes before the payload.
pub const HEADER_LEN: usize = 10;
/// Largest payload accepted: 16 MiB, two million f64 elements; far above any edge of the system.
pub const MAX_PAYLOAD: usize = 16 << 20;

/// What bridges say to each other. The dialling bridge sends `Hello`, the listener answers
/// `Welcome` or `Refuse`, then only `Sample` and `Heartbeat` flow, from dialler to listener.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Message<'a> {
    /// First frame of a link: who dials, for which system, and a digest of the edges it will send.
    Hello {
        host: String,
        system: String,
        layout: u64,
    },
    /// The listener accepts the link.
    Welcome { host: String },
    /// The listener refuses the link; the reason is logged on both sides.
    Refuse { reason: String },
    /// The newest value of one edge. `edge` indexes the pair's edge list both bridges derive from
    /// the config; `age_ns` is how old the sample was on the sender's clock when sent.
    Sample {
        edge: u32,
        seq: u64,
        age_ns: u64,
        flags: u64,
        values: Cow<'a, [f64]>,
    },
    /// Sent when nothing else was for a while, so a silent link is told from a dead one.
    Heartbeat,
}

impl Message<'_> {
    /// A short name for logs.
    pub fn kind(&self) -> &'static str {
        match self {
            Message::Hello { .. } => "hello",
            Message::Welcome { .. } => "welcome",
            Message::Refuse { .. } => "refuse",
            Message::Sample { .. } => "sample",
            Message::Heartbeat => "heartbeat",
        }
    }
}

/// Why bytes are not a valid frame.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// The first four bytes are not [`MAGIC`]: not a bridge on the other end.
    #[error("bad magic {0:02x?}: the peer is not an mca bridge")]
    Magic([u8; 4]),
    /// The peer speaks another protocol version.
    #[error("peer speaks bridge protocol version {theirs}, this bridge speaks version {ours}")]
    Version { theirs: u16, ours: u16 },
    /// The announced payload exceeds [`MAX_PAYLOAD`].
    #[error("frame of {0} bytes exceeds the maximum of {MAX_PAYLOAD}")]
    TooLarge(usize),
    /// The payload does not decode as a [`Message`].
    #[error("malformed payload: {0}")]
    Malformed(String),
    /// The payload decodes but leaves bytes over.
    #[error("payload has {0} trailing byte(s)")]
    Trailing(usize),
}

fn config() -> impl bincode::config::Config {
    bincode::config::standard()
        .with_fixed_int_encoding()
        .with_little_endian()
        .with_limit::<MAX_PAYLOAD>()
}

/// Appends one frame holding `msg` to `out` (cleared first, so a sender reuses one buffer).
pub fn encode(msg: &Message<'_>, out: &mut Vec<u8>) -> Result<(), FrameError> {
    out.clear();
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&PROTOCOL_VERSION.to_le_bytes());
    out.extend_from_slice(&[0; 4]);
    bincode::serde::encode_into_std_write(msg, out, config())
        .map_err(|e| FrameError::Malformed(e.to_string()))?;
    let len = out.len() - HEADER_LEN;
    if len > MAX_PAYLOAD {
        return Err(FrameError::TooLarge(len));
    }
    out[6..HEADER_LEN].copy_from_slice(&(len as u32).to_le_bytes());
    Ok(())
}

/// Checks a frame header and returns the payload length it announces.
pub fn decode_header(h: &[u8; HEADER_LEN]) -> Result<usize, FrameError> {
    let magic = [h[0], h[1], h[2], h[3]];
    if magic != MAGIC {
        return Err(FrameError::Magic(magic));
    }
    let version = u16::from_le_bytes([h[4], h[5]]);
    if version != PROTOCOL_VERSION {
        return Err(FrameError::Version {
            theirs: version,
            ours: PROTOCOL_VERSION,
        });
    }
    let len = u32::from_le_bytes([h[6], h[7], h[8], h[9]]) as usize;
    if len > MAX_PAYLOAD {
        return Err(FrameError::TooLarge(len));
    }
    Ok(len)
}

/// Decodes a payload whose length the header gave.
pub fn decode_payload(p: &[u8]) -> Result<Message<'static>, FrameError> {
    let (msg, used): (Message<'static>, usize) = bincode::serde::decode_from_slice(p, config())
        .map_err(|e| FrameError::Malformed(e.to_string()))?;
    if used != p.len() {
        return Err(FrameError::Trailing(p.len() - used));
    }
    Ok(msg)
}

/// Decodes the first frame of `buf`: `Ok(None)` while it is incomplete, else the message and the
/// bytes it took. The header is judged as soon as its ten bytes are there.
pub fn decode(buf: &[u8]) -> Result<Option<(Message<'static>, usize)>, FrameError> {
    let Some(h) = buf.first_chunk::<HEADER_LEN>() else {
        // A wrong magic is reported as early as possible, so a stray client is dropped at once.
        let n = buf.len().min(4);
        if buf[..n] != MAGIC[..n] {
            let mut m = [0; 4];
            m[..n].copy_from_slice(&buf[..n]);
            return Err(FrameError::Magic(m));
        }
        return Ok(None);
    };
    let len = decode_header(h)?;
    let Some(payload) = buf.get(HEADER_LEN..HEADER_LEN + len) else {
        return Ok(None);
    };
    Ok(Some((decode_payload(payload)?, HEADER_LEN + len)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn sample(values: Vec<f64>) -> Message<'static> {
        Message::Sample {
            edge: 3,
            seq: 7,
            age_ns: 1200,
            flags: 0,
            values: Cow::Owned(values),
        }
    }

    #[test]
    fn header_layout_is_fixed() {
        let mut out = Vec::new();
        encode(&Message::Heartbeat, &mut out).unwrap();
        assert_eq!(&out[..4], b"MCAB");
        assert_eq!(u16::from_le_bytes([out[4], out[5]]), PROTOCOL_VERSION);
        // Fixed-width encoding: the variant index is a u32.
        assert_eq!(u32::from_le_bytes([out[6], out[7], out[8], out[9]]), 4);
        assert_eq!(out.len(), HEADER_LEN + 4);
    }

    #[test]
    fn other_version_is_refused_by_name() {
        let mut out = Vec::new();
        encode(&Message::Heartbeat, &mut out).unwrap();
        out[4..6].copy_from_slice(&9u16.to_le_bytes());
        let e = decode(&out).unwrap_err();
        assert_eq!(
            e,
            FrameError::Version {
                theirs: 9,
                ours: PROTOCOL_VERSION
            }
        );
        assert!(e.to_string().contains("version 9"));
    }

    #[test]
    fn oversized_frame_is_refused_before_its_payload() {
        let mut h = Vec::from(MAGIC);
        h.extend_from_slice(&PROTOCOL_VERSION.to_le_bytes());
        h.extend_from_slice(&(MAX_PAYLOAD as u32 + 1).to_le_bytes());
        assert_eq!(
            decode(&h).unwrap_err(),
            FrameError::TooLarge(MAX_PAYLOAD + 1)
        );
    }

    #[test]
    fn garbage_is_refused_from_its_first_byte() {
        assert!(matches!(decode(b"G"), Err(FrameError::Magic(_))));
        assert!(matches!(
            decode(b"GET / HTTP/1.1\r\n"),
            Err(FrameError::Magic(_))
        ));
        assert_eq!(decode(b"MC"), Ok(None));
    }

    #[test]
    fn a_sample_length_beyond_the_payload_is_malformed() {
        let mut out = Vec::new();
        encode(&sample(vec![1.0, 2.0]), &mut out).unwrap();
        // The element count sits after the variant index and four fixed-width fields.
        let at = HEADER_LEN + 4 + 4 + 8 + 8 + 8;
        out[at..at + 8].copy_from_slice(&u64::MAX.to_le_bytes());
        assert!(matches!(decode(&out), Err(FrameError::Malformed(_))));
    }

    fn any_message() -> impl Strategy<Value = Message<'static>> {
        prop_oneof![
            (".{0,20}", ".{0,20}", any::<u64>()).prop_map(|(host, system, layout)| {
                Message::Hello {
                    host,
                    system,
                    layout,
                }
            }),
            ".{0,20}".prop_map(|host| Message::Welcome { host }),
            ".{0,40}".prop_map(|reason| Message::Refuse { reason }),
            (
                any::<u32>(),
                any::<u64>(),
                any::<u64>(),
                any::<u64>(),
                proptest::collection::vec(any::<f64>(), 0..64)
            )
                .prop_map(|(edge, seq, age_ns, flags, v)| Message::Sample {
                    edge,
                    seq,
                    age_ns,
                    flags,
                    values: Cow::Owned(v)
                }),
            Just(Message::Heartbeat),
        ]
    }

    /// Equality that treats NaN payloads bit for bit (NaN != NaN under PartialEq).
    fn same(a: &Message<'_>, b: &Message<'_>) -> bool {
        match (a, b) {
            (
                Message::Sample {
                    values: va,
                    edge: ea,
                    seq: sa,
                    age_ns: aa,
                    flags: fa,
                },
                Message::Sample {
                    values: vb,
                    edge: eb,
                    seq: sb,
                    age_ns: ab,
                    flags: fb,
                },
            ) => {
                (ea, sa, aa, fa) == (eb, sb, ab, fb)
                    && va.len() == vb.len()
                    && va
                        .iter()
                        .zip(vb.iter())
                        .all(|(x, y)| x.to_bits() == y.to_bits())
            }
            _ => a == b,
        }
    }

    proptest! {
        #[test]
        fn round_trips(msgs in proptest::collection::vec(any_message(), 1..5)) {
            let mut stream = Vec::new();
            let mut one = Vec::new();
            for m in &msgs {
                encode(m, &mut one).unwrap();
                stream.extend_from_slice(&one);
            }
            let mut at = 0;
            for m in &msgs {
                let (got, used) = decode(&stream[at..]).unwrap().unwrap();
                prop_assert!(same(&got, m), "{got:?} != {m:?}");
                at += used;
            }
            prop_assert_eq!(at, stream.len());
        }

        #[test]
        fn every_prefix_of_a_frame_is_incomplete(m in any_message()) {
            let mut one = Vec::new();
            encode(&m, &mut one).unwrap();
            for cut in 0..one.len() {
                prop_assert_eq!(decode(&one[..cut]), Ok(None));
            }
        }

        #[test]
        fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..256)) {
            let _ = decode(&bytes);
        }

        #[test]
        fn valid_header_with_arbitrary_payload_never_panics(payload in proptest::collection::vec(any::<u8>(), 0..256)) {
            let mut f = Vec::from(MAGIC);
            f.extend_from_slice(&PROTOCOL_VERSION.to_le_bytes());
            f.extend_from_slice(&(payload.len() as u32).to_le_bytes());
            f.extend_from_slice(&payload);
            match decode(&f) {
                Ok(Some((_, used))) => prop_assert_eq!(used, f.len()),
                Ok(None) => prop_assert!(false, "a complete frame was reported incomplete"),
                Err(e) => prop_assert!(matches!(e, FrameError::Malformed(_) | FrameError::Trailing(_))),
            }
        }

        #[test]
        fn corrupted_frames_never_panic(m in any_message(), at in any::<usize>(), byte in any::<u8>()) {
            let mut one = Vec::new();
            encode(&m, &mut one).unwrap();
            let i = at % one.len();
            one[i] = byte;
            let _ = decode(&one);
        }
    }
}
