//! The web server: the page, the bound layout, the event stream and the controls, with the
//! access rules for controls.

use std::io::{BufReader, Write};
use std::net::{IpAddr, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc::{Sender, channel};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde_json::{Value, json};

use crate::http::{self, Request};
use crate::layout::Layout;
use crate::sampler::{Job, Sampler, Shared};

const INDEX_HTML: &str = include_str!("page/index.html");
const GUI_JS: &str = include_str!("page/gui.js");

/// Open connections at most (each page holds one event stream): beyond, new ones get 503.
const MAX_CONNECTIONS: usize = 64;
/// A client that sends nothing for this long is dropped.
const IO_TIMEOUT: Duration = Duration::from_secs(10);
/// How long a control or graph request may wait for the sampler thread (which waits at most
/// the admin timeout for a part).
const JOB_TIMEOUT: Duration = Duration::from_secs(5);

/// How `mca gui` serves.
#[derive(Debug, Clone)]
pub struct Options {
    pub bind: IpAddr,
    /// 0 picks a free port (printed at start).
    pub port: u16,
    /// Credential for controls from other hosts (`X-MCA-Token` header or `?token=` on the page).
    pub token: Option<String>,
    /// The system's service prefix.
    pub prefix: String,
}

#[derive(Debug, thiserror::Error)]
pub enum GuiError {
    #[error("cannot listen on {addr}: {detail}")]
    Bind { addr: String, detail: String },
    #[error("cannot reach systems under prefix '{prefix}': {detail}")]
    Admin { prefix: String, detail: String },
}

/// Compares without stopping at the first difference, so timing does not reveal the token.
fn same(a: &str, b: &str) -> bool {
    a.len() == b.len()
        && a.bytes()
            .zip(b.bytes())
            .fold(0u8, |acc, (x, y)| acc | (x ^ y))
            == 0
}

/// Why a control request is refused, or None when it may act on the robot.
///
/// A page from another site could make the user's browser post to this server: the page
/// always sends `X-MCA-GUI: 1`, which a cross-site form cannot set and a cross-site script
/// cannot send without a CORS preflight this server never grants, and a foreign `Origin` is
/// refused as well. Then: loopback peers may act; other peers only with the configured token.
pub fn control_refusal(peer: IpAddr, token: Option<&str>, req: &Request) -> Option<String> {
    if req.header("x-mca-gui") != Some("1") {
        return Some("controls need the X-MCA-GUI: 1 header the GUI page sends".into());
    }
    if let (Some(origin), Some(host)) = (req.header("origin"), req.header("host"))
        && origin != format!("http://{host}")
    {
        return Some(format!("controls from origin {origin} are refused"));
    }
    let peer = peer.to_canonical();
    match token {
        _ if peer.is_loopback() => None,
        Some(t) if req.header("x-mca-token").is_some_and(|h| same(h, t)) => None,
        Some(_) => Some(format!(
            "controls from {peer} need the GUI's token (open the page as /?token=...)"
        )),
        None => Some(format!(
            "controls are refused from {peer}: not loopback, and the GUI has no token (start it with --token)"
        )),
    }
}

/// A server bound to the loopback interface answers only to loopback host names, so a foreign
/// site cannot reach it through a DNS name that it points at 127.0.0.1.
fn host_allowed(bind: IpAddr, req: &Request) -> bool {
    if !bind.is_loopback() {
        return true;
    }
    let Some(host) = req.header("host") else {
        return true;
    };
    let name = match host.strip_prefix('[') {
        Some(v6) => v6.split(']').next().unwrap_or_default(),
        None => host.rsplit_once(':').map_or(host, |(h, _)| h),
    };
    name == "localhost" || name.parse::<IpAddr>().is_ok_and(|ip| ip.is_loopback())
}

/// A running GUI server.
pub struct Gui {
    listener: TcpListener,
    addr: SocketAddr,
    shared: Arc<Shared>,
    jobs: Mutex<Option<Sender<Job>>>,
    sampler: Option<std::thread::JoinHandle<()>>,
    opts: Options,
    connections: Arc<AtomicUsize>,
}

impl Gui {
    /// Binds the port and starts sampling the system under `opts.prefix`.
    pub fn start(layout: Layout, opts: Options) -> Result<Gui, GuiError> {
        let addr = SocketAddr::new(opts.bind, opts.port);
        let listener = TcpListener::bind(addr).map_err(|e| GuiError::Bind {
            addr: addr.to_string(),
            detail: e.to_string(),
        })?;
        let addr = listener.local_addr().map_err(|e| GuiError::Bind {
            addr: addr.to_string(),
            detail: e.to_string(),
        })?;
        let shared = Arc::new(Shared::default());
        let (tx, rx) = channel();
        let (ready_tx, ready_rx) = channel();
        let prefix = opts.prefix.clone();
        let sh = shared.clone();
        // The admin client lives on the sampler thread alone: it is not shared between threads.
        let sampler = std::thread::Builder::new()
            .name("gui-sampler".into())
            .spawn(move || match crate::live::Live::new(&prefix) {
                Ok(live) => {
                    let s = Sampler::new(live, layout, sh);
                    let _ = ready_tx.send(Ok(()));
                    s.run(rx);
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                }
            })
            .map_err(|e| GuiError::Admin {
                prefix: opts.prefix.clone(),
                detail: e.to_string(),
            })?;
        match ready_rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(detail)) => {
                return Err(GuiError::Admin {
                    prefix: opts.prefix.clone(),
                    detail,
                });
            }
            Err(_) => {
                return Err(GuiError::Admin {
                    prefix: opts.prefix.clone(),
                    detail: "the sampler thread ended".into(),
                });
            }
        }
        Ok(Gui {
            listener,
            addr,
            shared,
            jobs: Mutex::new(Some(tx)),
            sampler: Some(sampler),
            opts,
            connections: Arc::new(AtomicUsize::new(0)),
        })
    }

    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Serves until `stop` is set or `until` has passed, then stops the sampler.
    pub fn run(mut self, stop: &AtomicBool, until: Option<Duration>) -> std::io::Result<()> {
        let started = Instant::now();
        self.listener.set_nonblocking(true)?;
        let quit = Arc::new(AtomicBool::new(false));
        while !stop.load(Ordering::Relaxed) && until.is_none_or(|u| started.elapsed() < u) {
            match self.listener.accept() {
                Ok((stream, peer)) => self.accept(stream, peer, &quit),
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                    std::thread::sleep(Duration::from_millis(20));
                }
                Err(e) => eprintln!("gui: accept: {e}"),
            }
        }
        quit.store(true, Ordering::Relaxed);
        self.shared.changed.notify_all();
        if let Ok(mut j) = self.jobs.lock() {
            j.take();
        }
        if let Some(t) = self.sampler.take() {
            let _ = t.join();
        }
        Ok(())
    }

    fn accept(&self, mut stream: TcpStream, peer: SocketAddr, quit: &Arc<AtomicBool>) {
        let _ = stream.set_nonblocking(false);
        let _ = stream.set_read_timeout(Some(IO_TIMEOUT));
        let _ = stream.set_write_timeout(Some(IO_TIMEOUT));
        if self.connections.load(Ordering::Relaxed) >= MAX_CONNECTIONS {
            let _ = http::respond(&mut stream, 503, "text/plain", b"too many connections\n");
            return;
        }
        let jobs = self.jobs.lock().ok().and_then(|j| j.clone());
        let ctx = Ctx {
            shared: self.shared.clone(),
            jobs,
            opts: self.opts.clone(),
            quit: quit.clone(),
            connections: self.connections.clone(),
        };
        ctx.connections.fetch_add(1, Ordering::Relaxed);
        let spawned = std::thread::Builder::new()
            .name("gui-conn".into())
            .spawn(move || {
                ctx.handle(stream, peer);
                ctx.connections.fetch_sub(1, Ordering::Relaxed);
            });
        if spawned.is_err() {
            self.connections.fetch_sub(1, Ordering::Relaxed);
        }
    }
}

