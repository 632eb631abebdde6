//! The sending half of a link to one peer that consumes our edges or blackboards.
//!
//! A connector thread ([`Dialler::connect_loop`]) dials the peer's bridge with backoff, says
//! hello and hands each accepted connection to the peer's link thread ([`crate::peer`]), then
//! waits until that thread reports the connection lost. The link thread owns the [`Outgoing`]
//! side: it subscribes to the edges' local services and reads the blackboards, and forwards the
//! newest sample of each edge and the newest version of each blackboard (whole). Latest-value:
//! while a write blocks, newer samples overwrite older ones in the one-sample iceoryx2 buffers,
//! so a slow link drops samples instead of queueing them; a link that keeps up sends every
//! sample, without waiting to coalesce.
//!
//! A sample goes out as one vectored write of a small stack header and the values where they lie
//! in shared memory: no encoding per element, no copy, no allocation per frame.

use std::net::{SocketAddr, TcpStream, ToSocketAddrs};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender};
use std::time::Duration;

use mca_blackboard::{BlackboardSet, Reader};
use mca_config::Host;
use mca_runtime::clock::mono_ns;
use mca_runtime::transport::{EdgeHeader, EdgeNode, EdgeSubscriber};

use crate::admin::Listings;
use crate::frame::{Message, f64_bytes};
use crate::link::{Conn, FrameReader, ReadError, send, send_board, send_sample};
use crate::plan::Direction;
use crate::relay::Relay;
use crate::tls::TlsContext;
use crate::{LinkStats, PEER_TIMEOUT};

/// First reconnect delay; doubles per failure up to [`MAX_BACKOFF`].
const MIN_BACKOFF: Duration = Duration::from_millis(100);
const MAX_BACKOFF: Duration = Duration::from_secs(2);
/// A heartbeat goes out when nothing else did for this long.
const HEARTBEAT_NS: u64 = 200_000_000;
/// An edge with no new sample for this long gets its producer checked (is the process gone?),
/// at most this often.
const GONE_CHECK_NS: u64 = 1_000_000;

/// What the connector needs to dial one peer.
pub struct Dialler {
    pub system: String,
    pub me: String,
    pub peer: Host,
    pub layout: u64,
    pub tls: Option<TlsContext>,
    pub stop: Arc<AtomicBool>,
    pub stats: Arc<LinkStats>,
}

impl Dialler {
    /// Dials until the stop flag is set: hands each connection to the link thread through
    /// `up`, then waits for the reason it was lost on `lost` before dialling again.
    pub fn connect_loop(self, up: Sender<Box<dyn Conn>>, lost: Receiver<String>) {
        let mut backoff = MIN_BACKOFF;
        let mut last_error = String::new();
        while !self.stop.load(Ordering::Relaxed) {
            match self.connect() {
                Ok(conn) => {
                    self.stats.connects.fetch_add(1, Ordering::Relaxed);
                    backoff = MIN_BACKOFF;
                    last_error.clear();
                    if up.send(conn).is_err() {
                        return;
                    }
                    loop {
                        match lost.recv_timeout(Duration::from_millis(100)) {
                            Ok(why) => {
                                tracing::warn!(peer = %self.peer.name, "link to {} lost: {why}; reconnecting", self.peer.name);
                                break;
                            }
                            Err(RecvTimeoutError::Timeout)
                                if !self.stop.load(Ordering::Relaxed) => {}
                            Err(_) => return,
                        }
                    }
                }
                Err(e) => {
                    // A peer that is down gives the same error every retry: say it once per streak.
                    if e != last_error {
                        tracing::warn!(peer = %self.peer.name, "cannot link to {} at {}: {e}; retrying with backoff", self.peer.name, self.peer.address);
                        last_error = e;
                    }
                }
            }
            let until = mono_ns() + backoff.as_nanos() as u64;
            while mono_ns() < until && !self.stop.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(10));
            }
            backoff = (backoff * 2).min(MAX_BACKOFF);
        }
    }

    fn resolve(&self) -> Result<SocketAddr, String> {
        self.peer
            .address
            .to_socket_addrs()
            .map_err(|e| format!("cannot resolve {}: {e}", self.peer.address))?
            .next()
            .ok_or_else(|| format!("{} resolves to no address", self.peer.address))
    }

    /// Dials, wraps in TLS when configured, and says hello.
    fn connect(&self) -> Result<Box<dyn Conn>, String> {
        let addr = self.resolve()?;
        let tcp = TcpStream::connect_timeout(&addr, PEER_TIMEOUT).map_err(|e| e.to_string())?;
        tcp.set_nodelay(true).map_err(|e| e.to_string())?;
        tcp.set_read_timeout(Some(PEER_TIMEOUT))
            .map_err(|e| e.to_string())?;
        tcp.set_write_timeout(Some(PEER_TIMEOUT))
            .map_err(|e| e.to_string())?;
        let mut conn: Box<dyn Conn> = match &self.tls {
            Some(t) => Box::new(t.connect(&self.peer.name, tcp).map_err(|e| e.to_string())?),
            None => Box::new(tcp),
        };
        let hello = Message::Hello {
            host: self.me.clone(),
            system: self.system.clone(),
            layout: self.layout,
        };
        let mut buf = Vec::new();
        send(&mut *conn, &hello, &mut buf).map_err(|e| format!("sending hello: {e}"))?;
        match FrameReader::new().next(&mut *conn) {
            Ok(Message::Welcome { .. }) => Ok(conn),
            Ok(Message::Refuse { reason }) => {
                Err(format!("refused by {}: {reason}", self.peer.name))
            }
            Ok(m) => Err(format!("unexpected {} frame in answer to hello", m.kind())),
            Err(ReadError::Timeout) => Err("no answer to hello".into()),
            Err(e) => Err(format!("handshake: {e}")),
        }
    }
}

