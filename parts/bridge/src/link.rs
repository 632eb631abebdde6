//! A byte stream between two bridges (plain TCP or TLS), the frame reader on top of it, and the
//! writers that put one frame on the wire with one call.

use std::io::{self, IoSlice, Read, Write};
use std::net::TcpStream;

use crate::frame::{self, BOARD_HEAD, FrameError, HEADER_LEN, Message, SAMPLE_HEAD, SampleHead};
use crate::tls::{ClientStream, ServerStream};

/// Plain `TcpStream` or a rustls stream over one; timeouts and blocking are set on the socket
/// beneath, which [`Conn::socket`] gives.
pub trait Conn: Read + Write + Send {
    fn socket(&self) -> &TcpStream;
}

impl Conn for TcpStream {
    fn socket(&self) -> &TcpStream {
        self
    }
}

impl Conn for ServerStream {
    fn socket(&self) -> &TcpStream {
        &self.sock
    }
}

impl Conn for ClientStream {
    fn socket(&self) -> &TcpStream {
        &self.sock
    }
}

/// Why no frame came.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The socket's read timeout passed (or a non-blocking socket had nothing); bytes of a
    /// partial frame are kept for the next call.
    #[error("read timed out")]
    Timeout,
    /// The peer closed the connection.
    #[error("peer closed the connection")]
    Closed,
    /// The bytes are not a valid frame; the connection must be closed.
    #[error(transparent)]
    Frame(#[from] FrameError),
    /// The socket or TLS layer failed (a TLS alert for a refused certificate ends up here).
    #[error("{0}")]
    Io(#[from] io::Error),
}

/// Reads whole frames from a stream, keeping partial ones across timeouts. The buffer is
/// allocated once (and grown for a larger frame), never cleared or zeroed per frame, and every
/// read asks for as much as fits, so a small frame usually takes one `read` call.
pub struct FrameReader {
    buf: Vec<u8>,
    /// Unconsumed bytes are `buf[start..end]`.
    start: usize,
    end: usize,
}

/// The buffer's first size: a 64 KiB sample and its header fit.
const INITIAL: usize = 64 * 1024 + 256;

/// Samples of at least this many bytes are read by [`FrameReader::next_or_head`] callers
/// straight into their destination (a loaned iceoryx2 sample); smaller ones cost less copied
/// from the buffer than a second read call.
pub const DIRECT_MIN: usize = 4096;

/// What [`FrameReader::next_or_head`] reads at the start of a frame: many small frames at once,
/// but little of a large sample, whose rest goes straight to its destination.
const START_READ: usize = DIRECT_MIN + SAMPLE_HEAD;

/// What [`FrameReader::next_or_head`] found.
pub enum Next<'a> {
    /// A whole frame.
    Frame(Message<'a>),
    /// The fixed fields of a sample of at least [`DIRECT_MIN`] bytes that has not all arrived,
    /// and its first bytes (`have`, taken off the buffer). The remaining `head.len - have.len()`
    /// bytes are the next on the stream: the caller reads them itself, into place.
    Head { head: SampleHead, have: &'a [u8] },
}

/// How far [`FrameReader::fill`] got.
enum Filled {
    /// A whole frame of this many bytes is buffered at `start`.
    Whole(usize),
    /// A large sample frame's head is buffered at `start`, its bytes not all.
    Head(SampleHead),
}

impl Default for FrameReader {
    fn default() -> Self {
        FrameReader::new()
    }
}

impl FrameReader {
    pub fn new() -> FrameReader {
        FrameReader {
            buf: Vec::new(),
            start: 0,
            end: 0,
        }
    }

    /// The next frame; sample and board bytes borrow from the reader's buffer. Every error but
    /// [`ReadError::Timeout`] means the connection is done.
    pub fn next(&mut self, r: &mut dyn Read) -> Result<Message<'_>, ReadError> {
        match self.fill(r, false)? {
            Filled::Whole(n) => self.take(n),
            // Not asked for, so never given; an error rather than a panic all the same.
            Filled::Head(_) => Err(ReadError::Frame(FrameError::Malformed(
                "sample head without a request for one".into(),
            ))),
        }
    }

    /// As [`FrameReader::next`], except that a sample of at least [`DIRECT_MIN`] bytes whose
    /// bytes have not all arrived comes back as its head (see [`Next::Head`]), so the caller
    /// can read the rest where it belongs instead of into this buffer and then copy it.
    pub fn next_or_head(&mut self, r: &mut dyn Read) -> Result<Next<'_>, ReadError> {
        match self.fill(r, true)? {
            Filled::Whole(n) => Ok(Next::Frame(self.take(n)?)),
            Filled::Head(head) => {
                // The frame is incomplete, so everything buffered belongs to it.
                let at = self.start + SAMPLE_HEAD;
                let end = self.end;
                self.start = end;
                Ok(Next::Head {
                    head,
                    have: &self.buf[at..end],
                })
            }
        }
    }

    fn take(&mut self, n: usize) -> Result<Message<'_>, ReadError> {
        let at = self.start;
        self.start += n;
        Ok(frame::decode_payload(&self.buf[at + HEADER_LEN..at + n])?)
    }

    /// Reads until a whole frame is buffered at `start`, or, with `heads`, the head of a large
    /// sample frame.
    fn fill(&mut self, r: &mut dyn Read, heads: bool) -> Result<Filled, ReadError> {
        loop {
            if self.start == self.end {
                (self.start, self.end) = (0, 0);
            }
            let have = &self.buf[self.start..self.end];
            if let Some(n) = frame::frame_len(have)? {
                return Ok(Filled::Whole(n));
            }
            if heads
                && let Some(h) = have.first_chunk::<SAMPLE_HEAD>()
                && let Some(head) = frame::decode_sample_head(h)?
                && head.len >= DIRECT_MIN
            {
                return Ok(Filled::Head(head));
            }
            // Before a frame's head is in, read only a little when heads are wanted: the rest
            // of a large sample should not land here.
            let short = heads && have.len() < SAMPLE_HEAD;
            let have_len = have.len();
            // Complete or not, the header was valid if we got here: make room for all of it.
            let need = match have.first_chunk::<HEADER_LEN>() {
                Some(h) => HEADER_LEN + frame::decode_header(h)?,
                None => HEADER_LEN,
            };
            if self.start + need > self.buf.len() {
                self.buf.copy_within(self.start..self.end, 0);
                (self.start, self.end) = (0, self.end - self.start);
                if need > self.buf.len() {
                    self.buf.resize(need.max(INITIAL), 0);
                }
            }
            let limit = if short {
                (self.end + START_READ - have_len).min(self.buf.len())
            } else {
                self.buf.len()
            };
            match r.read(&mut self.buf[self.end..limit]) {
                Ok(0) => return Err(ReadError::Closed),
                Ok(n) => self.end += n,
                Err(e) => match e.kind() {
                    io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut => {
                        return Err(ReadError::Timeout);
                    }
                    io::ErrorKind::Interrupted => {}
                    _ => return Err(ReadError::Io(e)),
                },
            }
        }
    }
}

