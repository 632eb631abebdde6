//! The admin tool's client side: finds the parts running under a prefix, asks them for their
//! graph, values, parameters and timing ([`Admin`]), and resolves user paths such as
//! `pid.sensor_in.position` to the part that holds the module ([`Path`]).
//!
//! Parts answer through the introspection service of `mca_runtime::admin`; a part whose process
//! lives but does not answer is reported as such, never hidden. A part on another host is
//! reached through this host's bridge (`AdminRequest::Remote`), so every call works the same
//! wherever the module runs ([`Place`]).

mod path;

use std::time::Duration;

use mca_runtime::admin::{AdminRequest, AdminResponse};
use mca_runtime::admin_transport::AdminClient;
use mca_runtime::{Transport, TransportError};
use serde::{Deserialize, Serialize};
use serde_json::Value;

pub use path::Path;

/// Why an admin call failed.
#[derive(Debug, thiserror::Error)]
pub enum AdminError {
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The part answered with an error (unknown module, refused value, ...).
    #[error("{0}")]
    Refused(String),
    /// The answer was not understood.
    #[error("bad answer from part '{part}': {detail}")]
    BadAnswer { part: String, detail: String },
    /// No running part knows the module or the path.
    #[error("{0}")]
    NotFound(String),
}

/// A part seen on this host, or (with `remote`) on another host, as its bridge reported it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LivePart {
    #[serde(alias = "part")]
    pub name: String,
    #[serde(default)]
    pub pid: u32,
    /// `running`, or `not answering` when the process lives but its admin service is silent.
    pub state: String,
    pub host: Option<String>,
    pub system: Option<String>,
    pub uptime_s: Option<f64>,
    #[serde(default)]
    pub threads: Vec<Value>,
    /// Runs on another host: listed by this host's bridge, not reachable by admin calls here.
    #[serde(default)]
    pub remote: bool,
}

/// Where a module's part runs: on this host, or (`host` set) on another one, reached through
/// this host's bridge.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Place {
    pub part: String,
    pub host: Option<String>,
}

/// The part name the bridge answers under (`mca_bridge::admin::PART`).
const BRIDGE: &str = "bridge";
/// What a call through the bridge may take beyond a local one: the two bridges wait for each
/// other and for the part (see `mca_bridge::relay`).
const REMOTE_EXTRA: Duration = Duration::from_millis(1000);

/// A handle on the running system of one prefix.
pub struct Admin {
    transport: Transport,
    client: AdminClient,
    timeout: Duration,
    /// Module -> place, learned from the module list once (a module never moves while a system runs).
    placed: std::cell::RefCell<std::collections::HashMap<String, Place>>,
    /// Last, so it drops after the client's node.
    _tidy: Tidy,
}

/// Removes the prefix's iceoryx2 management file when this admin client was the last one
/// using it (an admin tool left open after its system stopped), so nothing stays in /dev/shm.
struct Tidy(Transport);

impl Drop for Tidy {
    fn drop(&mut self) {
        self.0.remove_idle_leftovers();
    }
}

impl Admin {
    pub fn new(prefix: &str) -> Result<Admin, AdminError> {
        let transport = Transport::new(prefix)?;
        let client = AdminClient::new(&transport)?;
        Ok(Admin {
            _tidy: Tidy(transport.clone()),
            transport,
            client,
            timeout: Duration::from_millis(1500),
            placed: Default::default(),
        })
    }

    /// How long each part may take to answer (1.5 s unless set): a part that does not answer
    /// within it is reported as not answering.
    pub fn with_timeout(mut self, timeout: Duration) -> Admin {
        self.timeout = timeout;
        self
    }

    /// Sends one request to one part of this host.
    pub fn call(&self, part: &str, req: &AdminRequest) -> Result<Value, AdminError> {
        self.call_within(part, req, self.timeout)
    }

