//! The receiving half: a listener that authenticates diallers and hands each link to its peer's
//! link thread, and the [`Incoming`] side of that thread, which publishes the peer's samples
//! locally under this host's prefix.
//!
//! Stamps: the clocks of two hosts are not comparable, so a sample is restamped on receipt with
//! this host's CLOCK_MONOTONIC minus the age the sample had on the sender's clock when it left.
//! Network latency is thus counted as fresh, but an old value re-sent after a reconnect keeps its
//! age and goes stale at the consumer as it would locally. When a link drops, the last values of
//! its edges are republished at once with [`EdgeHeader::STALE`], so consumers mark them stale
//! without waiting for `stale_after`.
//!
//! Blackboards: a version that arrives is published whole through this host's writer of that
//! blackboard, under the remote writer's version number and restamped like an edge sample, so
//! readers here see the remote writer's numbers (a version the link dropped is skipped, as a
//! slow local reader skips one) and ages that include the network. A blackboard has no stale
//! flag; when the link drops its last version stays.

use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::Sender;
use std::time::Duration;

use mca_blackboard::{BlackboardSet, Writer};
use mca_config::Host;
use mca_runtime::clock::mono_ns;
use mca_runtime::transport::{EdgeHeader, EdgeNode, EdgePublisher, Loan};

use crate::admin::Listings;
use crate::frame::{FrameError, Message, SampleHead, copy_f64};
use crate::link::{Conn, FrameReader, Next, ReadError, send};
use crate::plan::Direction;
use crate::relay::Relay;
use crate::tls::{TlsContext, check_peer_identity};
use crate::{LinkStats, PEER_TIMEOUT};

/// No frame (not even a heartbeat) for this long: the link is dead.
const SILENCE_NS: u64 = 1_000_000_000;

/// An authenticated connection handed from the listener to a peer's receiver.
pub struct Accepted {
    pub conn: Box<dyn Conn>,
    pub reader: FrameReader,
    pub from: SocketAddr,
}

/// A sample frame whose bytes are read from the socket into the sample that will carry them on
/// this host (see [`FrameReader::next_or_head`]), across as many steps as they take to arrive.
struct DirectRx {
    edge: usize,
    head: SampleHead,
    /// Where the bytes go: a loaned sample, or (no sample free) a buffer published by copy.
    into: Dest,
    filled: usize,
}

enum Dest {
    Loan(Loan),
    Scratch(Vec<f64>),
}

/// What the listener knows of one producing peer.
pub struct PeerSlot {
    pub host: Host,
    pub layout: u64,
    pub tx: Sender<Accepted>,
}

/// Accepts connections until stopped; each handshake runs on its own short-lived thread, so a
/// slow or hostile client never holds up the others.
pub fn accept_loop(
    listener: TcpListener,
    system: String,
    me: String,
    peers: Arc<Vec<PeerSlot>>,
    tls: Option<TlsContext>,
    stop: Arc<AtomicBool>,
) {
    while !stop.load(Ordering::Relaxed) {
        match listener.accept() {
            Ok((tcp, from)) => {
                let (system, me, peers, tls) =
                    (system.clone(), me.clone(), peers.clone(), tls.clone());
                let spawned = std::thread::Builder::new()
                    .name("bridge-handshake".into())
                    .spawn(move || {
                        if let Err(why) = handshake(tcp, from, &system, &me, &peers, tls.as_ref()) {
                            tracing::warn!(%from, "refused connection from {from}: {why}");
                        }
                    });
                if let Err(e) = spawned {
                    tracing::warn!("cannot start a handshake thread: {e}");
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(10))
            }
            Err(e) => {
                tracing::warn!("accept failed: {e}");
                std::thread::sleep(Duration::from_millis(100));
            }
        }
    }
}

