//! A byte stream between two bridges (plain TCP or TLS), the frame reader on top of it, and the
//! writers that put one frame on the wire with one call.

use std::io::{self, IoSlice, Read, Write};
use std::net::TcpStream;

use crate::frame::{self, BOARD_HEAD, FrameError, HEADER_LEN, Message, SAMPLE_HEAD};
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
        let n = self.fill(r)?;
        let at = self.start;
        self.start += n;
        Ok(frame::decode_payload(&self.buf[at + HEADER_LEN..at + n])?)
    }

    /// Reads until a whole frame is buffered at `start`; returns its length.
    fn fill(&mut self, r: &mut dyn Read) -> Result<usize, ReadError> {
        loop {
            if self.start == self.end {
                (self.start, self.end) = (0, 0);
            }
            let have = &self.buf[self.start..self.end];
            if let Some(n) = frame::frame_len(have)? {
                return Ok(n);
            }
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
            match r.read(&mut self.buf[self.end..]) {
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
        let mut data = Vec::new();
        let mut one = Vec::new();
        for m in &msgs {
            frame::encode(m, &mut one).unwrap();
            data.extend_from_slice(&one);
        }
        for step in [7, 777, 100_000] {
            let mut src = Trickle {
                data: data.clone(),
                at: 0,
                step,
                timed_out: false,
            };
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
