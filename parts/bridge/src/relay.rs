//! Admin calls between hosts: `mca admin show`, `set`, `stats` (and the GUI) on one host reach
//! the parts of another through the two hosts' bridges.
//!
//! An admin client sends `AdminRequest::Remote { host, part, request }` to its host's bridge
//! (part `bridge`). The bridge's admin thread hands it to the [`Relay`] ([`Relay::call`]), which
//! queues an `AdminCall` frame for that peer's link thread and waits for the `AdminReply` with
//! the same id. The link thread sends queued frames over whichever connection to the peer is up
//! (the one it dialled or the one the peer dialled) and passes the `AdminCall` and `AdminReply`
//! frames that arrive back to the relay. A call from a peer is run by the relay's own threads
//! ([`serve_loop`], one worker per part asked) against the part on this host, so a slow part
//! never holds up a link, nor the calls to the host's other parts; its answer goes back as an
//! `AdminReply`, verbatim.
//!
//! The peer is a bridge of the same system that authenticated when it connected (mutual TLS
//! off loopback), so its calls are served as a local admin client's would be. A `Remote`
//! request inside a remote one is refused: one hop only, no loops between hosts.

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender, SyncSender, TryRecvError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use mca_runtime::Transport;
use mca_runtime::admin::{AdminRequest, AdminResponse};
use mca_runtime::admin_transport::AdminClient;

use crate::frame::Message;

/// How long the serving side waits for its own part (what a local admin client waits).
pub const PART_TIMEOUT: Duration = Duration::from_millis(1500);
/// How long a caller's bridge waits for the other host's answer: the part's time plus the link's
/// (a connection read back for answers only every few milliseconds, a queue of other calls).
pub const CALL_TIMEOUT: Duration = Duration::from_millis(2200);
/// Frames waiting for a link, per peer; a call beyond that is refused rather than queued.
const MAX_QUEUED: usize = 64;

/// A peer's call waiting to be run on this host.
#[derive(Debug)]
pub struct Job {
    pub peer: String,
    pub id: u64,
    pub part: String,
    pub request: String,
}

type Answer = Result<String, String>;

/// One of our calls on its way to another host.
pub struct Call {
    pub host: String,
    pub part: String,
    id: u64,
    rx: Receiver<Answer>,
    timeout: Duration,
    deadline: Instant,
}

#[derive(Default)]
struct Queue {
    /// Frames for the peer's link thread to send: our calls and our answers to its calls.
    outbox: VecDeque<Message<'static>>,
    /// Our calls waiting for their answers, by id.
    waiting: HashMap<u64, SyncSender<Answer>>,
}

#[derive(Default)]
struct Peer {
    queue: Mutex<Queue>,
    /// How many of our calls wait: while any does, the link thread reads its dialled connection
    /// for answers every round, not only every 100 ms.
    awaiting: AtomicUsize,
}

/// Admin calls in flight between this host and its peers, shared by the bridge's admin thread,
/// the link threads and the relay's serving thread.
pub struct Relay {
    me: String,
    peers: BTreeMap<String, Peer>,
    next_id: AtomicU64,
    jobs: Sender<Job>,
}

impl Relay {
    /// A relay for host `me` and its `peers`; the receiver takes the peers' calls, for
    /// [`serve_loop`].
    pub fn new(me: &str, peers: &[String]) -> (Arc<Relay>, Receiver<Job>) {
        let (jobs, rx) = mpsc::channel();
        let relay = Relay {
            me: me.to_string(),
            peers: peers.iter().map(|p| (p.clone(), Peer::default())).collect(),
            next_id: AtomicU64::new(1),
            jobs,
        };
        (Arc::new(relay), rx)
    }

    /// Sends `request` to `part` on `host` and waits for its answer (an `AdminResponse` as
    /// JSON), or says why there is none.
    pub fn call(&self, host: &str, part: &str, request: &AdminRequest) -> Answer {
        self.call_within(host, part, request, CALL_TIMEOUT)
    }

    fn call_within(
        &self,
        host: &str,
        part: &str,
        request: &AdminRequest,
        timeout: Duration,
    ) -> Answer {
        let call = self.start_within(host, part, request, timeout)?;
        match call.rx.recv_timeout(timeout) {
            Ok(answer) => answer,
            Err(_) => self.timed_out(&call),
        }
    }