fn handshake(
    tcp: TcpStream,
    from: SocketAddr,
    system: &str,
    me: &str,
    peers: &[PeerSlot],
    tls: Option<&TlsContext>,
) -> Result<(), String> {
    let io = |e: std::io::Error| e.to_string();
    tcp.set_nonblocking(false).map_err(io)?;
    tcp.set_nodelay(true).map_err(io)?;
    tcp.set_read_timeout(Some(PEER_TIMEOUT)).map_err(io)?;
    tcp.set_write_timeout(Some(PEER_TIMEOUT)).map_err(io)?;
    let hs = Handshake {
        from,
        system,
        me,
        peers,
    };
    match tls {
        Some(t) => {
            let mut s = t.accept(tcp).map_err(|e| e.to_string())?;
            // Drive the handshake now: a peer without a certificate of our CA fails here.
            while s.conn.is_handshaking() {
                s.conn
                    .complete_io(&mut s.sock)
                    .map_err(|e| format!("TLS handshake: {e}"))?;
            }
            // The chain is verified; the certificate must also name the host the peer claims.
            hs.finish(s, |s, host| {
                check_peer_identity(&s.conn, host).map_err(|e| e.to_string())
            })
        }
        None => hs.finish(tcp, |_, _| Ok(())),
    }
}

struct Handshake<'a> {
    from: SocketAddr,
    system: &'a str,
    me: &'a str,
    peers: &'a [PeerSlot],
}

impl Handshake<'_> {
    /// Reads and checks the hello, answers it, and hands the link to the peer's receiver.
    fn finish<C: Conn + 'static>(
        &self,
        mut conn: C,
        identity: impl Fn(&C, &str) -> Result<(), String>,
    ) -> Result<(), String> {
        let (me, system) = (self.me, self.system);
        let mut reader = FrameReader::new();
        let mut buf = Vec::new();
        let mut refuse = |conn: &mut C, reason: String| {
            let _ = send(
                conn,
                &Message::Refuse {
                    reason: reason.clone(),
                },
                &mut buf,
            );
            reason
        };
        let hello = match reader.next(&mut conn) {
            Ok(m) => m,
            // Answered in our own version, so the peer can name both versions in its error.
            Err(ReadError::Frame(e @ FrameError::Version { .. })) => {
                return Err(refuse(&mut conn, e.to_string()));
            }
            Err(ReadError::Timeout) => return Err("no hello within the timeout".into()),
            Err(e) => return Err(e.to_string()),
        };
        let Message::Hello {
            host,
            system: their_system,
            layout,
        } = hello
        else {
            return Err(refuse(
                &mut conn,
                format!("expected hello, got a {} frame", hello.kind()),
            ));
        };
        if their_system != system {
            return Err(refuse(
                &mut conn,
                format!("peer runs system '{their_system}', this bridge runs '{system}'"),
            ));
        }
        let Some(slot) = self.peers.iter().find(|p| p.host.name == host) else {
            return Err(refuse(
                &mut conn,
                format!("host '{host}' sends nothing to host '{me}' in this config"),
            ));
        };
        if layout != slot.layout {
            return Err(refuse(
                &mut conn,
                format!(
                    "host '{host}' has another list of edges to '{me}': are both bridges on the same config?"
                ),
            ));
        }
        if let Err(e) = identity(&conn, &host) {
            return Err(refuse(&mut conn, e));
        }
        send(
            &mut conn,
            &Message::Welcome {
                host: me.to_string(),
            },
            &mut buf,
        )
        .map_err(|e| e.to_string())?;
        tracing::info!(peer = %host, "link from {host} ({}) accepted", self.from);
        slot.tx
            .send(Accepted {
                conn: Box::new(conn),
                reader,
                from: self.from,
            })
            .map_err(|_| "the bridge is stopping".to_string())
    }
}

