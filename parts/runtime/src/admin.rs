//! The introspection service of a running part: what `mca admin` asks and how a part answers.
//!
//! Requests and responses are JSON ([`AdminRequest`], [`AdminResponse`]) over
//! [`admin_transport`](crate::admin_transport). The part answers from the snapshots its threads
//! publish (edge values, parameters, timing) and forwards parameter changes and text requests to
//! the module's own thread, so nothing is touched concurrently with a cycle.

use std::collections::BTreeMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Sender};
use std::time::Duration;

use mca_config::System;
use mca_core::EdgeKind;
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

use crate::admin_transport::AdminServer;
use crate::thread::{ThreadCommand, ThreadShared};
use crate::transport::Transport;

/// A question to a part.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(tag = "op", rename_all = "snake_case")]
pub enum AdminRequest {
    /// Name, pid, state, host, threads with cycle times and modules.
    Info,
    /// The whole configured system as JSON (`mca_config::render::json`).
    Graph,
    /// Every configured module with its type and part: what a client needs to find where a
    /// module runs. 1.2 KB for the default system where `Graph` is 231 KB: parts answer it, and
    /// the client parses it, fast enough that finding the dialog for a `stop` stays quick on a
    /// loaded machine.
    Modules,
    /// The system drawn in a format (text, dot, json, mermaid) with the given live part states.
    Render {
        format: String,
        states: BTreeMap<String, String>,
    },
    /// Current values of a module's edges (or one edge), with element names and staleness.
    Values {
        module: String,
        edge: Option<String>,
    },
    /// A module's parameters with values, defaults, ranges and docs.
    Params { module: String },
    /// Change a parameter at run time.
    SetParam {
        module: String,
        name: String,
        value: String,
    },
    /// Timing of every thread.
    Stats,
    /// A text request to a module (`Module::request`).
    Request { module: String, text: String },
    /// `request` for `part` on another host, sent to this host's bridge (part `bridge`), which
    /// carries it over its link to that host's bridge and returns the part's answer as it is.
    /// Parts refuse it; bridges refuse one nested in another.
    Remote {
        host: String,
        part: String,
        request: Box<AdminRequest>,
    },
}

/// The answer: `ok` with `data`, or an `error` message.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct AdminResponse {
    pub ok: bool,
    #[serde(default)]
    pub error: Option<String>,
    #[serde(default)]
    pub data: Value,
}

impl AdminResponse {
    fn ok(data: Value) -> AdminResponse {
        AdminResponse {
            ok: true,
            error: None,
            data,
        }
    }
    fn err(msg: impl Into<String>) -> AdminResponse {
        AdminResponse {
            ok: false,
            error: Some(msg.into()),
            data: Value::Null,
        }
    }
}

/// What the admin thread of a part sees of it.
#[derive(Clone)]
pub struct PartView {
    pub system: Arc<System>,
    pub part: String,
    pub threads: Vec<Arc<ThreadShared>>,
    pub commands: Vec<Sender<ThreadCommand>>,
    pub module_thread: BTreeMap<String, usize>,
    pub started_ns: u64,
}

/// How long a forwarded command may take (the module's thread handles it between cycles).
const COMMAND_TIMEOUT: Duration = Duration::from_secs(2);

impl PartView {
    fn thread_of(&self, module: &str) -> Result<usize, String> {
        self.module_thread.get(module).copied().ok_or_else(|| {
            let known: Vec<&str> = self.module_thread.keys().map(String::as_str).collect();
            let near = mca_core::near_names(module, known.iter().copied());
            let hint = if near.is_empty() {
                String::new()
            } else {
                format!(" (did you mean {}?)", near.join(" or "))
            };
            format!("no module '{module}' in part '{}'{hint}", self.part)
        })
    }

    /// Answers one request.
    pub fn handle(&self, req: AdminRequest) -> AdminResponse {
        match req {
            AdminRequest::Info => AdminResponse::ok(self.info()),
            AdminRequest::Graph => AdminResponse::ok(
                serde_json::to_value(mca_config::render::json(&self.system)).unwrap_or(Value::Null),
            ),
            AdminRequest::Modules => AdminResponse::ok(json!({
                "modules": self
                    .system
                    .modules
                    .iter()
                    .map(|m| json!({
                        "name": m.name,
                        "type": m.type_name,
                        "part": self.system.parts[m.part].name,
                    }))
                    .collect::<Vec<_>>(),
            })),
            AdminRequest::Render { format, states } => {
                match mca_config::render::Format::parse(&format) {
                    Some(f) => AdminResponse::ok(json!(mca_config::render::render_live(
                        &self.system,
                        f,
                        &states
                    ))),
                    None => AdminResponse::err(format!(
                        "unknown format '{format}' (text, dot, json, mermaid)"
                    )),
                }
            }
            AdminRequest::Values { module, edge } => self.values(&module, edge.as_deref()),
            AdminRequest::Params { module } => self.params(&module),
            AdminRequest::SetParam {
                module,
                name,
                value,
            } => self.set_param(module, name, value),
            AdminRequest::Stats => AdminResponse::ok(json!(self.stats())),
            AdminRequest::Request { module, text } => self.request(module, text),
            AdminRequest::Remote { host, .. } => AdminResponse::err(format!(
                "part '{}' does not forward requests to host '{host}': ask the bridge",
                self.part
            )),
        }
    }

    fn stats(&self) -> Vec<crate::StatsSummary> {
        self.threads
            .iter()
            .filter_map(|t| t.stats.lock().ok().map(|s| s.summary()))
            .collect()
    }

