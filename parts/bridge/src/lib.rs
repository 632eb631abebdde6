//! The TCP bridge between hosts: parts on several machines exchange edges and blackboards as if
//! they were local.
//!
//! Parts of one host talk over iceoryx2; a part whose consumer is on another host just
//! publishes, as it does for any consumer in another part. One bridge process per host carries
//! what crosses hosts:
//!
//! - [`plan`] derives from the config which edges and blackboards cross from which host to
//!   which ([`BridgePlan`], one [`Direction`](plan::Direction) per host pair). Both bridges of a
//!   pair derive the same lists, so a sample names its edge by index, and each side names
//!   iceoryx2 services under its *own* prefix.
//! - [`peer`]: one thread per peer host carries both directions of the pair.
//! - [`dial`]: for each peer that consumes our edges or blackboards, a connector thread dials
//!   the peer's bridge with backoff; the peer thread's [`Outgoing`](dial::Outgoing) side
//!   subscribes to them and forwards the newest sample per edge and the newest version per
//!   blackboard (latest-value: older ones are dropped, nothing queues).
//! - [`listen`]: the host's listener authenticates diallers and hands each link to its peer
//!   thread, whose [`Incoming`](listen::Incoming) side publishes the samples locally,
//!   restamped on this host's clock, writes blackboard versions into this host's copy of each
//!   blackboard, and republishes the last edge values flagged stale the moment a link drops.
//! - [`admin`] lists this host's parts for the peers and serves the peers' listings to
//!   `mca admin ls` under the part name `bridge`; [`relay`] carries other admin calls
//!   (`show`, `set`, `stats`) to the parts of another host and runs the peers' calls here.
//! - [`frame`] is the wire format (magic, version, length, bincode 2 with fixed-width integers),
//!   [`link`] reads frames off a stream, [`tls`] does mutual TLS with rustls and makes
//!   certificates.
//!
//! [`run`] starts all of that for one host and returns when the stop flag is set.

// Tests may unwrap; the library itself never does on input from sockets or files.
#![cfg_attr(test, allow(clippy::unwrap_used))]

pub mod admin;
pub mod dial;
pub mod frame;
pub mod link;
pub mod listen;
pub mod peer;
pub mod plan;
pub mod relay;
pub mod tls;

use std::net::TcpListener;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, mpsc};
use std::time::Duration;

use mca_runtime::Transport;

pub use plan::{BridgePlan, needs_bridge, plan};

/// Connect, handshake and write timeout towards a peer.
pub const PEER_TIMEOUT: Duration = Duration::from_secs(2);
/// How often iceoryx2 ports look for new counterparts (as the part runtime does).
pub(crate) const REFRESH_NS: u64 = 100_000_000;

/// Counters of one link direction, read by the command when it stops.
#[derive(Debug, Default)]
pub struct LinkStats {
    pub connects: AtomicU64,
    pub samples: AtomicU64,
    pub bytes: AtomicU64,
}