/// Encodes and writes one frame through a reused buffer (handshake and control messages).
pub fn send(w: &mut dyn Write, msg: &Message<'_>, buf: &mut Vec<u8>) -> io::Result<()> {
    frame::encode(msg, buf).map_err(|e| io::Error::new(io::ErrorKind::InvalidInput, e))?;
    w.write_all(buf)?;
    w.flush()
}

/// Writes a sample frame: the fixed fields from a stack buffer and the bytes where they lie (in
/// the iceoryx2 sample), in one vectored write, so nothing is copied or allocated per frame.
/// Returns the bytes written.
pub fn send_sample(
    w: &mut dyn Write,
    edge: u32,
    seq: u64,
    age_ns: u64,
    flags: u64,
    bytes: &[u8],
) -> io::Result<usize> {
    let mut head = [0; SAMPLE_HEAD];
    let head = frame::encode_sample(&mut head, edge, seq, age_ns, flags, bytes)
        .map_err(|e| io::Error::new(io::ErrorKind::InvalidInput, e))?;
    write_all_vectored(w, &mut [IoSlice::new(head), IoSlice::new(bytes)])?;
    w.flush()?;
    Ok(head.len() + bytes.len())
}

/// As [`send_sample`] for a blackboard version.
pub fn send_board(
    w: &mut dyn Write,
    board: u32,
    version: u64,
    age_ns: u64,
    bytes: &[u8],
) -> io::Result<usize> {
    let mut head = [0; BOARD_HEAD];
    let head = frame::encode_board(&mut head, board, version, age_ns, bytes)
        .map_err(|e| io::Error::new(io::ErrorKind::InvalidInput, e))?;
    write_all_vectored(w, &mut [IoSlice::new(head), IoSlice::new(bytes)])?;
    w.flush()?;
    Ok(head.len() + bytes.len())
}