    fn info(&self) -> Value {
        let sys = &self.system;
        let part = sys.part_by_name(&self.part).map(|p| &sys.parts[p]);
        let threads: Vec<Value> = part
            .map(|p| {
                p.threads
                    .iter()
                    .map(|t| {
                        json!({
                            "name": t.name,
                            "cycle": match t.trigger { mca_config::Trigger::Periodic(d) => mca_config::format_duration(d), mca_config::Trigger::Input => "input".into() },
                            "modules": t.modules.iter().map(|m| sys.modules[*m].name.clone()).collect::<Vec<_>>(),
                        })
                    })
                    .collect()
            })
            .unwrap_or_default();
        json!({
            "part": self.part,
            "system": sys.name,
            "pid": std::process::id(),
            "host": part.and_then(|p| p.host.clone()),
            "state": "running",
            "uptime_s": (crate::clock::mono_ns().saturating_sub(self.started_ns)) as f64 / 1e9,
            "threads": threads,
        })
    }

    fn snapshot(&self, module: &str) -> Result<crate::thread::ModuleSnapshot, String> {
        let t = self.thread_of(module)?;
        let snap = self.threads[t]
            .snapshot
            .lock()
            .map_err(|_| "snapshot unavailable".to_string())?;
        snap.iter()
            .find(|s| s.name == module)
            .cloned()
            .ok_or_else(|| format!("module '{module}' has not run a cycle yet"))
    }

    fn values(&self, module: &str, edge: Option<&str>) -> AdminResponse {
        let snap = match self.snapshot(module) {
            Ok(s) => s,
            Err(e) => return AdminResponse::err(e),
        };
        let Some(mid) = self.system.module_by_name(module) else {
            return AdminResponse::err(format!("no module '{module}'"));
        };
        let iface = &self.system.modules[mid].interface;
        let kinds: Vec<EdgeKind> = match edge {
            None => EdgeKind::ALL.to_vec(),
            Some(e) => match EdgeKind::parse(e) {
                Some(k) => vec![k],
                None => {
                    return AdminResponse::err(format!(
                        "unknown edge '{e}' (control_in, control_out, sensor_in, sensor_out)"
                    ));
                }
            },
        };
        let mut out = serde_json::Map::new();
        for k in kinds {
            let spec = iface.edge(k);
            let vals = &snap.values[k.index()];
            let stale = &snap.stale[k.index()];
            let elems: Vec<Value> = spec
                .elements
                .iter()
                .enumerate()
                .map(|(i, e)| {
                    let mut o =
                        json!({ "name": e.name, "value": vals.get(i).copied().unwrap_or(0.0) });
                    if let Some(u) = &e.unit {
                        o["unit"] = json!(u);
                    }
                    if !k.is_output() {
                        o["stale"] = json!(stale.get(i).copied().unwrap_or(true));
                    }
                    o
                })
                .collect();
            out.insert(k.as_str().to_string(), Value::Array(elems));
        }
        AdminResponse::ok(json!({ "module": module, "part": self.part, "edges": out }))
    }

    fn params(&self, module: &str) -> AdminResponse {
        match self.snapshot(module) {
            Err(e) => AdminResponse::err(e),
            Ok(s) => {
                let list: Vec<Value> = s
                    .params
                    .iter()
                    .map(|(spec, v)| {
                        json!({
                            "name": spec.name, "type": spec.kind.to_string(), "value": v, "default": spec.default,
                            "min": spec.min, "max": spec.max, "doc": spec.doc, "runtime": spec.runtime,
                        })
                    })
                    .collect();
                AdminResponse::ok(json!({ "module": module, "part": self.part, "params": list }))
            }
        }
    }

    fn forward<T>(
        &self,
        module: &str,
        make: impl FnOnce(Sender<Result<T, String>>) -> ThreadCommand,
    ) -> Result<T, String> {
        let t = self.thread_of(module)?;
        let (tx, rx) = mpsc::channel();
        self.commands[t]
            .send(make(tx))
            .map_err(|_| "the module's thread has stopped".to_string())?;
        rx.recv_timeout(COMMAND_TIMEOUT)
            .map_err(|_| "the module's thread did not answer".to_string())?
    }

    fn set_param(&self, module: String, name: String, value: String) -> AdminResponse {
        let m = module.clone();
        match self.forward(&m, |reply| ThreadCommand::SetParam {
            module,
            name,
            value,
            reply,
        }) {
            Ok(v) => AdminResponse::ok(json!({ "value": v })),
            Err(e) => AdminResponse::err(e),
        }
    }

    fn request(&self, module: String, text: String) -> AdminResponse {
        let m = module.clone();
        match self.forward(&m, |reply| ThreadCommand::Request {
            module,
            text,
            reply,
        }) {
            Ok(answer) => AdminResponse::ok(json!({ "answer": answer })),
            Err(e) => AdminResponse::err(e),
        }
    }
}

/// The admin thread sleeps at most this long between looks at the part's stop flag.
const STOP_CHECK: Duration = Duration::from_millis(20);

/// Serves admin requests for a part until `stop` is set (runs on its own thread).
pub fn serve(view: PartView, transport: Transport, stop: Arc<AtomicBool>) {
    let server = match AdminServer::new(&transport, &view.part) {
        Ok(s) => s,
        Err(e) => {
            tracing::warn!("admin service unavailable: {e}");
            return;
        }
    };
    while !stop.load(Ordering::Relaxed) {
        let r = server.serve(|bytes| {
            let resp = match serde_json::from_slice::<AdminRequest>(bytes) {
                Ok(req) => view.handle(req),
                Err(e) => AdminResponse::err(format!("bad request: {e}")),
            };
            serde_json::to_vec(&resp).unwrap_or_default()
        });
        if let Err(e) = r {
            tracing::debug!("admin: {e}");
        }
        server.wait(STOP_CHECK);
    }
}
