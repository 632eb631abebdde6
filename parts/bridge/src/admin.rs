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
//! [`Relay`](crate::relay::Relay); their answers are put off, not waited for, so `ls` and
//! other calls are answered while one waits for a slow host.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use mca_runtime::Transport;
use mca_runtime::admin::{AdminRequest, AdminResponse};
use mca_runtime::admin_transport::{AdminServer, Reply};
use mca_runtime::clock::mono_ns;
use serde_json::{Value, json};

use crate::relay::Call;

/// The part name the bridge serves its admin service under (the launcher's name for it).
pub const PART: &str = "bridge";
/// How often the host's own parts are listed.
const LIST_EVERY: Duration = Duration::from_secs(1);
/// How often a call waiting for another host is looked at (its answer comes from a link thread,
/// which does not ring the admin thread's bell).
const REMOTE_POLL: Duration = Duration::from_millis(1);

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

/// The bridge's answer to one request: at once, or once another host has answered.
enum Answer {
    Now(AdminResponse),
    Remote(Call),
}

/// The other host's part answers; its answer, refusal included, is passed on as is.
fn remote_response(call: &Call, answer: Result<String, String>) -> AdminResponse {
    match answer {
        Ok(reply) => serde_json::from_str(&reply).unwrap_or_else(|e| AdminResponse {
            ok: false,
            error: Some(format!(
                "bad answer from part '{}' on host '{}': {e}",
                call.part, call.host
            )),
            data: Value::Null,
        }),
        Err(why) => AdminResponse {
            ok: false,
            error: Some(why),
            data: Value::Null,
        },
    }
}

fn to_bytes(r: &AdminResponse) -> Vec<u8> {
    serde_json::to_vec(r).unwrap_or_default()
}

impl Served {
    fn answer(&self, bytes: &[u8]) -> Answer {
        let now = Answer::Now;
        let ok = |data| {
            now(AdminResponse {
                ok: true,
                error: None,
                data,
            })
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
            Ok(AdminRequest::Remote {
                host,
                part,
                request,
            }) => match self.relay.start(&host, &part, &request) {
                Ok(call) => Answer::Remote(call),
                Err(why) => now(AdminResponse {
                    ok: false,
                    error: Some(why),
                    data: Value::Null,
                }),
            },
            Ok(other) => now(AdminResponse {
                ok: false,
                error: Some(format!(
                    "the bridge answers info, stats and remote only, not {other:?}"
                )),
                data: Value::Null,
            }),
            Err(e) => now(AdminResponse {
                ok: false,
                error: Some(format!("bad request: {e}")),
                data: Value::Null,
            }),
        }
    }

    /// The answer as the admin server sends it: a remote call is looked at on every round of
    /// the serving loop until its answer is there or its time is up.
    fn reply(&self, bytes: &[u8]) -> Reply {
        match self.answer(bytes) {
            Answer::Now(r) => Reply::Now(to_bytes(&r)),
            Answer::Remote(call) => {
                let relay = self.relay.clone();
                Reply::Later(Box::new(move || {
                    relay
                        .poll(&call)
                        .map(|a| to_bytes(&remote_response(&call, a)))
                }))
            }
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
        if let Err(e) = server.serve_deferred(|bytes| served.reply(bytes)) {
            tracing::debug!("admin: {e}");
        }
        // Woken by each request; the timeout bounds how late the stop flag is seen, and how
        // late an answer from another host is passed on.
        server.wait(if server.deferred() > 0 {
            REMOTE_POLL
        } else {
            Duration::from_millis(20)
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::Message;

    impl Answer {
        fn now(self) -> AdminResponse {
            match self {
                Answer::Now(r) => r,
                Answer::Remote(c) => panic!("a call to {} went out", c.host),
            }
        }
    }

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
        let r = s.answer(br#"{"op":"info"}"#).now();
        assert!(r.ok);
        assert_eq!(r.data["host"], "robot");
        assert_eq!(r.data["remote"][0]["name"], "supervisor");
        let r = s.answer(br#"{"op":"graph"}"#).now();
        assert!(!r.ok);
        assert!(!s.answer(b"garbage").now().ok);
        // No link to that host: refused with the reason, at once.
        let r = s
            .answer(br#"{"op":"remote","host":"ops","part":"supervisor","request":{"op":"stats"}}"#)
            .now();
        assert!(!r.ok);
        assert!(r.error.unwrap().contains("no bridge link to host 'ops'"));
    }

    #[test]
    fn a_remote_call_is_answered_later_and_holds_nothing_up() {
        let (relay, _jobs) = crate::relay::Relay::new("robot", &["ops".into()]);
        let s = Served {
            system: "demo".into(),
            host: "robot".into(),
            started_ns: mono_ns(),
            listings: Arc::new(Listings::default()),
            relay: relay.clone(),
        };
        let Reply::Later(mut later) = s
            .reply(br#"{"op":"remote","host":"ops","part":"supervisor","request":{"op":"stats"}}"#)
        else {
            panic!("a remote call is answered later");
        };
        assert_eq!(later(), None, "no answer from ops yet");
        let Reply::Now(info) = s.reply(br#"{"op":"info"}"#) else {
            panic!("info is answered at once");
        };
        assert!(serde_json::from_slice::<AdminResponse>(&info).unwrap().ok);
        let Some(Message::AdminCall { id, part, .. }) = relay.next_frame("ops") else {
            panic!("the call goes out to ops");
        };
        assert_eq!(part, "supervisor");
        assert!(relay.received(
            "ops",
            &Message::AdminReply {
                id,
                reply: r#"{"ok":true,"error":null,"data":[3]}"#.into()
            }
        ));
        let r: AdminResponse = serde_json::from_slice(&later().expect("answered")).unwrap();
        assert!(r.ok);
        assert_eq!(r.data, json!([3]));
        assert!(!relay.awaiting("ops"));
    }
}