    /// Sends one request to a part wherever it runs: a remote one through this host's bridge,
    /// whose answer is the remote part's own.
    pub fn call_at(&self, place: &Place, req: &AdminRequest) -> Result<Value, AdminError> {
        match &place.host {
            None => self.call(&place.part, req),
            Some(host) => self.call_within(
                BRIDGE,
                &AdminRequest::Remote {
                    host: host.clone(),
                    part: place.part.clone(),
                    request: Box::new(req.clone()),
                },
                self.timeout + REMOTE_EXTRA,
            ),
        }
    }

    fn call_within(
        &self,
        part: &str,
        req: &AdminRequest,
        timeout: Duration,
    ) -> Result<Value, AdminError> {
        let bytes = serde_json::to_vec(req).map_err(|e| AdminError::BadAnswer {
            part: part.into(),
            detail: e.to_string(),
        })?;
        let answer = self.client.call(part, &bytes, timeout)?;
        let resp: AdminResponse =
            serde_json::from_slice(&answer).map_err(|e| AdminError::BadAnswer {
                part: part.into(),
                detail: e.to_string(),
            })?;
        if resp.ok {
            Ok(resp.data)
        } else {
            Err(AdminError::Refused(resp.error.unwrap_or_default()))
        }
    }

    /// Every part whose admin node is alive, with its info (or `not answering`).
    pub fn parts(&self) -> Vec<LivePart> {
        self.alive_admin_nodes()
            .into_iter()
            .map(|(name, pid)| match self.call(&name, &AdminRequest::Info) {
                Ok(info) => LivePart {
                    pid,
                    state: "running".into(),
                    host: info["host"].as_str().map(str::to_string),
                    system: info["system"].as_str().map(str::to_string),
                    uptime_s: info["uptime_s"].as_f64(),
                    threads: info["threads"].as_array().cloned().unwrap_or_default(),
                    remote: false,
                    name,
                },
                Err(_) => LivePart {
                    name,
                    pid,
                    state: "not answering".into(),
                    host: None,
                    system: None,
                    uptime_s: None,
                    threads: vec![],
                    remote: false,
                },
            })
            .collect()
    }

    /// [`Admin::parts`] plus the parts of other hosts, as this host's bridge (part `bridge`)
    /// last heard from its peers; those have `remote` set and their host named.
    pub fn all_parts(&self) -> Vec<LivePart> {
        let mut parts = self.parts();
        let bridged = parts
            .iter()
            .any(|p| p.name == BRIDGE && p.state == "running");
        if bridged {
            parts.extend(self.remote_parts());
        }
        parts
    }

    /// The parts of other hosts as this host's bridge lists them (none without a bridge).
    fn remote_parts(&self) -> Vec<LivePart> {
        let Ok(info) = self.call(BRIDGE, &AdminRequest::Info) else {
            return Vec::new();
        };
        info["remote"]
            .as_array()
            .into_iter()
            .flatten()
            // A listing a peer got wrong is skipped rather than failing the whole list.
            .filter_map(|r| serde_json::from_value::<LivePart>(r.clone()).ok())
            .map(|mut lp| {
                lp.remote = true;
                lp
            })
            .collect()
    }

    /// The configured graph, from the first part that answers, with each part marked live or not.
    pub fn graph(&self) -> Result<(Value, Vec<LivePart>), AdminError> {
        let parts = self.parts();
        let mut last = AdminError::NotFound(format!(
            "no running parts under prefix '{}'",
            self.transport.prefix()
        ));
        for p in parts.iter().filter(|p| p.state == "running") {
            match self.call(&p.name, &AdminRequest::Graph) {
                Ok(g) => return Ok((g, parts)),
                Err(e) => last = e,
            }
        }
        Err(last)
    }

    /// The parts whose admin node is alive, by name, with their pid (no call to any of them).
    fn alive_admin_nodes(&self) -> Vec<(String, u32)> {
        let mut seen: Vec<(String, u32)> = self
            .transport
            .alive_nodes()
            .into_iter()
            .filter_map(|(pid, name)| name.strip_suffix("/admin").map(|p| (p.to_string(), pid)))
            .collect();
        seen.sort();
        seen.dedup();
        seen
    }