    /// Sends `request` to `part` on `host`; [`Relay::poll`] gives the answer once it is there.
    /// The bridge's admin thread works this way, so that it answers `ls` and other calls while
    /// one waits for a slow host.
    pub fn start(&self, host: &str, part: &str, request: &AdminRequest) -> Result<Call, String> {
        self.start_within(host, part, request, CALL_TIMEOUT)
    }

    fn start_within(
        &self,
        host: &str,
        part: &str,
        request: &AdminRequest,
        timeout: Duration,
    ) -> Result<Call, String> {
        let Some(peer) = self.peers.get(host) else {
            let known: Vec<&str> = self.peers.keys().map(String::as_str).collect();
            return Err(format!(
                "host '{}' has no bridge link to host '{host}' (it runs no parts in this \
                 config; linked: {})",
                self.me,
                if known.is_empty() {
                    "none".to_string()
                } else {
                    known.join(", ")
                }
            ));
        };
        if matches!(request, AdminRequest::Remote { .. }) {
            return Err("a remote request cannot carry another one".into());
        }
        let request = serde_json::to_string(request).map_err(|e| e.to_string())?;
        let id = self.next_id.fetch_add(1, Ordering::Relaxed);
        let (tx, rx) = mpsc::sync_channel(1);
        let mut q = peer
            .queue
            .lock()
            .map_err(|_| "relay poisoned".to_string())?;
        if q.outbox.len() >= MAX_QUEUED {
            return Err(format!(
                "{MAX_QUEUED} frames already wait for the link to host '{host}'"
            ));
        }
        q.outbox.push_back(Message::AdminCall {
            id,
            part: part.to_string(),
            request,
        });
        q.waiting.insert(id, tx);
        peer.awaiting.fetch_add(1, Ordering::Relaxed);
        Ok(Call {
            host: host.to_string(),
            part: part.to_string(),
            id,
            rx,
            timeout,
            deadline: Instant::now() + timeout,
        })
    }

    /// The answer to `call` once it has come, or why there is none once its time is up;
    /// `None` while it may still come.
    pub fn poll(&self, call: &Call) -> Option<Answer> {
        match call.rx.try_recv() {
            Ok(answer) => Some(answer),
            Err(TryRecvError::Empty) if Instant::now() < call.deadline => None,
            Err(_) => Some(self.timed_out(call)),
        }
    }

    fn timed_out(&self, call: &Call) -> Answer {
        // Whoever takes the entry out counts it off; an answer racing the timeout is lost.
        if let Some(peer) = self.peers.get(&call.host) {
            self.take_waiting(peer, call.id);
        }
        Err(format!(
            "no answer from part '{}' on host '{}' within {} ms",
            call.part,
            call.host,
            call.timeout.as_millis()
        ))
    }

    fn take_waiting(&self, peer: &Peer, id: u64) -> Option<SyncSender<Answer>> {
        let tx = peer.queue.lock().ok()?.waiting.remove(&id)?;
        peer.awaiting.fetch_sub(1, Ordering::Relaxed);
        Some(tx)
    }

    /// The next frame for `peer`'s link thread to send. Never waits: the thread that holds the
    /// lock may be off its core, and the frame can go next round.
    pub fn next_frame(&self, peer: &str) -> Option<Message<'static>> {
        self.peers
            .get(peer)?
            .queue
            .try_lock()
            .ok()?
            .outbox
            .pop_front()
    }

    /// A frame from [`Relay::next_frame`] could not be sent: a call fails at once with `why`, an
    /// answer is lost (the caller on the other host times out).
    pub fn undeliverable(&self, peer: &str, frame: &Message<'_>, why: &str) {
        match (frame, self.peers.get(peer)) {
            (Message::AdminCall { id, .. }, Some(p)) => {
                if let Some(tx) = self.take_waiting(p, *id) {
                    let _ = tx.try_send(Err(format!("link to host '{peer}': {why}")));
                }
            }
            _ => tracing::debug!(peer, "admin answer to {peer} lost: {why}"),
        }
    }

    /// Whether any of our calls to `peer` waits for its answer.
    pub fn awaiting(&self, peer: &str) -> bool {
        self.peers
            .get(peer)
            .is_some_and(|p| p.awaiting.load(Ordering::Relaxed) > 0)
    }

    /// Takes an `AdminCall` or `AdminReply` frame from `peer`; false for any other kind, which
    /// the caller handles. An answer nobody waits for (its call timed out) is dropped.
    pub fn received(&self, peer: &str, frame: &Message<'_>) -> bool {
        match frame {
            Message::AdminCall { id, part, request } => {
                let job = Job {
                    peer: peer.to_string(),
                    id: *id,
                    part: part.clone(),
                    request: request.clone(),
                };
                if self.jobs.send(job).is_err() {
                    tracing::debug!(peer, "admin call from {peer} dropped: relay stopped");
                }
                true
            }
            Message::AdminReply { id, reply } => {
                match self.peers.get(peer).and_then(|p| self.take_waiting(p, *id)) {
                    Some(tx) => {
                        let _ = tx.try_send(Ok(reply.clone()));
                    }
                    None => tracing::debug!(peer, "late or unknown admin answer {id} from {peer}"),
                }
                true
            }
            _ => false,
        }
    }

    /// Queues this host's answer to `peer`'s call `id`.
    fn answer(&self, peer: &str, id: u64, reply: String) {
        let Some(p) = self.peers.get(peer) else {
            return;
        };
        match p.queue.lock() {
            Ok(mut q) if q.outbox.len() < MAX_QUEUED => {
                q.outbox.push_back(Message::AdminReply { id, reply });
            }
            _ => tracing::warn!(
                peer,
                "admin answer to {peer} dropped: its link is backed up"
            ),
        }
    }
}

