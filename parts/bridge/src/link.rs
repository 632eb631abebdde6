//! A byte stream between two bridges (plain TCP or TLS) and the frame reader on top of it.

use std::io::{self, Read, Write};

use crate::frame::{self, FrameError, HEADER_LEN, Message};

/// Plain `TcpStream` or a rustls stream over one; timeouts are set on the socket beneath.
pub trait Conn: Read + Write + Send {}
impl<T: Read + Write + Send> Conn for T {}

/// Why no frame came.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The socket's read timeout passed; bytes of a partial frame are kept for the next call.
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

/// Reads whole frames from a stream, keeping partial ones across timeouts.
#[derive(Default)]
pub struct FrameReader {
    buf: Vec<u8>,
    start: usize,
}

/// Bytes asked of the socket per read when the frame size is not known yet.
const CHUNK: usize = 64 * 1024;

impl FrameReader {
    pub fn new() -> FrameReader {
        FrameReader::default()
    }

    /// The next frame. Every error but [`ReadError::Timeout`] means the connection is done.
    pub fn next(&mut self, r: &mut dyn Read) -> Result<Message<'static>, ReadError> {
        loop {
            let have = &self.buf[self.start..];
            if let Some((msg, used)) = frame::decode(have)? {
                self.start += used;
                if self.start == self.buf.len() {
                    self.buf.clear();
                    self.start = 0;
                }
                return Ok(msg);
            }
            // Complete or not, the header was valid if decode got here: ask for the rest at once.
            let missing = match have.first_chunk::<HEADER_LEN>() {
                Some(h) => (HEADER_LEN + frame::decode_header(h)?).saturating_sub(have.len()),
                None => HEADER_LEN - have.len(),
            };
            if self.start > 0 {
                self.buf.drain(..self.start);
                self.start = 0;
            }
            let old = self.buf.len();
            self.buf.resize(old + missing.max(CHUNK), 0);
            match r.read(&mut self.buf[old..]) {
                Ok(0) => {
                    self.buf.truncate(old);
                    return Err(ReadError::Closed);
                }
                Ok(n) => self.buf.truncate(old + n),
                Err(e) => {
                    self.buf.truncate(old);
                    match e.kind() {
                        io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut => {
                            return Err(ReadError::Timeout);
                        }
                        io::ErrorKind::Interrupted => {}
                        _ => return Err(ReadError::Io(e)),
                    }
                }
            }
        }
    }
}

/// Encodes and writes one frame through a reused buffer.
pub fn send(w: &mut dyn Write, msg: &Message<'_>, buf: &mut Vec<u8>) -> io::Result<()> {
    frame::encode(msg, buf).map_err(|e| io::Error::new(io::ErrorKind::InvalidInput, e))?;
    w.write_all(buf)?;
    w.flush()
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

    #[test]
    fn frames_survive_timeouts_in_the_middle() {
        let msgs = [
            Message::Heartbeat,
            Message::Sample {
                edge: 1,
                seq: 2,
                age_ns: 3,
                flags: 0,
                values: Cow::Owned((0..5000).map(f64::from).collect()),
            },
            Message::Welcome { host: "b".into() },
        ];
        let mut data = Vec::new();
        let mut one = Vec::new();
        for m in &msgs {
            frame::encode(m, &mut one).unwrap();
            data.extend_from_slice(&one);
        }
        let mut src = Trickle {
            data,
            at: 0,
            step: 777,
            timed_out: false,
        };
        let mut r = FrameReader::new();
        let mut got = Vec::new();
        while got.len() < msgs.len() {
            match r.next(&mut src) {
                Ok(m) => got.push(m),
                Err(ReadError::Timeout) => {}
                Err(e) => panic!("{e}"),
            }
        }
        assert_eq!(got, msgs);
        assert!(matches!(r.next(&mut src), Err(ReadError::Timeout)));
        assert!(matches!(r.next(&mut src), Err(ReadError::Closed)));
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
