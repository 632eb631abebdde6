//! The wire format between bridges: length-prefixed frames carrying one bincode-2 [`Message`].
//!
//! ```text
//! offset 0  magic    4 bytes  "MCAB"
//! offset 4  version  u16 LE   PROTOCOL_VERSION; a peer with another version is refused
//! offset 6  length   u32 LE   payload bytes, at most MAX_PAYLOAD
//! offset 10 payload  bincode 2, standard config with fixed-width integers, little endian
//! ```
//!
//! The header is checked before the payload is read, so a peer of another version, a stray
//! client or an oversized frame is rejected before anything is allocated for it.
//!
//! Samples and blackboard versions are the hot path. Their payload is a byte string (an edge's
//! f64 elements as little-endian bytes), which bincode lays out as a `u64` length and the bytes,
//! so [`encode_sample`]/[`encode_board`] write the fixed fields by hand into a small header and
//! the bytes go out as they are (one copy by the kernel), and [`decode_payload`] hands them back
//! borrowed from the receive buffer. The bytes are exactly what bincode's serde encoding of the
//! same [`Message`] gives; a property test holds the two together.

use std::borrow::Cow;

use serde::{Deserialize, Serialize};

// The f64 payload goes on the wire as the host's own bytes, which are the little-endian ones the
// format names; a big-endian port would need a byte swap in `f64_bytes`/`copy_f64`.
#[cfg(target_endian = "big")]
compile_error!("mca-bridge sends f64 payloads as native bytes and needs a little-endian target");

/// First bytes of every frame.
pub const MAGIC: [u8; 4] = *b"MCAB";
/// Bumped on every incompatible change of [`Message`]. 2: payloads as byte strings, blackboard
/// versions and part listings. 3: admin calls between hosts.
pub const PROTOCOL_VERSION: u16 = 3;
/// Bytes before the payload.
pub const HEADER_LEN: usize = 10;
/// Largest payload accepted: 16 MiB, two million f64 elements; far above any edge of the system.
/// A blackboard larger than this is not bridged (the plan says so).
pub const MAX_PAYLOAD: usize = 16 << 20;
/// Frame header plus the fixed fields of a `Sample` (variant, edge, seq, age, flags, length).
pub const SAMPLE_HEAD: usize = HEADER_LEN + 4 + 4 + 8 + 8 + 8 + 8;
/// Frame header plus the fixed fields of a `Board` (variant, board, version, age, length).
pub const BOARD_HEAD: usize = HEADER_LEN + 4 + 4 + 8 + 8 + 8;

const SAMPLE_VARIANT: u32 = 3;
const BOARD_VARIANT: u32 = 5;

/// What bridges say to each other. The dialling bridge sends `Hello`, the listener answers
/// `Welcome` or `Refuse`, then `Sample`, `Board` and `Heartbeat` flow from dialler to listener;
/// `Parts`, `AdminCall` and `AdminReply` go either way. The variant order is part of the
/// protocol.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Message<'a> {
    /// First frame of a link: who dials, for which system, and a digest of what it will send.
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
    /// the config; `age_ns` is how old the sample was on the sender's clock when sent; `bytes`
    /// are the f64 elements, little endian.
    Sample {
        edge: u32,
        seq: u64,
        age_ns: u64,
        flags: u64,
        bytes: Cow<'a, [u8]>,
    },
    /// Sent when nothing else was for a while, so a silent link is told from a dead one.
    Heartbeat,
    /// The newest version of one blackboard, whole. `board` indexes the pair's blackboard list;
    /// `version` is the writer's version number on the sending host.
    Board {
        board: u32,
        version: u64,
        age_ns: u64,
        bytes: Cow<'a, [u8]>,
    },
    /// The sending host's parts as `mca admin ls --json` would list them there (a JSON array),
    /// so the admin tool on the receiving host can list them too.
    Parts { json: String },
    /// An admin request (an `AdminRequest` as JSON) from an admin client on the sending host for
    /// `part` on the receiving host; `id` pairs it with its [`Message::AdminReply`].
    AdminCall {
        id: u64,
        part: String,
        request: String,
    },
    /// The receiving host's answer (an `AdminResponse` as JSON) to its `AdminCall` `id`.
    AdminReply { id: u64, reply: String },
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
            Message::Board { .. } => "board",
            Message::Parts { .. } => "parts",
            Message::AdminCall { .. } => "admin call",
            Message::AdminReply { .. } => "admin reply",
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

