//! The bridge in the admin tool: `mca admin ls` on one host lists every host's parts.
//!
//! Every second the bridge lists its own host's parts (as `mca admin ls --json` would) and its
//! diallers send that listing to each peer in a `Parts` frame whenever it changed; to a peer it
//! does not dial (it only receives from it), the listing goes back over the link that peer
//! dialled. The bridge
//! serves an admin service under the part name `bridge` like any part; its `info` answer carries
//! the listings received from the peers under `remote`, which the admin client adds to its list,
//! each part marked with its host. A peer whose link is down keeps its last listing, marked
//! `unreachable`. Its `remote` requests go to a part on another host through the
//! [`Relay`](crate::relay::Relay).

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use mca_runtime::Transport;
use mca_runtime::admin::{AdminRequest, AdminResponse};
use mca_runtime::admin_transport::AdminServer;
use mca_runtime::clock::mono_ns;
use serde_json::{Value, json};

/// The part name the bridge serves its admin service under (the launcher's name for it).
pub const PART: &str = "bridge";
/// How often the host's own parts are listed.
const LIST_EVERY: Duration = Duration::from_secs(1);

/// Listings shared by the bridge's threads.
#[derive(Default)]
pub struct Listings {
    /// This host's parts as a JSON array, with a counter bumped whenever it changes.
    local: Mutex<(u64, String)>,
    /// Per peer: its parts, whether its link is up.
    remote: Mutex<BTreeMap<String, (Vec<Value>, bool)>>,
}

impl Listings {
    /// This host's listing if it changed since `seen` (a dialler's last sent counter).
    pub fn local_since(&self, seen: u64) -> Option<(u64, String)> {
        // Asked every round of a link thread's loop. Never wait: the listing thread that
        // holds the lock may be kept off its core by a spinning thread, and the listing can
        // go out next round.
        let l = self.local.try_lock().ok()?;
        (l.0 != seen && l.0 != 0).then(|| l.clone())
    }

    fn set_local(&self, json: String) {
        if let Ok(mut l) = self.local.lock()
            && l.1 != json
        {
            *l = (l.0 + 1, json);
        }
    }

    /// Stores a peer's listing; a malformed one is logged and ignored.
    pub fn set_remote(&self, peer: &str, json: &str) {
        match serde_json::from_str::<Vec<Value>>(json) {
            Ok(parts) => {
                if let Ok(mut r) = self.remote.lock() {
                    r.insert(peer.to_string(), (parts, true));
                }
            }
            Err(e) => tracing::warn!(peer, "part listing from {peer} is not a JSON array: {e}"),
        }
    }

    /// The peer's link went down: its parts are listed as unreachable until it is back.
    pub fn peer_down(&self, peer: &str) {
        if let Ok(mut r) = self.remote.lock()
            && let Some(e) = r.get_mut(peer)
        {
            e.1 = false;
        }
    }

    /// The remote parts, each with `host` set (the peer's name when its part did not say) and
    /// `remote: true`.
    fn remote_parts(&self) -> Vec<Value> {
        let Ok(r) = self.remote.lock() else {
            return Vec::new();
        };
        let mut out = Vec::new();
        for (peer, (parts, up)) in r.iter() {
            for p in parts {
                let mut p = p.clone();
                if p["host"].is_null() {
                    p["host"] = json!(peer);
                }
                if !up {
                    p["state"] = json!("unreachable");
                }
                p["remote"] = json!(true);
                out.push(p);
            }
        }
        out
    }
}