/// The local ports of the sending side and what the current connection has been sent.
pub struct Outgoing {
    subs: Vec<EdgeSubscriber>,
    boards: Vec<Reader>,
    _set: Option<BlackboardSet>,
    sent_seq: Vec<u64>,
    /// Per edge: the peer was told this sample's producer is gone (a STALE-flagged resend).
    gone_sent: Vec<bool>,
    /// Per edge: when the producer was last checked.
    gone_checked: Vec<u64>,
    sent_version: Vec<u64>,
    sent_listing: u64,
    last_write: u64,
    buf: Vec<u8>,
    stats: Arc<LinkStats>,
    listings: Arc<Listings>,
    relay: Arc<Relay>,
    /// The peer host, and the frames it sends back: its part listing when it does not dial us,
    /// admin calls and answers.
    peer: String,
    back: FrameReader,
    last_read_back: u64,
}

/// How often the connection is read for what the peer sent back (listings change rarely, an
/// admin call from the peer may wait that long).
const READ_BACK_NS: u64 = 100_000_000;
/// How often while an admin call of ours waits for its answer.
const READ_BACK_AWAITING_NS: u64 = 1_000_000;

impl Outgoing {
    /// Subscribes to the direction's edges and opens readers of its blackboards, under
    /// `prefix`, on the calling thread's `node`.
    pub fn new(
        node: &EdgeNode,
        dir: &Direction,
        prefix: &str,
        system: &str,
        stats: Arc<LinkStats>,
        listings: Arc<Listings>,
        relay: Arc<Relay>,
    ) -> Result<Outgoing, String> {
        let subs = dir
            .edges
            .iter()
            .map(|e| node.subscriber(&e.service(prefix, system)))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| e.to_string())?;
        let (set, boards) = dir.open_boards(prefix, |set, b| {
            set.reader(&b.name).map(|r| r.expect_size(b.size))
        })?;
        Ok(Outgoing {
            sent_seq: vec![u64::MAX; subs.len()],
            gone_sent: vec![false; subs.len()],
            gone_checked: vec![0; subs.len()],
            sent_version: vec![u64::MAX; boards.len()],
            subs,
            boards,
            _set: set,
            sent_listing: 0,
            last_write: 0,
            buf: Vec::with_capacity(1024),
            stats,
            listings,
            relay,
            peer: dir.to.clone(),
            back: FrameReader::new(),
            last_read_back: 0,
        })
    }

    /// A new connection: the current value of every edge and blackboard goes out first
    /// (u64::MAX is never a real sequence number), and this host's part listing.
    pub fn reset(&mut self) {
        self.sent_seq.fill(u64::MAX);
        self.gone_sent.fill(false);
        self.sent_version.fill(u64::MAX);
        self.sent_listing = 0;
        self.last_write = mono_ns();
        self.back = FrameReader::new();
        self.last_read_back = 0;
    }

    /// Sends what is new; returns whether a sample or version went out, or why the
    /// connection is lost.
    pub fn step(&mut self, conn: &mut dyn Conn) -> Result<bool, String> {
        let lost = |e: std::io::Error| e.to_string();
        let mut any = false;
        let step_now = mono_ns();
        for (i, s) in self.subs.iter_mut().enumerate() {
            if let Err(e) = s.poll() {
                tracing::debug!("{e}");
            }
            // Hand the replaced sample back at once: only the newest is kept borrowed.
            s.release();
            let Some(h) = s.header() else {
                continue;
            };
            let (seq, mut flags) = (u64::from(h.seq), h.flags());
            if seq == self.sent_seq[i] {
                // No news: if the producing part was killed, say so now, as consumers on this
                // host see it after three producer cycles, instead of after the stale timeout.
                if self.gone_sent[i]
                    || step_now.saturating_sub(h.stamp_ns) < GONE_CHECK_NS
                    || step_now.saturating_sub(self.gone_checked[i]) < GONE_CHECK_NS
                {
                    continue;
                }
                self.gone_checked[i] = step_now;
                if !s.producer_gone() {
                    continue;
                }
                self.gone_sent[i] = true;
                flags |= EdgeHeader::STALE;
            } else {
                self.gone_sent[i] = false;
            }
            let Some(values) = s.values() else {
                continue;
            };
            self.sent_seq[i] = seq;
            let now = mono_ns();
            let age = now.saturating_sub(h.stamp_ns);
            let n =
                send_sample(conn, i as u32, seq, age, flags, f64_bytes(values)).map_err(lost)?;
            count(&self.stats, n);
            self.last_write = now;
            any = true;
        }
        for (i, r) in self.boards.iter_mut().enumerate() {
            if let Err(e) = r.poll() {
                tracing::debug!("{e}");
            }
            let Some(v) = r.view() else {
                continue;
            };
            if v.version == self.sent_version[i] {
                continue;
            }
            self.sent_version[i] = v.version;
            let age = v.age.as_nanos() as u64;
            let n = send_board(conn, i as u32, v.version, age, v.bytes).map_err(lost)?;
            count(&self.stats, n);
            self.last_write = mono_ns();
            any = true;
        }
        if let Some((n, json)) = self.listings.local_since(self.sent_listing) {
            send(conn, &Message::Parts { json }, &mut self.buf).map_err(lost)?;
            self.sent_listing = n;
            self.last_write = mono_ns();
        }
        let now = mono_ns();
        if !any && now - self.last_write > HEARTBEAT_NS {
            send(conn, &Message::Heartbeat, &mut self.buf).map_err(lost)?;
            self.last_write = now;
        }
        let every = if self.relay.awaiting(&self.peer) {
            READ_BACK_AWAITING_NS
        } else {
            READ_BACK_NS
        };
        if now - self.last_read_back > every {
            self.last_read_back = now;
            self.read_back(conn)?;
        }
        Ok(any)
    }

    /// Sends an admin call or answer of the [`Relay`]; an error means the connection is lost.
    pub fn send_admin(&mut self, conn: &mut dyn Conn, frame: &Message<'_>) -> Result<(), String> {
        send(conn, frame, &mut self.buf).map_err(|e| e.to_string())?;
        self.last_write = mono_ns();
        Ok(())
    }

    /// Takes what the peer sent back on this connection: only its part listing, admin calls and
    /// answers (and heartbeats) may come this way; anything else closes the connection. The socket blocks for writes (a
    /// blocked write is how a slow link drops samples), so it is non-blocking only meanwhile.
    fn read_back(&mut self, conn: &mut dyn Conn) -> Result<(), String> {
        let io = |e: std::io::Error| e.to_string();
        conn.socket().set_nonblocking(true).map_err(io)?;
        let r = loop {
            match self.back.next(conn) {
                Ok(Message::Parts { json }) => self.listings.set_remote(&self.peer, &json),
                Ok(Message::Heartbeat) => {}
                Ok(m) if self.relay.received(&self.peer, &m) => {}
                Ok(m) => break Err(format!("unexpected {} frame from the peer", m.kind())),
                Err(ReadError::Timeout) => break Ok(()),
                Err(e) => break Err(e.to_string()),
            }
        };
        conn.socket().set_nonblocking(false).map_err(io)?;
        r
    }

    /// Connects to publishers that appeared since the last call.
    pub fn refresh(&self) {
        self.subs.iter().for_each(EdgeSubscriber::refresh);
    }
}

fn count(stats: &LinkStats, bytes: usize) {
    stats.samples.fetch_add(1, Ordering::Relaxed);
    stats.bytes.fetch_add(bytes as u64, Ordering::Relaxed);
}