fn put_header(out: &mut [u8], payload_len: usize) {
    out[..4].copy_from_slice(&MAGIC);
    out[4..6].copy_from_slice(&PROTOCOL_VERSION.to_le_bytes());
    out[6..HEADER_LEN].copy_from_slice(&(payload_len as u32).to_le_bytes());
}

/// Appends one frame holding `msg` to `out` (cleared first, so a sender reuses one buffer).
/// Samples and boards take the hand-written path, so their bytes are copied in one go.
pub fn encode(msg: &Message<'_>, out: &mut Vec<u8>) -> Result<(), FrameError> {
    out.clear();
    match msg {
        Message::Sample {
            edge,
            seq,
            age_ns,
            flags,
            bytes,
        } => {
            let mut head = [0; SAMPLE_HEAD];
            let head = encode_sample(&mut head, *edge, *seq, *age_ns, *flags, bytes)?;
            out.extend_from_slice(head);
            out.extend_from_slice(bytes);
            return Ok(());
        }
        Message::Board {
            board,
            version,
            age_ns,
            bytes,
        } => {
            let mut head = [0; BOARD_HEAD];
            let head = encode_board(&mut head, *board, *version, *age_ns, bytes)?;
            out.extend_from_slice(head);
            out.extend_from_slice(bytes);
            return Ok(());
        }
        _ => {}
    }
    out.extend_from_slice(&[0; HEADER_LEN]);
    bincode::serde::encode_into_std_write(msg, out, config())
        .map_err(|e| FrameError::Malformed(e.to_string()))?;
    let len = out.len() - HEADER_LEN;
    if len > MAX_PAYLOAD {
        return Err(FrameError::TooLarge(len));
    }
    put_header(out, len);
    Ok(())
}

/// Writes the frame header and fixed fields of a `Sample` whose payload is `bytes` into `head`;
/// the frame is `head` followed by `bytes`.
pub fn encode_sample<'h>(
    head: &'h mut [u8; SAMPLE_HEAD],
    edge: u32,
    seq: u64,
    age_ns: u64,
    flags: u64,
    bytes: &[u8],
) -> Result<&'h [u8], FrameError> {
    encode_fixed(head, SAMPLE_VARIANT, edge, &[seq, age_ns, flags], bytes)?;
    Ok(head)
}

/// As [`encode_sample`] for a `Board`.
pub fn encode_board<'h>(
    head: &'h mut [u8; BOARD_HEAD],
    board: u32,
    version: u64,
    age_ns: u64,
    bytes: &[u8],
) -> Result<&'h [u8], FrameError> {
    encode_fixed(head, BOARD_VARIANT, board, &[version, age_ns], bytes)?;
    Ok(head)
}

/// The bincode layout both byte-carrying variants share: frame header, variant, index, the u64
/// fields in declaration order, then the length of `bytes` (which follow the head on the wire).
fn encode_fixed(
    head: &mut [u8],
    variant: u32,
    index: u32,
    fields: &[u64],
    bytes: &[u8],
) -> Result<(), FrameError> {
    let len = head.len() - HEADER_LEN + bytes.len();
    if len > MAX_PAYLOAD {
        return Err(FrameError::TooLarge(len));
    }
    put_header(head, len);
    let mut at = HEADER_LEN;
    let mut put = |b: &[u8]| {
        head[at..at + b.len()].copy_from_slice(b);
        at += b.len();
    };
    put(&variant.to_le_bytes());
    put(&index.to_le_bytes());
    for f in fields {
        put(&f.to_le_bytes());
    }
    put(&(bytes.len() as u64).to_le_bytes());
    Ok(())
}

