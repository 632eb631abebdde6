//! The receiving half: a listener that authenticates diallers, and one thread per producing peer
//! that publishes the peer's samples locally under this host's prefix.
//!
//! Stamps: the clocks of two hosts are not comparable, so a sample is restamped on receipt with
//! this host's CLOCK_MONOTONIC minus the age the sample had on the sender's clock when it left.
//! Network latency is thus counted as fresh, but an old value re-sent after a reconnect keeps its
//! age and goes stale at the consumer as it would locally. When a link drops, the last values of
//! its edges are republished at once with [`EdgeHeader::STALE`], so consumers mark them stale
//! without waiting for `stale_after`.

use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, TryRecvError};
use std::time::Duration;

use mca_config::Host;
use mca_runtime::clock::mono_ns;
use mca_runtime::transport::{EdgeHeader, EdgePublisher, Transport};

use crate::frame::{FrameError, Message};
use crate::link::{Conn, FrameReader, ReadError, send};
use crate::plan::Direction;
use crate::tls::{TlsContext, check_peer_identity};
use crate::{LinkStats, PEER_TIMEOUT, REFRESH_NS};

/// How often a blocked read wakes to check the stop flag and link silence.
const READ_TICK: Duration = Duration::from_millis(100);
/// No frame (not even a heartbeat) for this long: the link is dead.
const SILENCE_NS: u64 = 1_000_000_000;

/// An authenticated connection handed from the listener to a peer's receiver.
pub struct Accepted {
    pub conn: Box<dyn Conn>,
    pub reader: FrameReader,
    pub from: SocketAddr,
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

/// Receives one peer's samples and publishes them; owns that peer's publishers across links.
pub struct Inbound {
    pub system: String,
    pub me: String,
    pub prefix: String,
    pub peer: Host,
    pub dir: Direction,
    pub transport: Transport,
    pub stop: Arc<AtomicBool>,
    pub stats: Arc<LinkStats>,
}

impl Inbound {
    pub fn run(self, links: Receiver<Accepted>, ready: Sender<Result<(), String>>) {
        let made = (|| {
            let node = self
                .transport
                .node(&format!("bridge-{}-from-{}", self.me, self.peer.name))?;
            let pubs = self
                .dir
                .edges
                .iter()
                .map(|e| node.publisher(&e.service(&self.prefix, &self.system), e.width))
                .collect::<Result<Vec<_>, _>>()?;
            Ok::<_, mca_runtime::TransportError>((node, pubs))
        })();
        let (_node, mut pubs) = match made {
            Ok(x) => {
                let _ = ready.send(Ok(()));
                x
            }
            Err(e) => {
                let _ = ready.send(Err(e.to_string()));
                return;
            }
        };
        let mut last: Vec<Option<Vec<f64>>> = vec![None; pubs.len()];
        let mut link: Option<Accepted> = None;
        let mut last_rx = 0;
        let mut last_refresh = 0;
        while !self.stop.load(Ordering::Relaxed) {
            let now = mono_ns();
            if now - last_refresh > REFRESH_NS {
                last_refresh = now;
                pubs.iter().for_each(EdgePublisher::refresh);
            }
            let Some(l) = link.as_mut() else {
                match links.recv_timeout(READ_TICK) {
                    Ok(a) => {
                        link = Some(a);
                        last_rx = mono_ns();
                    }
                    Err(RecvTimeoutError::Timeout) => {}
                    Err(RecvTimeoutError::Disconnected) => return,
                }
                continue;
            };
            // The peer may have reconnected before this side noticed the old link die.
            match links.try_recv() {
                Ok(newer) => {
                    tracing::info!(peer = %self.peer.name, "link from {} replaced by a new connection from {}", self.peer.name, newer.from);
                    *l = newer;
                    last_rx = mono_ns();
                    continue;
                }
                Err(TryRecvError::Empty | TryRecvError::Disconnected) => {}
            }
            let down = match l.reader.next(&mut *l.conn) {
                Ok(Message::Sample {
                    edge,
                    seq: _,
                    age_ns,
                    flags,
                    values,
                }) => {
                    last_rx = mono_ns();
                    match (
                        pubs.get_mut(edge as usize),
                        self.dir.edges.get(edge as usize),
                    ) {
                        (Some(p), Some(e)) if values.len() == e.width => {
                            let stamp = last_rx.saturating_sub(age_ns).max(1);
                            if let Err(err) = p.send_flagged(&values, stamp, flags) {
                                tracing::warn!("{err}");
                            }
                            self.stats.samples.fetch_add(1, Ordering::Relaxed);
                            last[edge as usize] = Some(values.into_owned());
                            None
                        }
                        (Some(_), Some(e)) => Some(format!(
                            "sample of edge {}.{} has {} elements, expected {}",
                            e.module,
                            e.kind,
                            values.len(),
                            e.width
                        )),
                        _ => Some(format!(
                            "sample for edge index {edge}, but only {} edge(s) cross",
                            pubs.len()
                        )),
                    }
                }
                Ok(Message::Heartbeat) => {
                    last_rx = mono_ns();
                    None
                }
                Ok(m) => Some(format!("unexpected {} frame", m.kind())),
                Err(ReadError::Timeout) if mono_ns() - last_rx > SILENCE_NS => {
                    Some(format!("silent for {} ms", SILENCE_NS / 1_000_000))
                }
                Err(ReadError::Timeout) => None,
                Err(e) => Some(e.to_string()),
            };
            if let Some(why) = down {
                link = None;
                let n = self.mark_stale(&mut pubs, &last);
                tracing::warn!(peer = %self.peer.name, "link from {} down: {why}; {n} edge(s) marked stale", self.peer.name);
            }
        }
        self.mark_stale(&mut pubs, &last);
    }

    /// Republishes every known value with the stale flag; returns how many edges it marked.
    fn mark_stale(&self, pubs: &mut [EdgePublisher], last: &[Option<Vec<f64>>]) -> usize {
        let now = mono_ns();
        let mut n = 0;
        for (p, v) in pubs.iter_mut().zip(last) {
            if let Some(v) = v {
                if let Err(e) = p.send_flagged(v, now, EdgeHeader::STALE) {
                    tracing::warn!("{e}");
                }
                n += 1;
            }
        }
        n
    }
}
