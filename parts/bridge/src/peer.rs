//! One thread per peer host carries both directions of the pair: it sends what the peer
//! consumes ([`Outgoing`], over the connection our connector dialled) and publishes what the
//! peer produces ([`Incoming`], over the connection the peer dialled and our listener
//! accepted).
//!
//! Why one thread, not one per direction: a ping-pong through two bridges would otherwise pass
//! six polling threads (two ends, two per bridge) on the way, and on a machine with fewer
//! cores than that each hop may wait for another poller's time slice. Both sockets are polled
//! without blocking; after any traffic the thread stays hot (polls, yielding in between) for
//! the host's `hot` time (2 ms unless the config says otherwise), then falls back to short
//! sleeps so an idle bridge does not burn a core.
//! (Blocking on the socket or an iceoryx2 event instead costs a thread wake-up per frame, tens of
//! microseconds here, against sub-microsecond iceoryx2 hops.)

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, Sender, TryRecvError};
use std::time::Duration;

use mca_runtime::Transport;
use mca_runtime::clock::mono_ns;

use crate::admin::Listings;
use crate::dial::{Dialler, Outgoing};
use crate::link::Conn;
use crate::listen::{Accepted, Incoming};
use crate::plan::Direction;
use crate::relay::Relay;
use crate::{LinkStats, REFRESH_NS};

const COLD_SLEEP: Duration = Duration::from_micros(100);
/// The idle sleep of a link that carries no edge or blackboard either way: admin calls, which
/// take tens of milliseconds end to end, do not need a 100 us reaction, and ten times fewer
/// wake-ups leave the cores to the parts.
const ADMIN_ONLY_SLEEP: Duration = Duration::from_millis(1);

/// The sending side's connections: where our connector hands them over, where to report one
/// lost, and the connector itself until the link thread starts it.
pub struct Dialled {
    pub up: Receiver<Box<dyn Conn>>,
    pub lost: Sender<String>,
    pub connector: Option<Connector>,
}

/// The connector thread's half of [`Dialled`]. The link thread starts it once its own ports
/// exist: a peer that accepted our connection would otherwise wait for frames while we are
/// still setting up, and call the link silent.
pub struct Connector {
    pub dialler: Dialler,
    pub up: Sender<Box<dyn Conn>>,
    pub lost: Receiver<String>,
}

impl Connector {
    fn spawn(self) -> Result<std::thread::JoinHandle<()>, String> {
        std::thread::Builder::new()
            .name(format!("dial-{}", self.dialler.peer.name))
            .spawn(move || self.dialler.connect_loop(self.up, self.lost))
            .map_err(|e| format!("cannot start the connector thread: {e}"))
    }
}

/// Everything the link thread of one peer needs.
pub struct PeerLink {
    pub me: String,
    pub peer: String,
    pub system: String,
    pub prefix: String,
    pub transport: Transport,
    pub stop: Arc<AtomicBool>,
    pub listings: Arc<Listings>,
    /// Admin calls to and from the peer's host.
    pub relay: Arc<Relay>,
    /// How long the thread keeps polling hot after the last frame in either direction (ns).
    pub hot_ns: u64,
    /// What we send the peer, if anything.
    pub outgoing: Option<(Direction, Arc<LinkStats>, Dialled)>,
    /// What the peer sends us, if anything, and the links the listener accepted from it.
    pub incoming: Option<(Direction, Arc<LinkStats>, Receiver<Accepted>)>,
}