/// The receiving side of one peer's link: publishes its samples and blackboard versions on this
/// host; owns that peer's publishers and blackboard writers across connections. Runs on the
/// peer's link thread ([`crate::peer`]) and reads the socket without blocking.
pub struct Incoming {
    peer: String,
    dir: Direction,
    pubs: Vec<EdgePublisher>,
    /// The last value of each edge: the aligned buffer a sample is decoded into, kept to
    /// republish it stale when the link drops.
    last: Vec<Vec<f64>>,
    known: Vec<bool>,
    boards: Vec<Writer>,
    set: Option<BlackboardSet>,
    last_rx: u64,
    stats: Arc<LinkStats>,
    listings: Arc<Listings>,
    relay: Arc<Relay>,
    /// Send this host's part listing back to the peer, which has no link of ours to learn it
    /// from (this host does not dial it).
    pub answer_listing: bool,
    sent_listing: u64,
    buf: Vec<u8>,
    /// A large sample being read from the current link straight into shared memory (a loaned
    /// sample cannot leave this thread, so it lives here, not with the link).
    pending: Option<DirectRx>,
}

/// Frames handled per step at most, so the sending side gets its turn on a busy link.
const FRAMES_PER_STEP: usize = 64;

impl Incoming {
    /// Creates the publishers and blackboard writers of the direction, under `prefix`, on the
    /// calling thread's `node`.
    pub fn new(
        node: &EdgeNode,
        dir: &Direction,
        prefix: &str,
        system: &str,
        stats: Arc<LinkStats>,
        listings: Arc<Listings>,
        relay: Arc<Relay>,
    ) -> Result<Incoming, String> {
        let pubs = dir
            .edges
            .iter()
            .map(|e| node.publisher(&e.service(prefix, system), e.width))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| e.to_string())?;
        let (set, boards) = dir.open_boards(prefix, |set, b| set.writer(&b.name, b.size))?;
        Ok(Incoming {
            peer: dir.from.clone(),
            last: dir.edges.iter().map(|e| vec![0.0; e.width]).collect(),
            known: vec![false; pubs.len()],
            dir: dir.clone(),
            pubs,
            boards,
            set,
            last_rx: 0,
            stats,
            listings,
            relay,
            answer_listing: false,
            sent_listing: 0,
            buf: Vec::new(),
            pending: None,
        })
    }

    /// A new connection from the peer: its socket is switched to non-blocking reads.
    pub fn accepted(&mut self, link: &Accepted) {
        if let Err(e) = link.conn.socket().set_nonblocking(true) {
            tracing::warn!(peer = %self.peer, "cannot make the link socket non-blocking: {e}");
        }
        self.last_rx = mono_ns();
        self.sent_listing = 0;
        // What the old link left half-read ends with it.
        self.pending = None;
    }

    /// Handles the frames that arrived; returns whether any did, or why the link is down.
    pub fn step(&mut self, link: &mut Accepted) -> Result<bool, String> {
        let mut got = false;
        for _ in 0..FRAMES_PER_STEP {
            if self.pending.is_some() {
                match self.read_direct(link) {
                    Ok(true) => {
                        got = true;
                        continue;
                    }
                    Ok(false) if mono_ns() - self.last_rx > SILENCE_NS => {
                        return Err(format!("silent for {} ms", SILENCE_NS / 1_000_000));
                    }
                    Ok(false) => break,
                    Err(e) => return Err(e),
                }
            }
            match link.reader.next_or_head(&mut *link.conn) {
                Ok(Next::Head { head, have }) => {
                    self.last_rx = mono_ns();
                    got = true;
                    self.pending = Some(self.start_direct(head, have)?);
                }
                Ok(Next::Frame(msg)) => {
                    let now = mono_ns();
                    self.last_rx = now;
                    got = true;
                    handle(
                        msg,
                        now,
                        &self.dir,
                        &mut self.pubs,
                        &mut self.last,
                        &mut self.known,
                        &mut self.boards,
                        &self.listings,
                        &self.relay,
                        &self.stats,
                    )?;
                }
                Err(ReadError::Timeout) if mono_ns() - self.last_rx > SILENCE_NS => {
                    return Err(format!("silent for {} ms", SILENCE_NS / 1_000_000));
                }
                Err(ReadError::Timeout) => break,
                Err(e) => return Err(e.to_string()),
            }
        }
        if self.answer_listing
            && let Some((n, json)) = self.listings.local_since(self.sent_listing)
        {
            self.send_back(link, &Message::Parts { json })?;
            self.sent_listing = n;
        }
        Ok(got)
    }

    /// Checks a large sample's head and loans the sample its bytes are read into; `have` are
    /// its first bytes, already read.
    fn start_direct(&mut self, head: SampleHead, have: &[u8]) -> Result<DirectRx, String> {
        let edge = sample_edge(&self.dir, self.pubs.len(), &self.last, head.edge, head.len)?;
        let width = self.last[edge].len();
        let mut rx = DirectRx {
            edge,
            head,
            into: match self.pubs[edge].loan_zeroed(width) {
                Ok(l) => Dest::Loan(l),
                Err(err) => {
                    tracing::debug!("{err}; reading the sample into a buffer");
                    Dest::Scratch(vec![0.0; width])
                }
            },
            filled: 0,
        };
        let dst = direct_bytes(&mut rx);
        dst[..have.len()].copy_from_slice(have);
        rx.filled = have.len();
        Ok(rx)
    }

    /// Reads more of the pending large sample; publishes it once whole. True when it was
    /// published, false when its bytes have not all arrived.
    fn read_direct(&mut self, link: &mut Accepted) -> Result<bool, String> {
        let Some(mut rx) = self.pending.take() else {
            return Ok(false);
        };
        while rx.filled < rx.head.len {
            let filled = rx.filled;
            let dst = direct_bytes(&mut rx);
            match link.conn.read(&mut dst[filled..]) {
                Ok(0) => return Err("peer closed the connection".into()),
                Ok(n) => {
                    rx.filled += n;
                    self.last_rx = mono_ns();
                }
                Err(e) => match e.kind() {
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut => {
                        self.pending = Some(rx);
                        return Ok(false);
                    }
                    std::io::ErrorKind::Interrupted => {}
                    _ => return Err(e.to_string()),
                },
            }
        }
        let now = mono_ns();
        let stamp = now.saturating_sub(rx.head.age_ns).max(1);
        let (i, flags) = (rx.edge, rx.head.flags);
        if let (Some(p), Some(last)) = (self.pubs.get_mut(i), self.last.get_mut(i)) {
            let sent = match rx.into {
                Dest::Loan(l) => p.send_loaned(l, stamp, flags, last),
                Dest::Scratch(v) => {
                    last.copy_from_slice(&v);
                    p.send_flagged(last, stamp, flags)
                }
            };
            if let Err(err) = sent {
                tracing::warn!("{err}");
            }
            self.known[i] = true;
            self.stats.samples.fetch_add(1, Ordering::Relaxed);
        }
        Ok(true)
    }

    /// Writes one frame back to the peer (our part listing, an admin call or answer). The
    /// socket is non-blocking for reads, but a frame cut off by a full send buffer would
    /// corrupt the stream, so the write blocks (bounded by the peer timeout).
    pub fn send_back(&mut self, link: &mut Accepted, msg: &Message<'_>) -> Result<(), String> {
        let io = |e: std::io::Error| format!("cannot send back a {} frame: {e}", msg.kind());
        let sock = link.conn.socket();
        sock.set_write_timeout(Some(PEER_TIMEOUT)).map_err(io)?;
        sock.set_nonblocking(false).map_err(io)?;
        let sent = send(&mut *link.conn, msg, &mut self.buf).map_err(io);
        link.conn.socket().set_nonblocking(true).map_err(io)?;
        sent
    }

    /// The link dropped: the last value of every edge is republished stale, the peer's parts
    /// are listed as unreachable. Returns how many edges were marked.
    pub fn down(&mut self) -> usize {
        self.pending = None;
        self.listings.peer_down(&self.peer);
        let now = mono_ns();
        let mut n = 0;
        for ((p, v), known) in self.pubs.iter_mut().zip(&self.last).zip(&self.known) {
            if *known {
                if let Err(e) = p.send_flagged(v, now, EdgeHeader::STALE) {
                    tracing::warn!("{e}");
                }
                n += 1;
            }
        }
        n
    }

    /// Connects publishers and writers to subscribers that appeared since the last call.
    pub fn refresh(&self) {
        self.pubs.iter().for_each(EdgePublisher::refresh);
        if let Some(s) = &self.set {
            s.refresh();
        }
    }
}