/// Why a bridge could not start.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    /// The listen address could not be bound.
    #[error("cannot listen on {addr}: {detail}")]
    Bind { addr: String, detail: String },
    /// The TLS files could not be loaded.
    #[error(transparent)]
    Tls(#[from] tls::TlsError),
    /// iceoryx2 could not be set up.
    #[error(transparent)]
    Transport(#[from] mca_runtime::TransportError),
    /// A thread could not start or set up its ports.
    #[error("bridge thread '{thread}': {detail}")]
    Thread { thread: String, detail: String },
}

/// What a stopped bridge did, per peer.
#[derive(Debug)]
pub struct BridgeReport {
    /// (peer, connects, samples sent, bytes sent)
    pub sent: Vec<(String, u64, u64, u64)>,
    /// (peer, samples received)
    pub received: Vec<(String, u64)>,
}

/// Runs `plan`'s bridge under the iceoryx2 prefix `prefix` until `stop` is set. `on_ready` runs
/// once every port exists and the listener is bound.
pub fn run(
    plan: &BridgePlan,
    prefix: &str,
    stop: Arc<AtomicBool>,
    on_ready: impl FnOnce(),
) -> Result<BridgeReport, BridgeError> {
    let transport = Transport::new(prefix)?;
    let tls = plan
        .host
        .tls
        .as_ref()
        .map(tls::TlsContext::load)
        .transpose()?;
    let me = plan.host.name.clone();
    let listings = Arc::new(admin::Listings::default());
    let (ready_tx, ready_rx) = mpsc::channel();
    let mut threads = Vec::new();
    let spawn = |name: String, f: Box<dyn FnOnce() + Send>| {
        std::thread::Builder::new()
            .name(name.clone())
            .spawn(f)
            .map_err(|e| BridgeError::Thread {
                thread: name,
                detail: e.to_string(),
            })
    };

    // One link thread per peer host, carrying both directions of the pair (see `peer`).
    let mut peers: Vec<String> = plan
        .incoming
        .iter()
        .chain(&plan.outgoing)
        .map(|(h, _)| h.name.clone())
        .collect();
    peers.sort();
    peers.dedup();
    let (relay, relay_jobs) = relay::Relay::new(&me, &peers);
    let mut slots = Vec::new();
    let mut received = Vec::new();
    let mut sent = Vec::new();
    for name in &peers {
        let incoming = plan.incoming.iter().find(|(h, _)| &h.name == name);
        let outgoing = plan.outgoing.iter().find(|(h, _)| &h.name == name);
        let incoming = incoming.map(|(peer, dir)| {
            let (tx, rx) = mpsc::channel();
            slots.push(listen::PeerSlot {
                host: peer.clone(),
                layout: dir.layout(),
                tx,
            });
            let stats = Arc::new(LinkStats::default());
            received.push((peer.name.clone(), stats.clone()));
            (dir.clone(), stats, rx)
        });
        let outgoing = match outgoing {
            Some((peer, dir)) => {
                let stats = Arc::new(LinkStats::default());
                sent.push((peer.name.clone(), stats.clone()));
                let (up_tx, up_rx) = mpsc::channel();
                let (lost_tx, lost_rx) = mpsc::channel();
                let d = dial::Dialler {
                    system: plan.system.clone(),
                    me: me.clone(),
                    peer: peer.clone(),
                    layout: dir.layout(),
                    tls: tls.clone(),
                    stop: stop.clone(),
                    stats: stats.clone(),
                };
                Some((
                    dir.clone(),
                    stats,
                    peer::Dialled {
                        up: up_rx,
                        lost: lost_tx,
                        connector: Some(peer::Connector {
                            dialler: d,
                            up: up_tx,
                            lost: lost_rx,
                        }),
                    },
                ))
            }
            None => None,
        };
        let link = peer::PeerLink {
            me: me.clone(),
            peer: name.clone(),
            system: plan.system.clone(),
            prefix: prefix.to_string(),
            transport: transport.clone(),
            stop: stop.clone(),
            listings: listings.clone(),
            relay: relay.clone(),
            hot_ns: u64::try_from(plan.host.hot.as_nanos()).unwrap_or(u64::MAX),
            outgoing,
            incoming,
        };
        let ready = ready_tx.clone();
        threads.push(spawn(
            format!("peer-{name}"),
            Box::new(move || link.run(ready)),
        )?);
    }
    if !plan.incoming.is_empty() {
        let listener = TcpListener::bind(&plan.host.listen).map_err(|e| BridgeError::Bind {
            addr: plan.host.listen.clone(),
            detail: e.to_string(),
        })?;
        // Non-blocking so the accept loop sees the stop flag.
        listener
            .set_nonblocking(true)
            .map_err(|e| BridgeError::Bind {
                addr: plan.host.listen.clone(),
                detail: e.to_string(),
            })?;
        let (system, me, slots, tls, stop) = (
            plan.system.clone(),
            me.clone(),
            Arc::new(slots),
            tls.clone(),
            stop.clone(),
        );
        threads.push(spawn(
            "accept".into(),
            Box::new(move || listen::accept_loop(listener, system, me, slots, tls, stop)),
        )?);
    }
    if !peers.is_empty() {
        let (p, listings, s) = (prefix.to_string(), listings.clone(), stop.clone());
        threads.push(spawn(
            "admin-list".into(),
            Box::new(move || admin::list_loop(p, listings, s)),
        )?);
        let (p, relay, s) = (prefix.to_string(), relay.clone(), stop.clone());
        threads.push(spawn(
            "admin-relay".into(),
            Box::new(move || relay::serve_loop(p, relay, relay_jobs, s)),
        )?);
    }
    let served = admin::Served {
        system: plan.system.clone(),
        host: me.clone(),
        started_ns: mca_runtime::clock::mono_ns(),
        listings,
        relay,
    };
    let (t, stop2) = (transport.clone(), stop.clone());
    threads.push(spawn(
        "admin".into(),
        Box::new(move || admin::serve_loop(served, t, stop2)),
    )?);
    drop(ready_tx);
    let mut failed = None;
    for _ in 0..peers.len() {
        match ready_rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => {
                failed.get_or_insert(e);
            }
            Err(_) => {
                failed.get_or_insert_with(|| "a thread ended before it was ready".into());
                break;
            }
        }
    }
    if failed.is_some() {
        stop.store(true, Ordering::SeqCst);
    } else {
        on_ready();
    }
    for t in threads {
        let _ = t.join();
    }
    if let Some(detail) = failed {
        return Err(BridgeError::Thread {
            thread: "ports".into(),
            detail,
        });
    }
    let load = |s: &AtomicU64| s.load(Ordering::Relaxed);
    Ok(BridgeReport {
        sent: sent
            .iter()
            .map(|(p, s)| {
                (
                    p.clone(),
                    load(&s.connects),
                    load(&s.samples),
                    load(&s.bytes),
                )
            })
            .collect(),
        received: received
            .iter()
            .map(|(p, s)| (p.clone(), load(&s.samples)))
            .collect(),
    })
}