/// Workers of [`serve_loop`], one per part asked; calls to parts beyond this many share one
/// more worker. The part names come from the peer, so their number must be bounded.
const MAX_PART_WORKERS: usize = 16;

/// Runs the peers' calls against this host's parts (under `prefix`) until `stop` is set. Each
/// part asked gets its own worker thread with its own admin client: a stopped or slow part holds
/// up the calls to itself (each waits up to [`PART_TIMEOUT`]), not those to the host's other
/// parts.
pub fn serve_loop(prefix: String, relay: Arc<Relay>, jobs: Receiver<Job>, stop: Arc<AtomicBool>) {
    let mut workers: Vec<(String, Sender<Job>, std::thread::JoinHandle<()>)> = Vec::new();
    let mut overflow: Option<(Sender<Job>, std::thread::JoinHandle<()>)> = None;
    // Threads are named by number: a part name from the peer may hold anything.
    let spawn = |n: usize| -> Option<(Sender<Job>, std::thread::JoinHandle<()>)> {
        let (tx, rx) = mpsc::channel();
        let (prefix, relay) = (prefix.clone(), relay.clone());
        std::thread::Builder::new()
            .name(format!("relay-{n}"))
            .spawn(move || serve_part(&prefix, &relay, &rx))
            .map_err(|e| tracing::warn!("no worker for admin calls from other hosts: {e}"))
            .ok()
            .map(|h| (tx, h))
    };
    while !stop.load(Ordering::Relaxed) {
        match jobs.recv_timeout(Duration::from_millis(50)) {
            Ok(job) => {
                let known = workers.iter().position(|(part, ..)| *part == job.part);
                let worker = match known {
                    Some(i) => workers.get(i).map(|(_, tx, _)| tx),
                    None if workers.len() < MAX_PART_WORKERS => match spawn(workers.len()) {
                        Some((tx, h)) => {
                            workers.push((job.part.clone(), tx, h));
                            workers.last().map(|(_, tx, _)| tx)
                        }
                        None => None,
                    },
                    None => {
                        if overflow.is_none() {
                            overflow = spawn(MAX_PART_WORKERS);
                        }
                        overflow.as_ref().map(|(tx, _)| tx)
                    }
                };
                let unsent = match worker {
                    Some(tx) => tx.send(job).err().map(|mpsc::SendError(job)| job),
                    None => Some(job),
                };
                if let Some(job) = unsent {
                    let reply = run_job(&relay.me, &job, |_, _| Err("no worker to ask it".into()));
                    relay.answer(&job.peer, job.id, reply);
                }
            }
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => break,
        }
    }
    // Closing the channels ends the workers once their current call is answered.
    let handles: Vec<_> = workers
        .into_iter()
        .map(|(_, _, h)| h)
        .chain(overflow.map(|(_, h)| h))
        .collect();
    for h in handles {
        let _ = h.join();
    }
}