/// The f64 elements of an edge as the bytes a `Sample` carries.
pub fn f64_bytes(values: &[f64]) -> &[u8] {
    bytemuck::cast_slice(values)
}

/// Copies a `Sample`'s bytes into `out` as f64 elements; false when the length is not a whole
/// number of elements of `out`'s length.
pub fn copy_f64(bytes: &[u8], out: &mut [f64]) -> bool {
    if bytes.len() != out.len() * 8 {
        return false;
    }
    bytemuck::cast_slice_mut::<f64, u8>(out).copy_from_slice(bytes);
    true
}

/// The fixed fields of a `Sample` frame, read before its bytes (see
/// [`crate::link::FrameReader::next_or_head`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SampleHead {
    pub edge: u32,
    pub seq: u64,
    pub age_ns: u64,
    pub flags: u64,
    /// The sample's bytes, which follow the head.
    pub len: usize,
}

/// The fixed fields when `head` (a checked frame header and what follows it) starts a `Sample`
/// frame, `None` for another kind. The byte count must be what the frame header announces,
/// exactly as [`decode_payload`] would insist.
pub fn decode_sample_head(head: &[u8; SAMPLE_HEAD]) -> Result<Option<SampleHead>, FrameError> {
    let Some(h) = head.first_chunk::<HEADER_LEN>() else {
        return Ok(None);
    };
    let payload = decode_header(h)?;
    let mut f = Fields(&head[HEADER_LEN..]);
    if f.u32()? != SAMPLE_VARIANT {
        return Ok(None);
    }
    let (edge, seq, age_ns, flags, n) = (f.u32()?, f.u64()?, f.u64()?, f.u64()?, f.u64()?);
    let fixed = SAMPLE_HEAD - HEADER_LEN;
    let len = usize::try_from(n).unwrap_or(usize::MAX);
    match payload.checked_sub(fixed) {
        Some(left) if left == len => Ok(Some(SampleHead {
            edge,
            seq,
            age_ns,
            flags,
            len,
        })),
        Some(left) if left > len => Err(FrameError::Trailing(left - len)),
        left => Err(FrameError::Malformed(format!(
            "byte string of {n} byte(s) in {} remaining",
            left.unwrap_or(0)
        ))),
    }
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

/// Reads little-endian fixed-width fields off the front of a payload.
struct Fields<'a>(&'a [u8]);

impl<'a> Fields<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], FrameError> {
        if self.0.len() < n {
            return Err(FrameError::Malformed(format!(
                "payload ends {} byte(s) short of a field",
                n - self.0.len()
            )));
        }
        let (a, b) = self.0.split_at(n);
        self.0 = b;
        Ok(a)
    }
    fn u32(&mut self) -> Result<u32, FrameError> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    fn u64(&mut self) -> Result<u64, FrameError> {
        let b = self.take(8)?;
        let mut a = [0; 8];
        a.copy_from_slice(b);
        Ok(u64::from_le_bytes(a))
    }
    /// A bincode byte string: u64 length, then the bytes, which must end the payload.
    fn bytes_to_end(&mut self) -> Result<&'a [u8], FrameError> {
        let n = self.u64()?;
        let left = self.0.len();
        match usize::try_from(n) {
            Ok(n) if n <= left => {
                let b = self.take(n)?;
                if self.0.is_empty() {
                    Ok(b)
                } else {
                    Err(FrameError::Trailing(self.0.len()))
                }
            }
            _ => Err(FrameError::Malformed(format!(
                "byte string of {n} byte(s) in {left} remaining"
            ))),
        }
    }
}

