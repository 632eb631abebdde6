//! The sending half of a link: one thread per peer that consumes our edges. It subscribes to those
//! edges' local services, dials the peer's bridge (with backoff), and forwards the newest sample
//! of each edge. Latest-value: while a write blocks, newer samples overwrite older ones in the
//! one-sample iceoryx2 buffer, so a slow link drops samples instead of queueing them.

use std::borrow::Cow;
use std::net::{SocketAddr, TcpStream, ToSocketAddrs};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use mca_config::Host;
use mca_runtime::clock::mono_ns;
use mca_runtime::transport::{EdgeSubscriber, Transport};

use crate::frame::Message;
use crate::link::{Conn, FrameReader, ReadError, send};
use crate::plan::Direction;
use crate::tls::TlsContext;
use crate::{LinkStats, PEER_TIMEOUT, REFRESH_NS};

/// First reconnect delay; doubles per failure up to [`MAX_BACKOFF`].
const MIN_BACKOFF: Duration = Duration::from_millis(100);
const MAX_BACKOFF: Duration = Duration::from_secs(2);
/// A heartbeat goes out when nothing else did for this long.
const HEARTBEAT_NS: u64 = 200_000_000;
/// After the last sample, poll with `yield_now` this long before falling back to short sleeps:
/// a ping-pong stays on the fast path, an idle bridge does not burn a core.
const HOT_NS: u64 = 2_000_000;
const COLD_SLEEP: Duration = Duration::from_micros(100);

/// Everything the dialling thread needs.
pub struct Dialler {
    pub system: String,
    pub me: String,
    pub prefix: String,
    pub peer: Host,
    pub dir: Direction,
    pub tls: Option<TlsContext>,
    pub transport: Transport,
    pub stop: Arc<AtomicBool>,
    pub stats: Arc<LinkStats>,
}

enum Outcome {
    /// The link broke; reconnect after backoff.
    Lost(String),
    Stopped,
}

impl Dialler {
    /// Runs until the stop flag is set. Port setup errors are returned at once through `ready`.
    pub fn run(self, ready: std::sync::mpsc::Sender<Result<(), String>>) {
        let made = (|| {
            let node = self
                .transport
                .node(&format!("bridge-{}-to-{}", self.me, self.peer.name))?;
            let subs = self
                .dir
                .edges
                .iter()
                .map(|e| node.subscriber(&e.service(&self.prefix, &self.system)))
                .collect::<Result<Vec<_>, _>>()?;
            Ok::<_, mca_runtime::TransportError>((node, subs))
        })();
        let (_node, mut subs) = match made {
            Ok(x) => {
                let _ = ready.send(Ok(()));
                x
            }
            Err(e) => {
                let _ = ready.send(Err(e.to_string()));
                return;
            }
        };
        let mut backoff = MIN_BACKOFF;
        let mut last_error = String::new();
        while !self.stop.load(Ordering::Relaxed) {
            match self.connect() {
                Ok(mut conn) => {
                    tracing::info!(peer = %self.peer.name, "link to {} ({}) up: sending {} edge(s)", self.peer.name, self.peer.address, self.dir.edges.len());
                    self.stats.connects.fetch_add(1, Ordering::Relaxed);
                    backoff = MIN_BACKOFF;
                    last_error.clear();
                    match self.forward(&mut *conn, &mut subs) {
                        Outcome::Stopped => return,
                        Outcome::Lost(why) => {
                            tracing::warn!(peer = %self.peer.name, "link to {} lost: {why}; reconnecting", self.peer.name)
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
            layout: self.dir.layout(),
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

    /// Forwards new samples until the link breaks or the bridge stops.
    fn forward(&self, conn: &mut dyn Conn, subs: &mut [EdgeSubscriber]) -> Outcome {
        // u64::MAX: nothing sent on this link yet, so the current value of every edge goes out first.
        let mut sent_seq = vec![u64::MAX; subs.len()];
        let mut buf = Vec::with_capacity(1024);
        let mut last_write = mono_ns();
        let mut last_sample = last_write;
        let mut last_refresh = 0;
        loop {
            if self.stop.load(Ordering::Relaxed) {
                return Outcome::Stopped;
            }
            let mut any = false;
            for (i, s) in subs.iter_mut().enumerate() {
                if let Err(e) = s.poll() {
                    tracing::debug!("{e}");
                }
                // Hand the replaced sample back at once: only the newest is kept borrowed.
                s.release();
                let (Some(h), Some(values)) = (s.header(), s.values()) else {
                    continue;
                };
                if h.seq == sent_seq[i] {
                    continue;
                }
                sent_seq[i] = h.seq;
                let now = mono_ns();
                let msg = Message::Sample {
                    edge: i as u32,
                    seq: h.seq,
                    age_ns: now.saturating_sub(h.stamp_ns),
                    flags: h.flags,
                    values: Cow::Borrowed(values),
                };
                if let Err(e) = send(conn, &msg, &mut buf) {
                    return Outcome::Lost(e.to_string());
                }
                self.stats.samples.fetch_add(1, Ordering::Relaxed);
                self.stats
                    .bytes
                    .fetch_add(buf.len() as u64, Ordering::Relaxed);
                last_write = now;
                any = true;
            }
            let now = mono_ns();
            if any {
                last_sample = now;
            } else if now - last_write > HEARTBEAT_NS {
                if let Err(e) = send(conn, &Message::Heartbeat, &mut buf) {
                    return Outcome::Lost(e.to_string());
                }
                last_write = now;
            }
            if now - last_refresh > REFRESH_NS {
                last_refresh = now;
                subs.iter().for_each(EdgeSubscriber::refresh);
            }
            if !any {
                if now - last_sample < HOT_NS {
                    std::thread::yield_now();
                } else {
                    std::thread::sleep(COLD_SLEEP);
                }
            }
        }
    }
}