/// `write_all` for several buffers (`Write::write_all_vectored` is not stable yet).
fn write_all_vectored(w: &mut dyn Write, mut bufs: &mut [IoSlice<'_>]) -> io::Result<()> {
    IoSlice::advance_slices(&mut bufs, 0);
    while !bufs.is_empty() {
        match w.write_vectored(bufs) {
            Ok(0) => return Err(io::ErrorKind::WriteZero.into()),
            Ok(n) => IoSlice::advance_slices(&mut bufs, n),
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::borrow::Cow;

    /// Hands out its bytes in small pieces with a timeout between each, like a slow socket.
    struct Trickle {
        data: Vec<u8>,
        at: usize,
        step: usize,
        timed_out: bool,
    }

    impl Read for Trickle {
        fn read(&mut self, out: &mut [u8]) -> io::Result<usize> {
            self.timed_out = !self.timed_out;
            if self.timed_out {
                return Err(io::ErrorKind::WouldBlock.into());
            }
            let n = self.step.min(out.len()).min(self.data.len() - self.at);
            out[..n].copy_from_slice(&self.data[self.at..self.at + n]);
            self.at += n;
            Ok(n)
        }
    }

    impl Trickle {
        fn new(data: Vec<u8>, step: usize) -> Trickle {
            Trickle {
                data,
                at: 0,
                step,
                timed_out: false,
            }
        }
    }

    /// The frames of `msgs`, one after another, as on the wire.
    fn encoded(msgs: &[Message<'_>]) -> Vec<u8> {
        let mut data = Vec::new();
        let mut one = Vec::new();
        for m in msgs {
            frame::encode(m, &mut one).unwrap();
            data.extend_from_slice(&one);
        }
        data
    }

    /// Accepts at most `step` bytes per call, so vectored writes must go on where they stopped.
    struct Narrow {
        out: Vec<u8>,
        step: usize,
    }

    impl Write for Narrow {
        fn write(&mut self, b: &[u8]) -> io::Result<usize> {
            let n = b.len().min(self.step);
            self.out.extend_from_slice(&b[..n]);
            Ok(n)
        }
        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }

    fn messages() -> Vec<Message<'static>> {
        let big: Vec<f64> = (0..70_000).map(f64::from).collect();
        vec![
            Message::Heartbeat,
            Message::Sample {
                edge: 1,
                seq: 2,
                age_ns: 3,
                flags: 0,
                bytes: Cow::Owned(frame::f64_bytes(&big[..5000]).to_vec()),
            },
            Message::Welcome { host: "b".into() },
            // Larger than the reader's first buffer: it must grow.
            Message::Board {
                board: 0,
                version: 9,
                age_ns: 1,
                bytes: Cow::Owned(frame::f64_bytes(&big).to_vec()),
            },
            Message::Heartbeat,
        ]
    }

    #[test]
    fn frames_survive_timeouts_in_the_middle() {
        let msgs = messages();
        let data = encoded(&msgs);
        for step in [7, 777, 100_000] {
            let mut src = Trickle::new(data.clone(), step);
            let mut r = FrameReader::new();
            let mut got = Vec::new();
            while got.len() < msgs.len() {
                match r.next(&mut src) {
                    Ok(m) => got.push(format!("{m:?}")),
                    Err(ReadError::Timeout) => {}
                    Err(e) => panic!("{e}"),
                }
            }
            let want: Vec<String> = msgs.iter().map(|m| format!("{m:?}")).collect();
            assert_eq!(got, want, "step {step}");
            assert!(matches!(r.next(&mut src), Err(ReadError::Timeout)));
            assert!(matches!(r.next(&mut src), Err(ReadError::Closed)));
        }
    }

    #[test]
    fn large_samples_come_as_heads_and_their_rest_reads_into_place() {
        let small: Vec<f64> = (0..100).map(f64::from).collect();
        let mut msgs = messages();
        msgs.push(Message::Sample {
            edge: 0,
            seq: 1,
            age_ns: 0,
            flags: 0,
            bytes: Cow::Owned(frame::f64_bytes(&small).to_vec()),
        });
        let data = encoded(&msgs);
        for step in [7, 777, 100_000] {
            let mut src = Trickle::new(data.clone(), step);
            let mut r = FrameReader::new();
            let mut got = Vec::new();
            let mut heads = 0;
            while got.len() < msgs.len() {
                match r.next_or_head(&mut src) {
                    Ok(Next::Frame(m)) => got.push(format!("{m:?}")),
                    Ok(Next::Head { head, have }) => {
                        heads += 1;
                        // The caller's side: the first bytes, then the rest from the stream.
                        let mut dst = vec![0u8; head.len];
                        dst[..have.len()].copy_from_slice(have);
                        let mut filled = have.len();
                        while filled < head.len {
                            match src.read(&mut dst[filled..]) {
                                Ok(n) => filled += n,
                                Err(e) => assert_eq!(e.kind(), io::ErrorKind::WouldBlock),
                            }
                        }
                        let m = Message::Sample {
                            edge: head.edge,
                            seq: head.seq,
                            age_ns: head.age_ns,
                            flags: head.flags,
                            bytes: Cow::Owned(dst),
                        };
                        got.push(format!("{m:?}"));
                    }
                    Err(ReadError::Timeout) => {}
                    Err(e) => panic!("{e}"),
                }
            }
            let want: Vec<String> = msgs.iter().map(|m| format!("{m:?}")).collect();
            assert_eq!(got, want, "step {step}");
            // The 40 000-byte sample; not the board (read whole), nor the 800-byte sample.
            assert_eq!(heads, 1, "step {step}");
            assert!(matches!(r.next_or_head(&mut src), Err(ReadError::Timeout)));
            assert!(matches!(r.next_or_head(&mut src), Err(ReadError::Closed)));
        }
    }

    #[test]
    fn vectored_writers_give_the_encoded_frames() {
        let values: Vec<f64> = (0..300).map(|i| f64::from(i) * 0.5).collect();
        let bytes = frame::f64_bytes(&values);
        let mut w = Narrow {
            out: Vec::new(),
            step: 13,
        };
        let n = send_sample(&mut w, 2, 5, 6, 1, bytes).unwrap();
        let m = send_board(&mut w, 1, 8, 9, &bytes[..100]).unwrap();
        let mut want = Vec::new();
        let mut one = Vec::new();
        frame::encode(
            &Message::Sample {
                edge: 2,
                seq: 5,
                age_ns: 6,
                flags: 1,
                bytes: Cow::Borrowed(bytes),
            },
            &mut one,
        )
        .unwrap();
        assert_eq!(n, one.len());
        want.extend_from_slice(&one);
        frame::encode(
            &Message::Board {
                board: 1,
                version: 8,
                age_ns: 9,
                bytes: Cow::Borrowed(&bytes[..100]),
            },
            &mut one,
        )
        .unwrap();
        assert_eq!(m, one.len());
        want.extend_from_slice(&one);
        assert_eq!(w.out, want);
    }

    #[test]
    fn garbage_ends_the_stream_with_a_frame_error() {
        let mut src: &[u8] = b"\x00\x01garbage that is not a bridge";
        assert!(matches!(
            FrameReader::new().next(&mut src),
            Err(ReadError::Frame(FrameError::Magic(_)))
        ));
    }
}
