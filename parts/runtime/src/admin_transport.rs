//! iceoryx2 request-response for introspection: every part serves `PREFIX/admin/PART`, the admin
//! tool is the client. Requests and responses are JSON bytes; the admin tool is not on any hot path.

use std::time::{Duration, Instant};

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::server::Server;
use iceoryx2::prelude::*;

use crate::transport::{Transport, TransportError};

type Bytes = [u8];

fn err(what: &'static str, service: &str, e: impl core::fmt::Debug) -> TransportError {
    TransportError::Setup {
        what,
        service: service.to_string(),
        detail: format!("{e:?}"),
    }
}

/// The admin service name of a part.
pub fn admin_service(prefix: &str, part: &str) -> String {
    format!("{prefix}/admin/{part}")
}

/// The node name the admin thread of a part uses; `mca admin ls` finds parts by it.
pub fn admin_node_name(part: &str) -> String {
    format!("{part}/admin")
}

const INITIAL: usize = 64 * 1024;

fn open(
    node: &Node<ipc::Service>,
    name: &str,
) -> Result<
    iceoryx2::service::port_factory::request_response::PortFactory<
        ipc::Service,
        Bytes,
        (),
        Bytes,
        (),
    >,
    TransportError,
> {
    let sn = ServiceName::new(name).map_err(|e| err("service name", name, e))?;
    node.service_builder(&sn)
        .request_response::<Bytes, Bytes>()
        .max_clients(16)
        // One request per part at a time, two while `call_first` sends again before the
        // first reached a server. iceoryx2 sizes every server's response segment and each
        // client's connection by these (defaults: 768 responses, 3.6 MB per connection, about
        // 20 ms to set up each); with them it is 192.
        .max_active_requests_per_client(2)
        .max_response_buffer_size(1)
        .max_borrowed_responses_per_pending_response(1)
        .open_or_create()
        .map_err(|e| err("request-response service", name, e))
}