    /// The configured modules (name, type, part) from whichever live part answers first, asking
    /// all at once, and the names of the live parts: a frozen part must not delay a 'stop' sent
    /// to another.
    fn quick_modules(&self) -> Result<(Vec<Value>, Vec<String>), AdminError> {
        let mut names: Vec<String> = self
            .alive_admin_nodes()
            .into_iter()
            .map(|(name, _)| name)
            .collect();
        // Sorted by name: a part seen with two pids (mid-restart) is asked once.
        names.dedup();
        if names.is_empty() {
            return Err(AdminError::NotFound(format!(
                "no running parts under prefix '{}'",
                self.transport.prefix()
            )));
        }
        let bytes =
            serde_json::to_vec(&AdminRequest::Modules).map_err(|e| AdminError::BadAnswer {
                part: "*".into(),
                detail: e.to_string(),
            })?;
        // The accepted answer is kept as parsed; only a refusal is parsed again below.
        let accepted = std::cell::RefCell::new(None);
        let is_ok = |b: &[u8]| match serde_json::from_slice::<AdminResponse>(b) {
            Ok(r) if r.ok => {
                *accepted.borrow_mut() = Some(r);
                true
            }
            _ => false,
        };
        let (part, answer) = self
            .client
            .call_first(&names, &bytes, self.timeout, is_ok)?;
        let resp: AdminResponse = match accepted.into_inner() {
            Some(r) => r,
            None => serde_json::from_slice(&answer).map_err(|e| AdminError::BadAnswer {
                part: part.clone(),
                detail: e.to_string(),
            })?,
        };
        if resp.ok {
            let modules = resp.data["modules"].as_array().cloned().unwrap_or_default();
            Ok((modules, names))
        } else {
            Err(AdminError::Refused(resp.error.unwrap_or_default()))
        }
    }

    /// Every configured module as `{"name", "type", "part"}`, in config order, from whichever
    /// live part answers first (a small answer; [`Admin::graph`] has the edges too).
    pub fn modules(&self) -> Result<Vec<Value>, AdminError> {
        self.quick_modules().map(|(modules, _)| modules)
    }

    /// Where the part running a module runs, suggesting near names when no module has the name.
    pub fn place_of(&self, module: &str) -> Result<Place, AdminError> {
        if let Some(p) = self.placed.borrow().get(module) {
            return Ok(p.clone());
        }
        let (modules, alive) = self.quick_modules()?;
        if let Some(m) = modules.iter().find(|m| m["name"] == module) {
            let part = m["part"].as_str().unwrap_or_default().to_string();
            // Whether that part answers shows in the call that follows; here only whether it
            // runs at all, so a missing part gets a clear message instead of a timeout.
            let place = if alive.contains(&part) {
                Place { part, host: None }
            } else {
                let remote = if alive.iter().any(|p| p == BRIDGE) {
                    self.remote_parts().into_iter().find(|p| p.name == part)
                } else {
                    None
                };
                match remote {
                    Some(p) if p.state == "running" => Place {
                        part,
                        host: p.host.clone(),
                    },
                    Some(p) => {
                        return Err(AdminError::NotFound(format!(
                            "module '{module}' belongs to part '{part}' on host '{}', which is {}",
                            p.host.as_deref().unwrap_or("?"),
                            p.state
                        )));
                    }
                    None => {
                        return Err(AdminError::NotFound(format!(
                            "module '{module}' belongs to part '{part}', which is not running"
                        )));
                    }
                }
            };
            self.placed
                .borrow_mut()
                .insert(module.to_string(), place.clone());
            return Ok(place);
        }
        let names: Vec<String> = modules
            .iter()
            .filter_map(|m| m["name"].as_str().map(str::to_string))
            .collect();
        let near = mca_core::near_names(module, names.iter().map(String::as_str));
        let hint = if near.is_empty() {
            format!(" (modules: {})", names.join(", "))
        } else {
            format!(" (did you mean {}?)", near.join(" or "))
        };
        Err(AdminError::NotFound(format!(
            "no module '{module}' in the running system{hint}"
        )))
    }

