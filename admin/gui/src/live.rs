//! The sampler's backend on a running system: the admin client (`mca-admin`) for edges,
//! parameters, controls and the graph, and the blackboard set for blackboards.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use mca_admin::{Admin, Path};
use serde_json::Value;

use crate::resolve::Schema;
use crate::sampler::{Backend, BoardValues};

/// How long a blackboard peek waits for the current version (it arrives when the writer next
/// writes or refreshes); peeks run on their own thread, so this never holds up a sample.
const PEEK_WAIT: Duration = Duration::from_millis(300);
/// How often each blackboard is peeked.
const PEEK_EVERY: Duration = Duration::from_secs(1);

type Boards = Arc<Mutex<HashMap<String, Result<BoardValues, String>>>>;

pub struct Live {
    admin: Admin,
    /// Latest peek per blackboard, filled by a thread started on first use (a layout without
    /// blackboards never touches them).
    boards: Option<Boards>,
}

impl Live {
    pub fn new(prefix: &str) -> Result<Live, String> {
        Ok(Live {
            admin: Admin::new(prefix).map_err(|e| e.to_string())?,
            boards: Some(poll_boards(prefix.to_string())),
        })
    }

    fn edge(&self, module: &str, edge: &str) -> Result<Vec<Value>, String> {
        let path = Path {
            module: module.to_string(),
            edge: Some(edge.to_string()),
            element: None,
            param: None,
        };
        let v = self.admin.values(&path).map_err(|e| e.to_string())?;
        Ok(v["edges"][edge].as_array().cloned().unwrap_or_default())
    }

    fn param_list(&self, module: &str) -> Result<Vec<Value>, String> {
        let v = self.admin.params(module).map_err(|e| e.to_string())?;
        Ok(v["params"].as_array().cloned().unwrap_or_default())
    }
}

fn number(v: &Value) -> f64 {
    match v {
        Value::Number(n) => n.as_f64().unwrap_or(f64::NAN),
        Value::Bool(b) => f64::from(u8::from(*b)),
        _ => f64::NAN,
    }
}

impl Schema for Live {
    fn elements(&self, module: &str, edge: &str) -> Result<Vec<String>, String> {
        Ok(self
            .edge(module, edge)?
            .iter()
            .map(|e| e["name"].as_str().unwrap_or_default().to_string())
            .collect())
    }

    fn params(&self, module: &str) -> Result<Vec<String>, String> {
        Ok(self
            .param_list(module)?
            .iter()
            .map(|p| p["name"].as_str().unwrap_or_default().to_string())
            .collect())
    }
}

impl Backend for Live {
    fn alive(&self) -> bool {
        self.admin.parts().iter().any(|p| p.state == "running")
    }

    fn values(&self, module: &str, edge: &str) -> Result<Vec<f64>, String> {
        Ok(self
            .edge(module, edge)?
            .iter()
            .map(|e| number(&e["value"]))
            .collect())
    }

    fn param_values(&self, module: &str) -> Result<Vec<f64>, String> {
        Ok(self
            .param_list(module)?
            .iter()
            .map(|p| number(&p["value"]))
            .collect())
    }

    fn board(&self, name: &str) -> Result<BoardValues, String> {
        let Some(boards) = &self.boards else {
            return Err("blackboards unavailable".into());
        };
        let mut map = boards
            .lock()
            .map_err(|_| "blackboard poller failed".to_string())?;
        match map.get(name) {
            Some(r) => r.clone(),
            None => {
                // The poller picks the new name up on its next round.
                map.insert(name.to_string(), Err("not peeked yet".into()));
                Err("not peeked yet".into())
            }
        }
    }

    fn set(&self, module: &str, param: &str, value: &str) -> Result<Value, String> {
        self.admin
            .set(module, param, value)
            .map_err(|e| format!("{module}.{param}: {e}"))
    }

    fn request(&self, module: &str, text: &str) -> Result<String, String> {
        self.admin
            .request(module, text)
            .map_err(|e| format!("{module}: {e}"))
    }

    fn graph(&self) -> Result<Value, String> {
        let (mut g, live) = self.admin.graph().map_err(|e| e.to_string())?;
        // The page draws boxes and lines: element lists and parameters would only weigh.
        if let Some(ms) = g["modules"].as_array_mut() {
            for m in ms.iter_mut().filter_map(Value::as_object_mut) {
                m.remove("interface");
                m.remove("params");
            }
        }
        if let Some(parts) = g["parts"].as_array_mut() {
            for p in parts {
                let name = p["name"].as_str().unwrap_or_default().to_string();
                let state = live
                    .iter()
                    .find(|l| l.name == name)
                    .map_or("not running".to_string(), |l| l.state.clone());
                p["state"] = Value::String(state);
            }
        }
        Ok(g)
    }
}

/// Peeks every blackboard named so far, once per [`PEEK_EVERY`], on a thread of its own (with
/// its own blackboard set), for as long as the process runs.
fn poll_boards(prefix: String) -> Boards {
    let boards: Boards = Arc::default();
    let shared = boards.clone();
    let spawned = std::thread::Builder::new()
        .name("gui-boards".into())
        .spawn(move || {
            let mut set = None;
            loop {
                std::thread::sleep(PEEK_EVERY);
                let names: Vec<String> = match shared.lock() {
                    Ok(m) => m.keys().cloned().collect(),
                    Err(_) => return,
                };
                if names.is_empty() {
                    continue;
                }
                if set.is_none() {
                    set = mca_blackboard::BlackboardSet::new(&prefix).ok();
                }
                let Some(set) = &set else { continue };
                for n in names {
                    let got = peek(set, &n);
                    if let Ok(mut m) = shared.lock() {
                        // A writer that has not refreshed within the wait still has its last
                        // version: keep showing it (its age is unknown then).
                        let got = match (got, m.get(&n)) {
                            (Ok(mut new), Some(Ok(old))) if new.version.is_none() => {
                                new.version = old.version;
                                Ok(new)
                            }
                            (r, _) => r,
                        };
                        m.insert(n, got);
                    }
                }
            }
        });
    if let Err(e) = spawned
        && let Ok(mut m) = boards.lock()
    {
        m.insert(String::new(), Err(e.to_string()));
    }
    boards
}

fn peek(set: &mca_blackboard::BlackboardSet, name: &str) -> Result<BoardValues, String> {
    let b = set.peek(name, PEEK_WAIT).map_err(|e| e.to_string())?;
    Ok(BoardValues {
        version: b.version.map(|v| v as f64),
        age_ms: b.age.map(|a| a.as_secs_f64() * 1e3),
        size: b.size.map(|s| s as f64),
    })
}