/// The event a client rings after each request, so the part's admin thread sleeps until it is
/// asked. Polling for requests every 2 ms woke it 500 times a second, and each wake-up took a
/// core from the part's spinning threads: it was most of `mca bench edge`'s p99 (8 B: 1.65x
/// raw with it, 1.2x without).
fn open_wake(
    node: &Node<ipc::Service>,
    name: &str,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, TransportError> {
    let wake = format!("{name}/wake");
    let sn = ServiceName::new(&wake).map_err(|e| err("service name", &wake, e))?;
    node.service_builder(&sn)
        .event()
        // Every admin tool, GUI and bridge that talks to this part holds one notifier.
        .max_notifiers(64)
        .max_listeners(4)
        .open_or_create()
        .map_err(|e| err("event service", &wake, e))
}

/// How often the admin thread looks for requests when it has no wake-up event to wait on.
const POLL_WITHOUT_WAKE: Duration = Duration::from_millis(2);

type ActiveReq = iceoryx2::active_request::ActiveRequest<ipc::Service, Bytes, (), Bytes, ()>;

/// Looked at on every [`AdminServer::serve_deferred`] until it has the answer.
pub type Deferred = Box<dyn FnMut() -> Option<Vec<u8>>>;

/// What a request handler gives back: the answer, or a way to get it later (the bridge's
/// calls to another host), so one slow request does not hold up the others.
pub enum Reply {
    Now(Vec<u8>),
    Later(Deferred),
}

/// Answers admin requests of one part.
pub struct AdminServer {
    _node: Node<ipc::Service>,
    server: Server<ipc::Service, Bytes, (), Bytes, ()>,
    name: String,
    wake: Option<Listener<ipc::Service>>,
    /// Requests whose answers are not there yet.
    deferred: std::cell::RefCell<Vec<(ActiveReq, Deferred)>>,
}

impl AdminServer {
    pub fn new(t: &Transport, part: &str) -> Result<AdminServer, TransportError> {
        let node = t.raw_node(&admin_node_name(part))?;
        let name = admin_service(t.prefix(), part);
        let server = open(&node, &name)?
            .server_builder()
            .initial_max_slice_len(INITIAL)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            // One answer per request.
            .max_loaned_responses_per_request(1)
            .create()
            .map_err(|e| err("server", &name, e))?;
        // Without the event the part still answers, only by polling.
        let wake = match open_wake(&node, &name).and_then(|f| {
            f.listener_builder()
                .create()
                .map_err(|e| err("listener", &name, e))
        }) {
            Ok(l) => Some(l),
            Err(e) => {
                tracing::warn!("admin requests are polled: {e}");
                None
            }
        };
        Ok(AdminServer {
            _node: node,
            server,
            name,
            wake,
            deferred: Default::default(),
        })
    }

    /// Sleeps until a client rings or `timeout` passes (then the caller looks at its stop flag).
    pub fn wait(&self, timeout: Duration) {
        let woke = self
            .wake
            .as_ref()
            .is_some_and(|l| l.timed_wait(|_| {}, timeout).is_ok());
        if !woke {
            std::thread::sleep(POLL_WITHOUT_WAKE.min(timeout));
        }
    }

    /// Handles every waiting request with `handle`; returns how many were answered.
    pub fn serve(&self, mut handle: impl FnMut(&[u8]) -> Vec<u8>) -> Result<usize, TransportError> {
        self.serve_deferred(|req| Reply::Now(handle(req)))
    }

    /// As [`AdminServer::serve`], but `handle` may put an answer off: deferred answers that
    /// have arrived are sent first, then every waiting request is handled. Returns how many
    /// were answered.
    pub fn serve_deferred(
        &self,
        mut handle: impl FnMut(&[u8]) -> Reply,
    ) -> Result<usize, TransportError> {
        let mut n = 0;
        let mut first_err = None;
        let waiting = std::mem::take(&mut *self.deferred.borrow_mut());
        for (req, mut later) in waiting {
            match later() {
                Some(answer) => {
                    n += 1;
                    if let Err(e) = self.respond(req, &answer) {
                        first_err.get_or_insert(e);
                    }
                }
                None => self.deferred.borrow_mut().push((req, later)),
            }
        }
        if let Some(e) = first_err {
            return Err(e);
        }
        loop {
            let req = match self.server.receive() {
                Ok(Some(r)) => r,
                Ok(None) => return Ok(n),
                Err(e) => return Err(err("receive", &self.name, e)),
            };
            match handle(req.payload()) {
                Reply::Now(answer) => {
                    self.respond(req, &answer)?;
                    n += 1;
                }
                Reply::Later(later) => self.deferred.borrow_mut().push((req, later)),
            }
        }
    }

    /// How many requests wait for a deferred answer.
    pub fn deferred(&self) -> usize {
        self.deferred.borrow().len()
    }

    fn respond(&self, req: ActiveReq, answer: &[u8]) -> Result<(), TransportError> {
        let resp = req
            .loan_slice_uninit(answer.len())
            .map_err(|e| err("loan", &self.name, e))?;
        resp.write_from_slice(answer)
            .send()
            .map_err(|e| err("send", &self.name, e))?;
        Ok(())
    }
}

type ClientPort = iceoryx2::port::client::Client<ipc::Service, Bytes, (), Bytes, ()>;

/// The ports a client holds for one part: its request port and the bell of its admin thread.
struct PartPorts {
    client: ClientPort,
    wake: Option<Notifier<ipc::Service>>,
}
type PendingPort = iceoryx2::pending_response::PendingResponse<ipc::Service, Bytes, (), Bytes, ()>;

/// No request sent yet, or no server connected to it when it went out.
fn unheard(pending: &Option<PendingPort>) -> bool {
    pending
        .as_ref()
        .is_none_or(|p| p.number_of_server_connections() == 0)
}

/// Asks parts questions. Keeps one client port per part, so repeated calls (`watch`, `top`)
/// do not reconnect every time.
pub struct AdminClient {
    node: Node<ipc::Service>,
    prefix: String,
    clients: std::cell::RefCell<std::collections::HashMap<String, std::rc::Rc<PartPorts>>>,
}

impl AdminClient {
    pub fn new(t: &Transport) -> Result<AdminClient, TransportError> {
        let node = t.raw_node(&format!("admin-client-{}", std::process::id()))?;
        Ok(AdminClient {
            node,
            prefix: t.prefix().to_string(),
            clients: Default::default(),
        })
    }

    /// Sends `request` to `part` and waits up to `timeout` for the answer.
    pub fn call(
        &self,
        part: &str,
        request: &[u8],
        timeout: Duration,
    ) -> Result<Vec<u8>, TransportError> {
        let result = self
            .call_first(&[part.to_string()], request, timeout, |_| true)
            .map(|(_, answer)| answer);
        if result.is_err() {
            // A part that restarted has a new server: start over with a fresh client next time.
            self.clients.borrow_mut().remove(part);
        }
        result
    }

    /// Sends `request` to every part of `parts` at once and returns the first answer that
    /// `accept` takes, with the part that gave it: a part that is frozen or slow costs nothing
    /// while another answers, and one that refuses the request (a bridge asked for the graph)
    /// does not hide the others. With no accepted answer, the last refused one comes back (its
    /// error is the caller's to report), else a timeout.
    pub fn call_first(
        &self,
        parts: &[String],
        request: &[u8],
        timeout: Duration,
        accept: impl Fn(&[u8]) -> bool,
    ) -> Result<(String, Vec<u8>), TransportError> {
        let mut refused: Option<(String, Vec<u8>)> = None;
        let mut last = TransportError::Receive {
            service: admin_service(&self.prefix, "*"),
            detail: "no part to ask".into(),
        };
        let send = |ports: &PartPorts, name: &str| {
            let sent = ports
                .client
                .loan_slice_uninit(request.len())
                .map_err(|e| err("loan", name, e))
                .and_then(|r| {
                    r.write_from_slice(request)
                        .send()
                        .map_err(|e| err("send", name, e))
                })?;
            if let Some(w) = &ports.wake {
                let _ = w.notify();
            }
            Ok(sent)
        };
        let mut clients = Vec::new();
        for part in parts {
            let name = admin_service(&self.prefix, part);
            match self.client_of(part, &name, request.len()) {
                Ok(c) => clients.push((part, c, name)),
                Err(e) => last = e,
            }
        }
        // The timeout is the parts' time to answer: opening the ports above (a new process's
        // first call, slow on a loaded machine and in a debug build) does not count.
        let started = Instant::now();
        let mut waiting: Vec<_> = clients
            .into_iter()
            .map(|(part, c, name)| (part, c, None, name, started))
            .collect();
        while !waiting.is_empty() && started.elapsed() < timeout {
            let mut i = 0;
            while i < waiting.len() {
                let (part, client, pending, name, sent_at) = &mut waiting[i];
                // A fresh client's request reaches only servers already connected to it, so
                // send again (every 5 ms) until one is.
                if pending.is_none()
                    || (unheard(pending) && sent_at.elapsed() > Duration::from_millis(5))
                {
                    match send(client, name) {
                        Ok(p) => {
                            *pending = Some(p);
                            *sent_at = Instant::now();
                        }
                        Err(e) => {
                            last = e;
                            waiting.swap_remove(i);
                            continue;
                        }
                    }
                }
                match pending.as_ref().map(|p| p.receive()) {
                    Some(Ok(Some(r))) if accept(r.payload()) => {
                        return Ok(((*part).clone(), r.payload().to_vec()));
                    }
                    Some(Ok(Some(r))) => {
                        refused = Some(((*part).clone(), r.payload().to_vec()));
                        waiting.swap_remove(i);
                    }
                    Some(Err(e)) => {
                        last = err("receive", name, e);
                        waiting.swap_remove(i);
                    }
                    _ => i += 1,
                }
            }
            std::thread::sleep(Duration::from_micros(500));
        }
        for (part, ..) in &waiting {
            // As in `call`: a part that did not answer may have restarted; reconnect next time.
            self.clients.borrow_mut().remove(*part);
        }
        if let Some(r) = refused {
            return Ok(r);
        }
        match waiting.as_slice() {
            [] => {}
            [(_, _, pending, name, _)] => {
                last = TransportError::Receive {
                    service: name.clone(),
                    detail: if unheard(pending) {
                        "no server (part not running?)".into()
                    } else {
                        format!("no answer within {} ms", timeout.as_millis())
                    },
                };
            }
            _ => {
                last = TransportError::Receive {
                    service: admin_service(&self.prefix, "*"),
                    detail: format!(
                        "no answer from any of {} part(s) within {} ms",
                        waiting.len(),
                        timeout.as_millis()
                    ),
                };
            }
        }
        Err(last)
    }

    fn client_of(
        &self,
        part: &str,
        name: &str,
        len: usize,
    ) -> Result<std::rc::Rc<PartPorts>, TransportError> {
        if let Some(c) = self.clients.borrow().get(part) {
            return Ok(c.clone());
        }
        let c = open(&self.node, name)?
            .client_builder()
            .initial_max_slice_len(len.max(256))
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .create()
            .map_err(|e| err("client", name, e))?;
        // Without the bell the request is still answered, at the part's next look.
        let wake = open_wake(&self.node, name)
            .and_then(|f| {
                f.notifier_builder()
                    .create()
                    .map_err(|e| err("notifier", name, e))
            })
            .ok();
        let c = std::rc::Rc::new(PartPorts { client: c, wake });
        self.clients
            .borrow_mut()
            .insert(part.to_string(), c.clone());
        Ok(c)
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};

    use super::*;

    #[test]
    fn a_request_wakes_an_admin_thread_that_sleeps_long() {
        let prefix = format!("mca-ut-wake-{}", std::process::id());
        let t = Transport::new(&prefix).expect("transport");
        let stop = Arc::new(AtomicBool::new(false));
        let (t2, stop2) = (t.clone(), stop.clone());
        let server = std::thread::spawn(move || {
            let server = AdminServer::new(&t2, "p").expect("server");
            let mut answered = 0;
            while !stop2.load(Ordering::Relaxed) {
                answered += server
                    .serve(|req| req.iter().rev().copied().collect())
                    .expect("serve");
                // Far longer than the calls below wait: only the client's bell can wake it.
                server.wait(Duration::from_secs(60));
            }
            answered
        });
        let client = AdminClient::new(&t).expect("client");
        for req in [&b"abc"[..], b"second, while it sleeps"] {
            let answer = client
                .call("p", req, Duration::from_secs(10))
                .expect("answered");
            assert_eq!(answer, req.iter().rev().copied().collect::<Vec<u8>>());
        }
        stop.store(true, Ordering::Relaxed);
        // One more request rings the bell, so the thread sees the stop flag (and leaves it
        // unanswered).
        let _ = client.call("p", b"bye", Duration::from_millis(200));
        let answered = server.join().expect("server thread");
        drop(client);
        t.remove_idle_leftovers();
        assert!(answered >= 2);
    }

    #[test]
    fn a_deferred_answer_does_not_hold_up_other_requests() {
        let prefix = format!("mca-ut-defer-{}", std::process::id());
        let t = Transport::new(&prefix).expect("transport");
        let stop = Arc::new(AtomicBool::new(false));
        let release = Arc::new(AtomicBool::new(false));
        let put_off = Arc::new(std::sync::atomic::AtomicUsize::new(0));
        let server = {
            let (t, stop, release, put_off) =
                (t.clone(), stop.clone(), release.clone(), put_off.clone());
            std::thread::spawn(move || {
                let server = AdminServer::new(&t, "p").expect("server");
                while !stop.load(Ordering::Relaxed) {
                    server
                        .serve_deferred(|req| {
                            if req != b"slow" {
                                return Reply::Now(req.iter().rev().copied().collect());
                            }
                            put_off.fetch_add(1, Ordering::SeqCst);
                            let release = release.clone();
                            Reply::Later(Box::new(move || {
                                release
                                    .load(Ordering::SeqCst)
                                    .then(|| b"slow, done".to_vec())
                            }))
                        })
                        .expect("serve");
                    server.wait(Duration::from_millis(5));
                }
                server.deferred()
            })
        };
        let slow = {
            let t = t.clone();
            std::thread::spawn(move || {
                let client = AdminClient::new(&t).expect("client");
                client.call("p", b"slow", Duration::from_secs(20))
            })
        };
        while put_off.load(Ordering::SeqCst) == 0 {
            std::thread::sleep(Duration::from_millis(2));
        }
        let client = AdminClient::new(&t).expect("client");
        let answer = client
            .call("p", b"abc", Duration::from_secs(10))
            .expect("answered while the slow one waits");
        assert_eq!(answer, b"cba");
        assert!(!slow.is_finished(), "the slow request is still unanswered");
        release.store(true, Ordering::SeqCst);
        assert_eq!(
            slow.join().expect("slow client").expect("answered"),
            b"slow, done"
        );
        stop.store(true, Ordering::Relaxed);
        assert_eq!(
            server.join().expect("server thread"),
            0,
            "nothing left waiting"
        );
        drop(client);
        t.remove_idle_leftovers();
    }
}