/// One worker of [`serve_loop`]: runs the calls it is given, one after another.
fn serve_part(prefix: &str, relay: &Relay, jobs: &Receiver<Job>) {
    let client = Transport::new(prefix)
        .map_err(|e| e.to_string())
        .and_then(|t| AdminClient::new(&t).map_err(|e| e.to_string()));
    if let Err(e) = &client {
        tracing::warn!("admin calls from other hosts cannot be served: {e}");
    }
    while let Ok(job) = jobs.recv() {
        let reply = run_job(&relay.me, &job, |part, bytes| match &client {
            Ok(c) => c.call(part, bytes, PART_TIMEOUT).map_err(|e| e.to_string()),
            Err(e) => Err(format!("this host's bridge has no admin client: {e}")),
        });
        relay.answer(&job.peer, job.id, reply);
    }
}

/// A peer's call as this host answers it: the part's answer verbatim, or an `AdminResponse`
/// saying why there is none.
fn run_job(
    me: &str,
    job: &Job,
    call: impl FnOnce(&str, &[u8]) -> Result<Vec<u8>, String>,
) -> String {
    let refuse = |why: String| {
        serde_json::to_string(&AdminResponse {
            ok: false,
            error: Some(why),
            data: serde_json::Value::Null,
        })
        .unwrap_or_default()
    };
    match serde_json::from_str::<AdminRequest>(&job.request) {
        Err(e) => refuse(format!("bad admin request from host '{}': {e}", job.peer)),
        Ok(AdminRequest::Remote { .. }) => {
            refuse("a remote request cannot carry another one".into())
        }
        Ok(_) => match call(&job.part, job.request.as_bytes()) {
            Ok(bytes) => match String::from_utf8(bytes) {
                Ok(s) => s,
                Err(_) => refuse(format!(
                    "part '{}' answered with bytes that are not text",
                    job.part
                )),
            },
            Err(e) => refuse(format!("part '{}' on host '{me}': {e}", job.part)),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stats() -> AdminRequest {
        AdminRequest::Stats
    }

    #[test]
    fn a_call_goes_out_as_a_frame_and_its_answer_comes_back() {
        let (relay, _jobs) = Relay::new("ops", &["robot".into()]);
        let r = relay.clone();
        let caller = std::thread::spawn(move || r.call("robot", "plant", &stats()));
        let frame = loop {
            if let Some(f) = relay.next_frame("robot") {
                break f;
            }
            std::thread::sleep(Duration::from_millis(1));
        };
        let Message::AdminCall { id, part, request } = &frame else {
            panic!("{frame:?}");
        };
        assert_eq!(part, "plant");
        assert!(matches!(
            serde_json::from_str::<AdminRequest>(request),
            Ok(AdminRequest::Stats)
        ));
        assert!(relay.awaiting("robot"));
        assert!(!relay.awaiting("ops"));
        // An answer to another id is not this call's.
        assert!(relay.received(
            "robot",
            &Message::AdminReply {
                id: id + 100,
                reply: "wrong".into()
            }
        ));
        assert!(relay.received(
            "robot",
            &Message::AdminReply {
                id: *id,
                reply: r#"{"ok":true}"#.into()
            }
        ));
        assert_eq!(caller.join().unwrap(), Ok(r#"{"ok":true}"#.to_string()));
        assert!(!relay.awaiting("robot"));
        assert!(!relay.received("robot", &Message::Heartbeat));
    }

    #[test]
    fn calls_fail_clearly_without_a_link_or_an_answer() {
        let (relay, _jobs) = Relay::new("ops", &["robot".into()]);
        let e = relay.call("lab", "x", &stats()).unwrap_err();
        assert!(
            e.contains("no bridge link to host 'lab'") && e.contains("robot"),
            "{e}"
        );
        let nested = AdminRequest::Remote {
            host: "robot".into(),
            part: "plant".into(),
            request: Box::new(stats()),
        };
        assert!(relay.call("robot", "plant", &nested).is_err());
        let e = relay
            .call_within("robot", "plant", &stats(), Duration::from_millis(20))
            .unwrap_err();
        assert!(
            e.contains("no answer from part 'plant' on host 'robot'"),
            "{e}"
        );
        assert!(!relay.awaiting("robot"), "a timed-out call is counted off");
        // Its frame was never taken; a link that cannot send it fails the next call at once.
        let r = relay.clone();
        let caller = std::thread::spawn(move || r.call("robot", "plant", &stats()));
        let mut frames = Vec::new();
        while frames.len() < 2 {
            frames.extend(relay.next_frame("robot"));
            std::thread::sleep(Duration::from_millis(1));
        }
        relay.undeliverable("robot", &frames[1], "no connection up");
        let e = caller.join().unwrap().unwrap_err();
        assert!(e.contains("no connection up"), "{e}");
    }

    #[test]
    fn a_peers_call_is_run_here_and_answered_verbatim() {
        let (relay, jobs) = Relay::new("robot", &["ops".into()]);
        let call = Message::AdminCall {
            id: 7,
            part: "plant".into(),
            request: r#"{"op":"stats"}"#.into(),
        };
        assert!(relay.received("ops", &call));
        let job = jobs.try_recv().unwrap();
        assert_eq!(
            (job.peer.as_str(), job.id, job.part.as_str()),
            ("ops", 7, "plant")
        );
        let reply = run_job("robot", &job, |part, bytes| {
            assert_eq!(part, "plant");
            assert_eq!(bytes, br#"{"op":"stats"}"#);
            Ok(br#"{"ok":true,"data":[1]}"#.to_vec())
        });
        assert_eq!(reply, r#"{"ok":true,"data":[1]}"#);
        relay.answer("ops", 7, reply);
        assert_eq!(
            relay.next_frame("ops"),
            Some(Message::AdminReply {
                id: 7,
                reply: r#"{"ok":true,"data":[1]}"#.into()
            })
        );
        // What the part cannot answer, and requests that must not run, come back as refusals.
        let refused = |request: &str| {
            let job = Job {
                peer: "ops".into(),
                id: 8,
                part: "plant".into(),
                request: request.into(),
            };
            let r = run_job("robot", &job, |_, _| Err("timed out".into()));
            serde_json::from_str::<AdminResponse>(&r).unwrap()
        };
        let r = refused(r#"{"op":"stats"}"#);
        assert!(
            !r.ok
                && r.error
                    .unwrap()
                    .contains("part 'plant' on host 'robot': timed out")
        );
        assert!(!refused("not json").ok);
        let nested = r#"{"op":"remote","host":"lab","part":"x","request":{"op":"info"}}"#;
        assert!(
            refused(nested)
                .error
                .unwrap()
                .contains("cannot carry another")
        );
    }

    #[test]
    fn a_stuck_part_holds_up_only_the_calls_to_itself() {
        use mca_runtime::admin_transport::AdminServer;
        let prefix = format!("mca-ut-relay-{}", std::process::id());
        let t = Transport::new(&prefix).expect("transport");
        let stop = Arc::new(AtomicBool::new(false));
        let release = Arc::new(AtomicBool::new(false));
        // Part "stuck" answers nothing until released; part "quick" answers at once.
        let part = |name: &'static str, gate: Option<Arc<AtomicBool>>| {
            let (t, stop) = (t.clone(), stop.clone());
            std::thread::spawn(move || {
                let server = AdminServer::new(&t, name).expect("server");
                while !stop.load(Ordering::Relaxed) {
                    if gate.as_ref().is_none_or(|g| g.load(Ordering::SeqCst)) {
                        server
                            .serve(|_| format!(r#"{{"ok":true,"data":"{name}"}}"#).into_bytes())
                            .expect("serve");
                    }
                    server.wait(Duration::from_millis(2));
                }
            })
        };
        let parts = [part("stuck", Some(release.clone())), part("quick", None)];
        let (relay, jobs) = Relay::new("robot", &["ops".into()]);
        let serving = {
            let (relay, stop) = (relay.clone(), stop.clone());
            std::thread::spawn(move || serve_loop(prefix, relay, jobs, stop))
        };
        for (id, part) in [(1, "stuck"), (2, "quick")] {
            let call = Message::AdminCall {
                id,
                part: part.into(),
                request: r#"{"op":"stats"}"#.into(),
            };
            assert!(relay.received("ops", &call));
        }
        let next_reply = |within: Duration| {
            let until = Instant::now() + within;
            while Instant::now() < until {
                if let Some(Message::AdminReply { id, reply }) = relay.next_frame("ops") {
                    return Some((id, reply.to_string()));
                }
                std::thread::sleep(Duration::from_millis(2));
            }
            None
        };
        let first = next_reply(Duration::from_secs(10));
        assert_eq!(
            first,
            Some((2, r#"{"ok":true,"data":"quick"}"#.to_string())),
            "the quick part answers first, while the stuck one is still asked"
        );
        release.store(true, Ordering::SeqCst);
        assert_eq!(
            next_reply(Duration::from_secs(10)),
            Some((1, r#"{"ok":true,"data":"stuck"}"#.to_string()))
        );
        stop.store(true, Ordering::Relaxed);
        serving.join().expect("serve loop");
        for p in parts {
            p.join().expect("part");
        }
        t.remove_idle_leftovers();
    }
}
