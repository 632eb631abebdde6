//! iceoryx2 request-response for introspection: every part serves `PREFIX/admin/PART`, the admin
//! tool is the client. Requests and responses are JSON bytes; the admin tool is not on any hot path.

use std::time::{Duration, Instant};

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
        .open_or_create()
        .map_err(|e| err("request-response service", name, e))
}

/// Answers admin requests of one part.
pub struct AdminServer {
    _node: Node<ipc::Service>,
    server: Server<ipc::Service, Bytes, (), Bytes, ()>,
    name: String,
}

impl AdminServer {
    pub fn new(t: &Transport, part: &str) -> Result<AdminServer, TransportError> {
        let node = t.raw_node(&admin_node_name(part))?;
        let name = admin_service(t.prefix(), part);
        let server = open(&node, &name)?
            .server_builder()
            .initial_max_slice_len(INITIAL)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .create()
            .map_err(|e| err("server", &name, e))?;
        Ok(AdminServer {
            _node: node,
            server,
            name,
        })
    }

    /// Handles every waiting request with `handle`; returns how many were answered.
    pub fn serve(&self, mut handle: impl FnMut(&[u8]) -> Vec<u8>) -> Result<usize, TransportError> {
        let mut n = 0;
        loop {
            let req = match self.server.receive() {
                Ok(Some(r)) => r,
                Ok(None) => return Ok(n),
                Err(e) => return Err(err("receive", &self.name, e)),
            };
            let answer = handle(req.payload());
            let resp = req
                .loan_slice_uninit(answer.len())
                .map_err(|e| err("loan", &self.name, e))?;
            resp.write_from_slice(&answer)
                .send()
                .map_err(|e| err("send", &self.name, e))?;
            n += 1;
        }
    }
}

type ClientPort = iceoryx2::port::client::Client<ipc::Service, Bytes, (), Bytes, ()>;

/// Asks parts questions. Keeps one client port per part, so repeated calls (`watch`, `top`)
/// do not reconnect every time.
pub struct AdminClient {
    node: Node<ipc::Service>,
    prefix: String,
    clients: std::cell::RefCell<std::collections::HashMap<String, std::rc::Rc<ClientPort>>>,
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
        let name = admin_service(&self.prefix, part);
        let cached = self.clients.borrow().get(part).cloned();
        let client = match cached {
            Some(c) => c,
            None => {
                let c = open(&self.node, &name)?
                    .client_builder()
                    .initial_max_slice_len(request.len().max(256))
                    .allocation_strategy(AllocationStrategy::PowerOfTwo)
                    .create()
                    .map_err(|e| err("client", &name, e))?;
                let c = std::rc::Rc::new(c);
                self.clients
                    .borrow_mut()
                    .insert(part.to_string(), c.clone());
                c
            }
        };
        let result = self.exchange(&client, &name, request, timeout);
        if result.is_err() {
            // A part that restarted has a new server: start over with a fresh client next time.
            self.clients.borrow_mut().remove(part);
        }
        result
    }

    fn exchange(
        &self,
        client: &ClientPort,
        name: &str,
        request: &[u8],
        timeout: Duration,
    ) -> Result<Vec<u8>, TransportError> {
        let name = name.to_string();
        let started = Instant::now();
        let pending = loop {
            let req = client
                .loan_slice_uninit(request.len())
                .map_err(|e| err("loan", &name, e))?;
            let pending = req
                .write_from_slice(request)
                .send()
                .map_err(|e| err("send", &name, e))?;
            // The server may not have connected to our fresh client yet: wait for it briefly.
            if pending.number_of_server_connections() > 0 {
                break pending;
            }
            if started.elapsed() > timeout {
                return Err(TransportError::Receive {
                    service: name,
                    detail: "no server (part not running?)".into(),
                });
            }
            std::thread::sleep(Duration::from_millis(5));
        };
        while started.elapsed() < timeout {
            match pending.receive() {
                Ok(Some(r)) => return Ok(r.payload().to_vec()),
                Ok(None) => std::thread::sleep(Duration::from_micros(500)),
                Err(e) => return Err(err("receive", &name, e)),
            }
        }
        Err(TransportError::Receive {
            service: name,
            detail: format!("no answer within {} ms", timeout.as_millis()),
        })
    }
}