/// Decodes a payload whose length the header gave. Sample and board bytes stay borrowed.
pub fn decode_payload(p: &[u8]) -> Result<Message<'_>, FrameError> {
    let mut f = Fields(p);
    match f.u32() {
        Ok(SAMPLE_VARIANT) => {
            let (edge, seq, age_ns, flags) = (f.u32()?, f.u64()?, f.u64()?, f.u64()?);
            let bytes = Cow::Borrowed(f.bytes_to_end()?);
            return Ok(Message::Sample {
                edge,
                seq,
                age_ns,
                flags,
                bytes,
            });
        }
        Ok(BOARD_VARIANT) => {
            let (board, version, age_ns) = (f.u32()?, f.u64()?, f.u64()?);
            let bytes = Cow::Borrowed(f.bytes_to_end()?);
            return Ok(Message::Board {
                board,
                version,
                age_ns,
                bytes,
            });
        }
        _ => {}
    }
    let (msg, used): (Message<'static>, usize) = bincode::serde::decode_from_slice(p, config())
        .map_err(|e| FrameError::Malformed(e.to_string()))?;
    if used != p.len() {
        return Err(FrameError::Trailing(p.len() - used));
    }
    Ok(msg)
}

/// Decodes the first frame of `buf`: `Ok(None)` while it is incomplete, else the message and the
/// bytes it took. The header is judged as soon as its ten bytes are there.
pub fn decode(buf: &[u8]) -> Result<Option<(Message<'_>, usize)>, FrameError> {
    match frame_len(buf)? {
        Some(n) => Ok(Some((decode_payload(&buf[HEADER_LEN..n])?, n))),
        None => Ok(None),
    }
}