struct Ctx {
    shared: Arc<Shared>,
    jobs: Option<Sender<Job>>,
    opts: Options,
    quit: Arc<AtomicBool>,
    connections: Arc<AtomicUsize>,
}

fn json_response(w: &mut TcpStream, status: u16, v: &Value) {
    let _ = http::respond(w, status, "application/json", v.to_string().as_bytes());
}

impl Ctx {
    fn handle(&self, mut stream: TcpStream, peer: SocketAddr) {
        let Ok(read) = stream.try_clone() else {
            return;
        };
        let req = match http::read_request(&mut BufReader::new(read)) {
            Ok(r) => r,
            Err(e) => {
                let _ = http::respond(
                    &mut stream,
                    e.status,
                    "text/plain",
                    format!("{e}\n").as_bytes(),
                );
                return;
            }
        };
        if !host_allowed(self.opts.bind, &req) {
            let _ = http::respond(
                &mut stream,
                421,
                "text/plain",
                b"this server answers to loopback host names only\n",
            );
            return;
        }
        match (req.method.as_str(), req.path.as_str()) {
            ("GET", "/") | ("GET", "/index.html") => {
                let _ = http::respond(
                    &mut stream,
                    200,
                    "text/html; charset=utf-8",
                    INDEX_HTML.as_bytes(),
                );
            }
            ("GET", "/gui.js") => {
                let _ = http::respond(
                    &mut stream,
                    200,
                    "text/javascript; charset=utf-8",
                    GUI_JS.as_bytes(),
                );
            }
            ("GET", "/api/layout") => {
                let layout = self.shared.snapshot().layout;
                let _ = http::respond(&mut stream, 200, "application/json", layout.as_bytes());
            }
            ("GET", "/api/events") => self.events(&mut stream),
            ("GET", "/api/graph") => self.job(&mut stream, |reply| Job::Graph { reply }),
            ("POST", "/api/control") => {
                if let Some(why) = control_refusal(peer.ip(), self.opts.token.as_deref(), &req) {
                    eprintln!("gui: refused control from {peer}: {why}");
                    json_response(&mut stream, 403, &json!({"ok": false, "error": why}));
                    return;
                }
                let body: Value = match serde_json::from_slice(&req.body) {
                    Ok(v) => v,
                    Err(e) => {
                        json_response(
                            &mut stream,
                            400,
                            &json!({"ok": false, "error": format!("body: {e}")}),
                        );
                        return;
                    }
                };
                let Some(widget) = body["widget"].as_u64() else {
                    json_response(
                        &mut stream,
                        400,
                        &json!({"ok": false, "error": "body needs \"widget\": index"}),
                    );
                    return;
                };
                let value = body["value"].as_f64();
                self.job(&mut stream, |reply| Job::Control {
                    widget: widget as usize,
                    value,
                    reply,
                });
            }
            (
                _,
                "/" | "/index.html" | "/gui.js" | "/api/layout" | "/api/events" | "/api/graph"
                | "/api/control",
            ) => {
                let _ = http::respond(&mut stream, 405, "text/plain", b"method not allowed\n");
            }
            _ => {
                let _ = http::respond(&mut stream, 404, "text/plain", b"not found\n");
            }
        }
    }