    /// Values of the edges a path names (a module, an edge, or one element).
    pub fn values(&self, path: &Path) -> Result<Value, AdminError> {
        let place = self.place_of(&path.module)?;
        let data = self.call_at(
            &place,
            &AdminRequest::Values {
                module: path.module.clone(),
                edge: path.edge.clone(),
            },
        )?;
        match &path.element {
            None => Ok(data),
            Some(el) => {
                let edge = path.edge.clone().unwrap_or_default();
                let elems = data["edges"][&edge].as_array().cloned().unwrap_or_default();
                match elems.iter().find(|e| e["name"] == el.as_str()) {
                    Some(e) => Ok(
                        serde_json::json!({ "module": path.module, "part": place.part, "edge": edge, "element": e }),
                    ),
                    None => {
                        let names: Vec<String> = elems
                            .iter()
                            .filter_map(|e| e["name"].as_str().map(str::to_string))
                            .collect();
                        let near = mca_core::near_names(el, names.iter().map(String::as_str));
                        let hint = if near.is_empty() {
                            format!(" (elements: {})", names.join(", "))
                        } else {
                            format!(" (did you mean {}?)", near.join(" or "))
                        };
                        Err(AdminError::NotFound(format!(
                            "no element '{el}' in {}.{edge}{hint}",
                            path.module
                        )))
                    }
                }
            }
        }
    }

    /// A module's parameters.
    pub fn params(&self, module: &str) -> Result<Value, AdminError> {
        let place = self.place_of(module)?;
        self.call_at(
            &place,
            &AdminRequest::Params {
                module: module.to_string(),
            },
        )
    }

    /// Sets a parameter (`module.param`), returning the value the module now has.
    pub fn set(&self, module: &str, name: &str, value: &str) -> Result<Value, AdminError> {
        let place = self.place_of(module)?;
        self.call_at(
            &place,
            &AdminRequest::SetParam {
                module: module.into(),
                name: name.into(),
                value: value.into(),
            },
        )
    }

    /// Timing of every thread of every running part, this host's first, then those of other
    /// hosts (`remote`, asked through the bridge).
    pub fn stats(&self) -> Vec<(LivePart, Result<Value, AdminError>)> {
        self.all_parts()
            .into_iter()
            .map(|p| {
                let s = if p.state == "running" {
                    let place = Place {
                        part: p.name.clone(),
                        host: p.remote.then(|| p.host.clone()).flatten(),
                    };
                    self.call_at(&place, &AdminRequest::Stats)
                } else {
                    Err(AdminError::NotFound(p.state.clone()))
                };
                (p, s)
            })
            .collect()
    }

    /// A text request to a module (the dialog manager's utterances).
    pub fn request(&self, module: &str, text: &str) -> Result<String, AdminError> {
        let place = self.place_of(module)?;
        let v = self.call_at(
            &place,
            &AdminRequest::Request {
                module: module.into(),
                text: text.into(),
            },
        )?;
        Ok(v["answer"].as_str().unwrap_or_default().to_string())
    }

    /// Modules of a type in the running system (e.g. the dialog manager).
    pub fn modules_of_type(&self, type_name: &str) -> Result<Vec<String>, AdminError> {
        let (modules, alive) = self.quick_modules()?;
        let mut names = Vec::new();
        for m in modules.iter().filter(|m| m["type"] == type_name) {
            let (Some(name), Some(part)) = (m["name"].as_str(), m["part"].as_str()) else {
                continue;
            };
            // What `place_of` would learn: `mca say` looks up the dialog, then talks to it, and
            // the second lookup would ask every part again.
            if alive.iter().any(|p| p == part) {
                self.placed.borrow_mut().insert(
                    name.to_string(),
                    Place {
                        part: part.to_string(),
                        host: None,
                    },
                );
            }
            names.push(name.to_string());
        }
        Ok(names)
    }
}