/// The length of the first frame of `buf` once all of it is there (`Ok(None)` before), after
/// checking its header. A wrong magic is reported from the first byte, so a stray client is
/// dropped at once.
pub fn frame_len(buf: &[u8]) -> Result<Option<usize>, FrameError> {
    let Some(h) = buf.first_chunk::<HEADER_LEN>() else {
        let n = buf.len().min(4);
        if buf[..n] != MAGIC[..n] {
            let mut m = [0; 4];
            m[..n].copy_from_slice(&buf[..n]);
            return Err(FrameError::Magic(m));
        }
        return Ok(None);
    };
    let n = HEADER_LEN + decode_header(h)?;
    Ok((buf.len() >= n).then_some(n))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn sample(values: &[f64]) -> Message<'static> {
        Message::Sample {
            edge: 3,
            seq: 7,
            age_ns: 1200,
            flags: 0,
            bytes: Cow::Owned(f64_bytes(values).to_vec()),
        }
    }

    /// The frame bincode's serde encoding gives, which the hand-written paths must equal.
    fn reference(msg: &Message<'_>) -> Vec<u8> {
        let payload = bincode::serde::encode_to_vec(msg, config()).unwrap();
        let mut out = vec![0; HEADER_LEN];
        put_header(&mut out, payload.len());
        out.extend_from_slice(&payload);
        out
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
    fn sample_bytes_are_the_elements_little_endian_after_the_fixed_fields() {
        let mut out = Vec::new();
        encode(&sample(&[1.5, -2.0]), &mut out).unwrap();
        assert_eq!(out.len(), SAMPLE_HEAD + 16);
        assert_eq!(&out[SAMPLE_HEAD - 8..SAMPLE_HEAD], &16u64.to_le_bytes());
        assert_eq!(&out[SAMPLE_HEAD..SAMPLE_HEAD + 8], &1.5f64.to_le_bytes());
        let Some((Message::Sample { bytes, .. }, _)) = decode(&out).unwrap() else {
            panic!("not a sample");
        };
        // Borrowed from the buffer: nothing is copied on decode.
        assert!(matches!(bytes, Cow::Borrowed(_)));
        let mut back = [0.0; 2];
        assert!(copy_f64(&bytes, &mut back));
        assert_eq!(back, [1.5, -2.0]);
        assert!(!copy_f64(&bytes, &mut [0.0; 3]));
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
        let big = vec![0u8; MAX_PAYLOAD];
        assert!(matches!(
            encode_board(&mut [0; BOARD_HEAD], 0, 1, 0, &big),
            Err(FrameError::TooLarge(_))
        ));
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
        encode(&sample(&[1.0, 2.0]), &mut out).unwrap();
        out[SAMPLE_HEAD - 8..SAMPLE_HEAD].copy_from_slice(&u64::MAX.to_le_bytes());
        assert!(matches!(decode(&out), Err(FrameError::Malformed(_))));
        // A byte string shorter than the rest of the payload leaves trailing bytes.
        out[SAMPLE_HEAD - 8..SAMPLE_HEAD].copy_from_slice(&8u64.to_le_bytes());
        assert_eq!(decode(&out), Err(FrameError::Trailing(8)));
    }

    fn any_message() -> impl Strategy<Value = Message<'static>> {
        let bytes = || proptest::collection::vec(any::<u8>(), 0..200).prop_map(Cow::Owned);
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
                bytes()
            )
                .prop_map(|(edge, seq, age_ns, flags, bytes)| Message::Sample {
                    edge,
                    seq,
                    age_ns,
                    flags,
                    bytes
                }),
            Just(Message::Heartbeat),
            (any::<u32>(), any::<u64>(), any::<u64>(), bytes()).prop_map(
                |(board, version, age_ns, bytes)| Message::Board {
                    board,
                    version,
                    age_ns,
                    bytes
                }
            ),
            ".{0,60}".prop_map(|json| Message::Parts { json }),
            (any::<u64>(), ".{0,20}", ".{0,60}")
                .prop_map(|(id, part, request)| { Message::AdminCall { id, part, request } }),
            (any::<u64>(), ".{0,60}").prop_map(|(id, reply)| Message::AdminReply { id, reply }),
        ]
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
                prop_assert_eq!(&got, m);
                at += used;
            }
            prop_assert_eq!(at, stream.len());
        }

        #[test]
        fn hand_written_paths_are_bincode(m in any_message()) {
            let mut one = Vec::new();
            encode(&m, &mut one).unwrap();
            prop_assert_eq!(&one, &reference(&m));
            // And bincode's own decoder reads what the fast decoder reads.
            let (theirs, _): (Message<'static>, usize) =
                bincode::serde::decode_from_slice(&one[HEADER_LEN..], config()).unwrap();
            prop_assert_eq!(theirs, m);
        }

        #[test]
        fn sample_heads_agree_with_whole_decoding(m in any_message()) {
            let mut one = Vec::new();
            encode(&m, &mut one).unwrap();
            let Some(first) = one.first_chunk::<SAMPLE_HEAD>() else {
                return Ok(());
            };
            let head = decode_sample_head(first).unwrap();
            match &m {
                Message::Sample { edge, seq, age_ns, flags, bytes } => prop_assert_eq!(
                    head,
                    Some(SampleHead { edge: *edge, seq: *seq, age_ns: *age_ns, flags: *flags, len: bytes.len() })
                ),
                _ => prop_assert_eq!(head, None),
            }
        }

        #[test]
        fn sample_heads_of_any_bytes_are_checked_not_trusted(
            b in proptest::collection::vec(any::<u8>(), SAMPLE_HEAD),
            len in 0usize..100_000,
        ) {
            // A valid header over arbitrary fields: the byte count must match what it announces.
            let mut h = [0u8; SAMPLE_HEAD];
            h.copy_from_slice(&b);
            put_header(&mut h, len);
            h[HEADER_LEN..HEADER_LEN + 4].copy_from_slice(&SAMPLE_VARIANT.to_le_bytes());
            if let Ok(Some(head)) = decode_sample_head(&h) {
                prop_assert_eq!(head.len + SAMPLE_HEAD - HEADER_LEN, len);
            }
            // And random bytes never panic.
            let _ = decode_sample_head(&{ let mut r = [0u8; SAMPLE_HEAD]; r.copy_from_slice(&b); r });
        }

        #[test]
        fn f64_payloads_round_trip_bit_for_bit(v in proptest::collection::vec(any::<f64>(), 0..64)) {
            let mut back = vec![0.0; v.len()];
            prop_assert!(copy_f64(f64_bytes(&v), &mut back));
            prop_assert!(v.iter().zip(&back).all(|(a, b)| a.to_bits() == b.to_bits()));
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