/// Lists this host's parts every [`LIST_EVERY`] until `stop` is set (runs on its own thread).
pub fn list_loop(prefix: String, listings: Arc<Listings>, stop: Arc<AtomicBool>) {
    let admin = match mca_admin::Admin::new(&prefix) {
        Ok(a) => a,
        Err(e) => {
            tracing::warn!("cannot list this host's parts for the peers: {e}");
            return;
        }
    };
    while !stop.load(Ordering::Relaxed) {
        let mine: Vec<_> = admin
            .parts()
            .into_iter()
            .filter(|p| p.name != PART && !p.remote)
            .collect();
        match serde_json::to_string(&mine) {
            Ok(j) => listings.set_local(j),
            Err(e) => tracing::warn!("part listing: {e}"),
        }
        let until = mono_ns() + LIST_EVERY.as_nanos() as u64;
        while mono_ns() < until && !stop.load(Ordering::Relaxed) {
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

/// What the bridge serves under [`PART`].
pub struct Served {
    pub system: String,
    pub host: String,
    pub started_ns: u64,
    pub listings: Arc<Listings>,
    pub relay: Arc<crate::relay::Relay>,
}

impl Served {
    fn answer(&self, bytes: &[u8]) -> AdminResponse {
        let ok = |data| AdminResponse {
            ok: true,
            error: None,
            data,
        };
        match serde_json::from_slice::<AdminRequest>(bytes) {
            Ok(AdminRequest::Info) => ok(json!({
                "part": PART,
                "system": self.system,
                "pid": std::process::id(),
                "host": self.host,
                "state": "running",
                "uptime_s": mono_ns().saturating_sub(self.started_ns) as f64 / 1e9,
                "threads": [],
                "remote": self.remote_parts(),
            })),
            Ok(AdminRequest::Stats) => ok(json!([])),
            // The other host's part answers; its answer, refusal included, is passed on as is.
            Ok(AdminRequest::Remote {
                host,
                part,
                request,
            }) => match self.relay.call(&host, &part, &request) {
                Ok(reply) => serde_json::from_str(&reply).unwrap_or_else(|e| AdminResponse {
                    ok: false,
                    error: Some(format!(
                        "bad answer from part '{part}' on host '{host}': {e}"
                    )),
                    data: Value::Null,
                }),
                Err(why) => AdminResponse {
                    ok: false,
                    error: Some(why),
                    data: Value::Null,
                },
            },
            Ok(other) => AdminResponse {
                ok: false,
                error: Some(format!(
                    "the bridge answers info, stats and remote only, not {other:?}"
                )),
                data: Value::Null,
            },
            Err(e) => AdminResponse {
                ok: false,
                error: Some(format!("bad request: {e}")),
                data: Value::Null,
            },
        }
    }

    fn remote_parts(&self) -> Vec<Value> {
        self.listings.remote_parts()
    }
}

/// Serves admin requests until `stop` is set (runs on its own thread).
pub fn serve_loop(served: Served, transport: Transport, stop: Arc<AtomicBool>) {
    let server = match AdminServer::new(&transport, PART) {
        Ok(s) => s,
        Err(e) => {
            tracing::warn!("admin service unavailable: {e}");
            return;
        }
    };
    while !stop.load(Ordering::Relaxed) {
        let r = server.serve(|bytes| serde_json::to_vec(&served.answer(bytes)).unwrap_or_default());
        if let Err(e) = r {
            tracing::debug!("admin: {e}");
        }
        // Woken by each request; the timeout only bounds how late the stop flag is seen.
        server.wait(Duration::from_millis(20));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn remote_parts_are_marked_with_host_and_reachability() {
        let l = Listings::default();
        assert_eq!(l.local_since(0), None);
        l.set_local("[]".into());
        let (n, j) = l.local_since(0).unwrap();
        assert_eq!(j, "[]");
        assert_eq!(l.local_since(n), None);
        l.set_local("[]".into());
        assert_eq!(
            l.local_since(n),
            None,
            "an unchanged listing is not sent again"
        );

        l.set_remote(
            "ops",
            r#"[{"name":"supervisor","pid":7,"state":"running","host":null,"threads":[]}]"#,
        );
        l.set_remote("robot", "not json");
        let parts = l.remote_parts();
        assert_eq!(parts.len(), 1);
        assert_eq!(parts[0]["host"], "ops");
        assert_eq!(parts[0]["remote"], true);
        assert_eq!(parts[0]["state"], "running");
        l.peer_down("ops");
        assert_eq!(l.remote_parts()[0]["state"], "unreachable");
    }

    #[test]
    fn info_carries_the_remote_listing() {
        let listings = Arc::new(Listings::default());
        listings.set_remote("ops", r#"[{"name":"supervisor","host":"ops"}]"#);
        let s = Served {
            system: "demo".into(),
            host: "robot".into(),
            started_ns: mono_ns(),
            listings,
            relay: crate::relay::Relay::new("robot", &[]).0,
        };
        let r = s.answer(br#"{"op":"info"}"#);
        assert!(r.ok);
        assert_eq!(r.data["host"], "robot");
        assert_eq!(r.data["remote"][0]["name"], "supervisor");
        let r = s.answer(br#"{"op":"graph"}"#);
        assert!(!r.ok);
        assert!(!s.answer(b"garbage").ok);
        // No link to that host: refused with the reason, at once.
        let r = s.answer(
            br#"{"op":"remote","host":"ops","part":"supervisor","request":{"op":"stats"}}"#,
        );
        assert!(!r.ok);
        assert!(r.error.unwrap().contains("no bridge link to host 'ops'"));
    }
}