/// The index of the edge a sample of `len` bytes is for, once it is known to be one of the
/// `pubs` crossing edges (with their last values in `last`) and to have its width; else why
/// the link must close.
fn sample_edge(
    dir: &Direction,
    pubs: usize,
    last: &[Vec<f64>],
    edge: u32,
    len: usize,
) -> Result<usize, String> {
    let i = edge as usize;
    let (true, Some(last), Some(e)) = (i < pubs, last.get(i), dir.edges.get(i)) else {
        return Err(format!(
            "sample for edge index {edge}, but only {pubs} edge(s) cross"
        ));
    };
    if len != last.len() * 8 {
        return Err(format!(
            "sample of edge {}.{} has {len} bytes, expected {} elements",
            e.module, e.kind, e.width
        ));
    }
    Ok(i)
}

/// The bytes of a pending direct sample's destination.
fn direct_bytes(rx: &mut DirectRx) -> &mut [u8] {
    match &mut rx.into {
        Dest::Loan(l) => bytemuck::cast_slice_mut(l.values_mut()),
        Dest::Scratch(v) => bytemuck::cast_slice_mut(v),
    }
}

/// Publishes one frame's content; returns why the link must close, if it must.
#[allow(clippy::too_many_arguments)]
fn handle(
    msg: Message<'_>,
    now: u64,
    dir: &Direction,
    pubs: &mut [EdgePublisher],
    last: &mut [Vec<f64>],
    known: &mut [bool],
    boards: &mut [Writer],
    listings: &Listings,
    relay: &Relay,
    stats: &LinkStats,
) -> Result<(), String> {
    match msg {
        Message::Sample {
            edge,
            seq: _,
            age_ns,
            flags,
            bytes,
        } => {
            let i = sample_edge(dir, pubs.len(), last, edge, bytes.len())?;
            let (p, last) = (&mut pubs[i], &mut last[i]);
            known[i] = true;
            let stamp = now.saturating_sub(age_ns).max(1);
            if let Err(err) = p.send_bytes(&bytes, stamp, flags) {
                tracing::warn!("{err}");
            }
            // Kept for republishing stale when the link drops; copied after the send, off the
            // path to the consumer.
            copy_f64(&bytes, last);
            stats.samples.fetch_add(1, Ordering::Relaxed);
            Ok(())
        }
        Message::Board {
            board,
            version,
            age_ns,
            bytes,
        } => {
            let (Some(w), Some(b)) = (
                boards.get_mut(board as usize),
                dir.boards.get(board as usize),
            ) else {
                return Err(format!(
                    "version for blackboard index {board}, but only {} blackboard(s) cross",
                    boards.len()
                ));
            };
            if bytes.len() != b.size {
                return Err(format!(
                    "version of blackboard '{}' has {} bytes, expected {}",
                    b.name,
                    bytes.len(),
                    b.size
                ));
            }
            if version == 0 {
                return Err(format!("blackboard '{}' version 0", b.name));
            }
            // The remote writer's version number; its stamp restamped as an edge sample's.
            let stamp = now.saturating_sub(age_ns).max(1);
            if let Err(err) = w.publish_as(version, stamp, &mut |area| area.copy_from_slice(&bytes))
            {
                tracing::warn!("{err}");
            }
            stats.samples.fetch_add(1, Ordering::Relaxed);
            Ok(())
        }
        Message::Parts { json } => {
            listings.set_remote(&dir.from, &json);
            Ok(())
        }
        Message::Heartbeat => Ok(()),
        m if relay.received(&dir.from, &m) => Ok(()),
        m => Err(format!("unexpected {} frame", m.kind())),
    }
}