    fn job(&self, stream: &mut TcpStream, make: impl FnOnce(Sender<Result<Value, String>>) -> Job) {
        let (tx, rx) = channel();
        let sent = self.jobs.as_ref().is_some_and(|j| j.send(make(tx)).is_ok());
        if !sent {
            json_response(
                stream,
                503,
                &json!({"ok": false, "error": "the GUI is stopping"}),
            );
            return;
        }
        match rx.recv_timeout(JOB_TIMEOUT) {
            Ok(Ok(mut v)) => {
                if v.is_object() {
                    v["ok"] = json!(true);
                }
                json_response(stream, 200, &v);
            }
            Ok(Err(e)) => json_response(stream, 502, &json!({"ok": false, "error": e})),
            Err(_) => json_response(
                stream,
                502,
                &json!({"ok": false, "error": "the system did not answer in time"}),
            ),
        }
    }

    /// Streams layout versions, status changes and frames until the page goes away.
    fn events(&self, stream: &mut TcpStream) {
        if http::start_events(stream).is_err() {
            return;
        }
        // Frames wait at most this long; then a comment line checks the page is still there.
        let beat = Duration::from_secs(1);
        let (mut seq, mut status_seq, mut layout) = (0, 0, u64::MAX);
        while !self.quit.load(Ordering::Relaxed) {
            let Ok(guard) = self.shared.latest.lock() else {
                return;
            };
            let Ok((snap, _)) = self.shared.changed.wait_timeout_while(guard, beat, |s| {
                s.seq == seq && !self.quit.load(Ordering::Relaxed)
            }) else {
                return;
            };
            let new_layout = (snap.layout_version != layout).then_some(snap.layout_version);
            let status = (snap.status_seq != status_seq).then(|| snap.status.clone());
            let frame = (snap.seq != seq).then(|| snap.frame.clone());
            let (s, ss) = (snap.seq, snap.status_seq);
            drop(snap);
            let mut ok = true;
            if let Some(v) = new_layout {
                ok &= http::event(stream, "layout", &json!({"version": v}).to_string()).is_ok();
                layout = v;
            }
            if let Some(st) = status.filter(|s| !s.is_empty()) {
                ok &= http::event(stream, "status", &st).is_ok();
            }
            status_seq = ss;
            match frame {
                Some(f) => ok &= http::event(stream, "frame", &f).is_ok(),
                None => {
                    ok &= stream
                        .write_all(b": beat\n\n")
                        .and_then(|_| stream.flush())
                        .is_ok()
                }
            }
            seq = s;
            if !ok {
                return;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn req(headers: &[(&str, &str)]) -> Request {
        Request {
            method: "POST".into(),
            path: "/api/control".into(),
            query: String::new(),
            headers: headers
                .iter()
                .map(|(a, b)| (a.to_string(), b.to_string()))
                .collect(),
            body: vec![],
        }
    }

    #[test]
    fn controls_from_loopback_or_with_the_token_only() {
        let lo: IpAddr = [127, 0, 0, 1].into();
        let mapped: IpAddr = "::ffff:127.0.0.1".parse().unwrap_or(lo);
        let remote: IpAddr = [192, 168, 1, 20].into();
        let page = req(&[("x-mca-gui", "1"), ("host", "h:1")]);
        assert_eq!(control_refusal(lo, None, &page), None);
        assert_eq!(control_refusal(mapped, None, &page), None);
        assert!(control_refusal(remote, None, &page).is_some_and(|m| m.contains("no token")));
        assert!(
            control_refusal(remote, Some("s3cret"), &page)
                .is_some_and(|m| m.contains("need the GUI's token"))
        );
        let with = req(&[("x-mca-gui", "1"), ("x-mca-token", "s3cret")]);
        assert_eq!(control_refusal(remote, Some("s3cret"), &with), None);
        let wrong = req(&[("x-mca-gui", "1"), ("x-mca-token", "s3creT")]);
        assert!(control_refusal(remote, Some("s3cret"), &wrong).is_some());
        // Cross-site posts: no page header, or a foreign origin.
        assert!(control_refusal(lo, None, &req(&[])).is_some());
        let foreign = req(&[
            ("x-mca-gui", "1"),
            ("host", "127.0.0.1:8470"),
            ("origin", "http://evil.example"),
        ]);
        assert!(control_refusal(lo, None, &foreign).is_some());
        let own = req(&[
            ("x-mca-gui", "1"),
            ("host", "127.0.0.1:8470"),
            ("origin", "http://127.0.0.1:8470"),
        ]);
        assert_eq!(control_refusal(lo, None, &own), None);
    }

    #[test]
    fn loopback_servers_answer_loopback_names_only() {
        let lo: IpAddr = [127, 0, 0, 1].into();
        let any: IpAddr = [0, 0, 0, 0].into();
        for (host, ok) in [
            ("127.0.0.1:8470", true),
            ("localhost:8470", true),
            ("[::1]:8470", true),
            ("localhost", true),
            ("evil.example:8470", false),
            ("10.0.0.1:8470", false),
        ] {
            assert_eq!(host_allowed(lo, &req(&[("host", host)])), ok, "{host}");
            assert!(host_allowed(any, &req(&[("host", host)])));
        }
    }
}