impl PeerLink {
    /// Runs until the stop flag is set. Port setup errors are returned at once through `ready`.
    pub fn run(mut self, ready: Sender<Result<(), String>>) {
        // A nap is 100 us; with the default 50 us timer slack it would end up to half as late
        // again, on every hop of a link that has cooled down.
        mca_runtime::clock::set_low_timer_slack();
        let made = (|| {
            let node = self
                .transport
                .node(&format!("bridge-{}-{}", self.me, self.peer))
                .map_err(|e| e.to_string())?;
            let out = match &self.outgoing {
                Some((dir, stats, _)) => Some(Outgoing::new(
                    &node,
                    dir,
                    &self.prefix,
                    &self.system,
                    stats.clone(),
                    self.listings.clone(),
                    self.relay.clone(),
                )?),
                None => None,
            };
            let mut inc = match &self.incoming {
                Some((dir, stats, _)) => Some(Incoming::new(
                    &node,
                    dir,
                    &self.prefix,
                    &self.system,
                    stats.clone(),
                    self.listings.clone(),
                    self.relay.clone(),
                )?),
                None => None,
            };
            // A peer we do not dial learns our parts from the link it dialled.
            if let Some(i) = inc.as_mut() {
                i.answer_listing = out.is_none();
            }
            Ok::<_, String>((node, out, inc))
        })();
        let (_node, mut out, mut inc) = match made {
            Ok(x) => x,
            Err(e) => {
                let _ = ready.send(Err(e));
                return;
            }
        };
        let connector = self
            .outgoing
            .as_mut()
            .and_then(|(_, _, d)| d.connector.take());
        let connector = match connector.map(Connector::spawn) {
            Some(Err(e)) => {
                let _ = ready.send(Err(e));
                return;
            }
            Some(Ok(h)) => Some(h),
            None => None,
        };
        let _ = ready.send(Ok(()));
        let admin_only = self.outgoing.as_ref().is_none_or(|(d, ..)| d.is_empty())
            && self.incoming.as_ref().is_none_or(|(d, ..)| d.is_empty());
        let cold_sleep = if admin_only {
            ADMIN_ONLY_SLEEP
        } else {
            COLD_SLEEP
        };
        let mut conn: Option<Box<dyn Conn>> = None;
        let mut link: Option<Accepted> = None;
        let mut last_traffic = 0;
        let mut last_refresh = 0;
        while !self.stop.load(Ordering::Relaxed) {
            let now = mono_ns();
            if now - last_refresh > REFRESH_NS {
                last_refresh = now;
                out.iter().for_each(Outgoing::refresh);
                inc.iter().for_each(Incoming::refresh);
            }
            if let (Some((dir, _, d)), Some(o)) = (&self.outgoing, out.as_mut())
                && let Ok(c) = d.up.try_recv()
            {
                tracing::info!(peer = %self.peer, "link to {} up: sending {} edge(s), {} blackboard(s)", self.peer, dir.edges.len(), dir.boards.len());
                o.reset();
                conn = Some(c);
            }
            if let (Some((_, _, links)), Some(i)) = (&self.incoming, inc.as_mut()) {
                match links.try_recv() {
                    Ok(a) => {
                        // The peer may have reconnected before this side noticed the old link die.
                        if link.is_some() {
                            tracing::info!(peer = %self.peer, "link from {} replaced by a new connection from {}", self.peer, a.from);
                        }
                        i.accepted(&a);
                        link = Some(a);
                    }
                    Err(TryRecvError::Empty | TryRecvError::Disconnected) => {}
                }
            }
            let mut traffic = false;
            let mut lost = None;
            if let (Some(o), Some(c)) = (out.as_mut(), conn.as_mut()) {
                match o.step(&mut **c) {
                    Ok(t) => traffic |= t,
                    Err(why) => lost = Some(why),
                }
            }
            // Admin calls and answers go over the connection we dialled, else the peer's.
            while lost.is_none()
                && let Some(frame) = self.relay.next_frame(&self.peer)
            {
                let sent = match (out.as_mut(), conn.as_mut(), inc.as_mut(), link.as_mut()) {
                    (Some(o), Some(c), _, _) => o
                        .send_admin(&mut **c, &frame)
                        .inspect_err(|e| lost = Some(e.clone())),
                    (_, _, Some(i), Some(l)) => i.send_back(l, &frame),
                    _ => Err(format!("no connection with {} is up", self.peer)),
                };
                if let Err(why) = sent {
                    self.relay.undeliverable(&self.peer, &frame, &why);
                }
            }
            if let Some(why) = lost {
                conn = None;
                // Its listing came over this link alone: list its parts unreachable.
                if self.incoming.is_none() {
                    self.listings.peer_down(&self.peer);
                }
                if let Some((_, _, d)) = &self.outgoing {
                    let _ = d.lost.send(why);
                }
            }
            if let (Some(i), Some(l)) = (inc.as_mut(), link.as_mut()) {
                match i.step(l) {
                    Ok(t) => traffic |= t,
                    Err(why) => {
                        link = None;
                        let n = i.down();
                        tracing::warn!(peer = %self.peer, "link from {} down: {why}; {n} edge(s) marked stale", self.peer);
                    }
                }
            }
            if traffic {
                last_traffic = mono_ns();
            }
            if mono_ns() - last_traffic < self.hot_ns {
                std::thread::yield_now();
            } else {
                std::thread::sleep(cold_sleep);
            }
        }
        if let Some(i) = inc.as_mut() {
            i.down();
        }
        if let Some(h) = connector {
            let _ = h.join();
        }
    }
}
