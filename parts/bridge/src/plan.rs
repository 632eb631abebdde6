//! Which edges cross which way: both bridges of a pair derive the same lists from the same config,
//! so a sample on the wire names its edge by index, never by string, and each side builds the
//! iceoryx2 service name under its own prefix (the two hosts' prefixes may differ).
//!
//! A blackboard crosses from its writer's host to every other host one of its readers is on.

use std::collections::BTreeSet;

use mca_blackboard::{BlackboardError, BlackboardSet};
use mca_config::{Host, System};
use mca_core::EdgeKind;
use mca_runtime::wiring::service_name;

/// One output edge carried from one host to another.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CrossEdge {
    /// Producer module name.
    pub module: String,
    pub kind: EdgeKind,
    /// Elements per sample.
    pub width: usize,
}

impl CrossEdge {
    /// The iceoryx2 service of this edge under a host's own prefix.
    pub fn service(&self, prefix: &str, system: &str) -> String {
        service_name(prefix, system, &self.module, self.kind)
    }
}

/// One blackboard carried from its writer's host to a host of some of its readers.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CrossBoard {
    pub name: String,
    /// Bytes, as the writer declared.
    pub size: usize,
}

/// The edges and blackboards one host sends to one peer, in the order both derive.
#[derive(Debug, Clone)]
pub struct Direction {
    pub from: String,
    pub to: String,
    pub edges: Vec<CrossEdge>,
    pub boards: Vec<CrossBoard>,
}

impl Direction {
    /// Opens this direction's blackboards under `prefix` with `open` (readers on the sending
    /// side, writers on the receiving side), with the set they belong to; none without boards.
    pub fn open_boards<T>(
        &self,
        prefix: &str,
        open: impl Fn(&BlackboardSet, &CrossBoard) -> Result<T, BlackboardError>,
    ) -> Result<(Option<BlackboardSet>, Vec<T>), String> {
        if self.boards.is_empty() {
            return Ok((None, Vec::new()));
        }
        let set = BlackboardSet::new(prefix).map_err(|e| e.to_string())?;
        let boards = self
            .boards
            .iter()
            .map(|b| open(&set, b))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| e.to_string())?;
        Ok((Some(set), boards))
    }

    /// Whether this direction carries nothing (a link for admin calls and listings only).
    pub fn is_empty(&self) -> bool {
        self.edges.is_empty() && self.boards.is_empty()
    }

    /// A digest of the edge list, exchanged at connect so bridges started from different configs
    /// refuse each other instead of mixing up edge indices. FNV-1a: a checksum, not security.
    pub fn layout(&self) -> u64 {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        let mut eat = |b: &[u8]| {
            for &x in b {
                h ^= u64::from(x);
                h = h.wrapping_mul(0x0000_0100_0000_01b3);
            }
        };
        eat(self.from.as_bytes());
        eat(b"->");
        eat(self.to.as_bytes());
        for e in &self.edges {
            eat(format!("|{}.{}:{}", e.module, e.kind, e.width).as_bytes());
        }
        for b in &self.boards {
            eat(format!("|bb {}:{}", b.name, b.size).as_bytes());
        }
        h
    }
}

/// What one host's bridge does.
#[derive(Debug, Clone)]
pub struct BridgePlan {
    pub system: String,
    pub host: Host,
    /// To each peer that consumes something of ours (one dialled link each), and to each peer
    /// whose name sorts after ours with which nothing crosses either way (an empty direction: the link
    /// carries admin calls and listings only).
    pub outgoing: Vec<(Host, Direction)>,
    /// From each peer that produces something we consume (one accepted link each), and from
    /// each peer whose name sorts before ours with which nothing crosses (empty, as above).
    pub incoming: Vec<(Host, Direction)>,
}

/// Why a bridge plan cannot be made.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// The host is not in the config.
    #[error("no host '{name}' in this system (hosts: {known})")]
    UnknownHost { name: String, known: String },
    /// A blackboard that crosses hosts does not fit in one frame.
    #[error(
        "blackboard '{name}' of {size} bytes is read on another host than its writer's, but the bridge carries at most {max} bytes per version"
    )]
    BoardTooLarge {
        name: String,
        size: usize,
        max: usize,
    },
}

/// Largest blackboard the bridge carries: one version per frame.
pub const MAX_BOARD: usize =
    crate::frame::MAX_PAYLOAD - (crate::frame::BOARD_HEAD - crate::frame::HEADER_LEN);

/// Every (writer host, reader host, blackboard, size) that crosses hosts, sorted, no repeats.
fn board_crossings(sys: &System) -> BTreeSet<(String, String, String, usize)> {
    let host_of = |m: usize| sys.parts[sys.modules[m].part].host.as_ref();
    let mut set = BTreeSet::new();
    for b in &sys.blackboards {
        let Some(hw) = host_of(b.writer.0) else {
            continue;
        };
        for (r, _) in &b.readers {
            if let Some(hr) = host_of(*r)
                && hr != hw
            {
                set.insert((hw.clone(), hr.clone(), b.name.clone(), b.size));
            }
        }
    }
    set
}

/// Every (producer host, consumer host, edge) that crosses hosts, sorted and without repeats.
/// Parts without a host are not bridged: they run on whichever machine starts them unfiltered.
fn crossings(sys: &System) -> BTreeSet<(String, String, String, u8, usize)> {
    let mut set = BTreeSet::new();
    for c in &sys.connections {
        let (from, to) = (&sys.modules[c.from_module], &sys.modules[c.to_module]);
        let (Some(hf), Some(ht)) = (&sys.parts[from.part].host, &sys.parts[to.part].host) else {
            continue;
        };
        if hf != ht {
            let width = from.interface.edge(c.from_kind).width();
            set.insert((
                hf.clone(),
                ht.clone(),
                from.name.clone(),
                kind_index(c.from_kind),
                width,
            ));
        }
    }
    set
}

fn kind_index(k: EdgeKind) -> u8 {
    match k {
        EdgeKind::ControlIn => 0,
        EdgeKind::ControlOut => 1,
        EdgeKind::SensorIn => 2,
        EdgeKind::SensorOut => 3,
    }
}

const KINDS: [EdgeKind; 4] = [
    EdgeKind::ControlIn,
    EdgeKind::ControlOut,
    EdgeKind::SensorIn,
    EdgeKind::SensorOut,
];

fn direction(sys: &System, from: &str, to: &str) -> Direction {
    let edges = crossings(sys)
        .into_iter()
        .filter(|(f, t, ..)| f == from && t == to)
        .map(|(_, _, module, k, width)| CrossEdge {
            module,
            kind: KINDS[usize::from(k)],
            width,
        })
        .collect();
    let boards = board_crossings(sys)
        .into_iter()
        .filter(|(f, t, ..)| f == from && t == to)
        .map(|(_, _, name, size)| CrossBoard { name, size })
        .collect();
    Direction {
        from: from.to_string(),
        to: to.to_string(),
        edges,
        boards,
    }
}

/// Hosts that run at least one part: the hosts a bridge runs on.
fn hosts_with_parts(sys: &System) -> Vec<&Host> {
    sys.hosts
        .iter()
        .filter(|h| sys.parts.iter().any(|p| p.host.as_ref() == Some(&h.name)))
        .collect()
}

/// Whether the launcher starts a bridge: when parts run on two hosts or more. Every such pair is
/// linked, whether or not anything crosses between them, so each host's admin tool lists and
/// reaches every other host's parts.
pub fn needs_bridge(sys: &System) -> bool {
    hosts_with_parts(sys).len() >= 2
}

/// The plan of `host`'s bridge.
pub fn plan(sys: &System, host: &str) -> Result<BridgePlan, PlanError> {
    let me = sys
        .hosts
        .iter()
        .find(|h| h.name == host)
        .ok_or_else(|| PlanError::UnknownHost {
            name: host.to_string(),
            known: sys
                .hosts
                .iter()
                .map(|h| h.name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
        })?;
    if let Some((.., name, size)) = board_crossings(sys)
        .into_iter()
        .find(|(.., size)| *size > MAX_BOARD)
    {
        return Err(PlanError::BoardTooLarge {
            name,
            size,
            max: MAX_BOARD,
        });
    }
    let mut outgoing = Vec::new();
    let mut incoming = Vec::new();
    let running = hosts_with_parts(sys);
    let me_runs = running.iter().any(|h| h.name == host);
    for peer in sys.hosts.iter().filter(|h| h.name != host) {
        let out = direction(sys, host, &peer.name);
        let inc = direction(sys, &peer.name, host);
        let (sends, receives) = (!out.is_empty(), !inc.is_empty());
        // Nothing crosses, yet both hosts run parts: a link for admin calls and listings alone,
        // dialled by the host whose name sorts first (both sides derive the same choice).
        let admin_only =
            !sends && !receives && me_runs && running.iter().any(|h| h.name == peer.name);
        if sends || (admin_only && host < peer.name.as_str()) {
            outgoing.push((peer.clone(), out));
        }
        if receives || (admin_only && host > peer.name.as_str()) {
            incoming.push((peer.clone(), inc));
        }
    }
    Ok(BridgePlan {
        system: sys.name.clone(),
        host: me.clone(),
        outgoing,
        incoming,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn registry() -> mca_core::Registry {
        let mut r = mca_core::Registry::new();
        mca_demo_modules::register(&mut r).expect("demo modules register");
        r
    }

    /// Hosts robot, ops and vision (and an idle spare); the plant on robot, a controller on
    /// `pid_host`, a supervisor on vision; `edges` wires them.
    fn system(pid_host: &str, edges: &str) -> System {
        let text = format!(
            "[system]\nname = \"t\"\n\
             [hosts.robot]\naddress = \"127.0.0.1:7801\"\n\
             [hosts.ops]\naddress = \"127.0.0.1:7802\"\n\
             [hosts.vision]\naddress = \"127.0.0.1:7803\"\n\
             [hosts.spare]\naddress = \"127.0.0.1:7804\"\n\
             [parts.p]\nhost = \"robot\"\n[parts.p.threads.main]\ncycle = \"1ms\"\n\
             [parts.c]\nhost = \"{pid_host}\"\n[parts.c.threads.main]\ncycle = \"10ms\"\n\
             [parts.s]\nhost = \"vision\"\n[parts.s.threads.main]\ncycle = \"100ms\"\n\
             [modules.plant]\ntype = \"demo.plant\"\npart = \"p\"\n\
             [modules.pid]\ntype = \"demo.pid\"\npart = \"c\"\n\
             [modules.sup]\ntype = \"demo.supervisor\"\npart = \"s\"\n{edges}"
        );
        mca_config::load_str("t.toml", &text, &registry()).expect("valid config")
    }

    /// (peer, edges and boards carried) by peer name.
    fn peers(v: &[(Host, Direction)]) -> Vec<(&str, usize)> {
        let mut p: Vec<_> = v
            .iter()
            .map(|(h, d)| (h.name.as_str(), d.edges.len() + d.boards.len()))
            .collect();
        p.sort();
        p
    }

    const PLANT_TO_PID: &str = "[[edges]]\nfrom = \"plant.sensor_out\"\nto = \"pid.sensor_in\"\n";

    #[test]
    fn hosts_with_nothing_crossing_get_an_admin_link_dialled_by_the_first_name() {
        let sys = system("ops", PLANT_TO_PID);
        assert!(needs_bridge(&sys));
        // robot -> ops carries the plant's sensor output; vision exchanges nothing with either.
        let robot = plan(&sys, "robot").expect("robot plan");
        assert_eq!(peers(&robot.outgoing), [("ops", 1), ("vision", 0)]);
        assert!(robot.incoming.is_empty());
        let ops = plan(&sys, "ops").expect("ops plan");
        assert_eq!(peers(&ops.incoming), [("robot", 1)]);
        assert_eq!(peers(&ops.outgoing), [("vision", 0)]);
        let vision = plan(&sys, "vision").expect("vision plan");
        assert_eq!(peers(&vision.incoming), [("ops", 0), ("robot", 0)]);
        assert!(vision.outgoing.is_empty());
        // A host without parts runs no bridge: nobody dials it, nor does it get a plan's links.
        let spare = plan(&sys, "spare").expect("spare plan");
        assert!(spare.outgoing.is_empty() && spare.incoming.is_empty());
        // Both ends of every link agree on its layout, empty or not.
        for (from, to) in [("robot", "ops"), ("robot", "vision"), ("ops", "vision")] {
            let d = plan(&sys, from).expect("plan");
            let a = plan(&sys, to).expect("plan");
            let out = d
                .outgoing
                .iter()
                .find(|(h, _)| h.name == to)
                .map(|(_, d)| d.layout());
            let inc = a
                .incoming
                .iter()
                .find(|(h, _)| h.name == from)
                .map(|(_, d)| d.layout());
            assert!(out.is_some() && out == inc, "{from} -> {to}");
        }
    }

    #[test]
    fn a_link_that_carries_something_is_dialled_by_the_sender_whatever_the_names() {
        // vision -> robot (the supervisor's setpoint to the plant's host) and nothing else
        // across: vision dials though "robot" sorts first, and ops (no parts) has no links.
        let sys = system(
            "robot",
            "[[edges]]\nfrom = \"sup.control_out.setpoint\"\nto = \"pid.control_in.setpoint\"\n",
        );
        let robot = plan(&sys, "robot").expect("robot plan");
        assert_eq!(peers(&robot.incoming), [("vision", 1)]);
        assert!(robot.outgoing.is_empty());
        let vision = plan(&sys, "vision").expect("vision plan");
        assert_eq!(peers(&vision.outgoing), [("robot", 1)]);
        assert!(vision.incoming.is_empty());
        let ops = plan(&sys, "ops").expect("ops plan");
        assert!(ops.outgoing.is_empty() && ops.incoming.is_empty());
    }

    #[test]
    fn one_host_with_parts_needs_no_bridge() {
        let text = "[system]\nname = \"t\"\n[hosts.robot]\naddress = \"127.0.0.1:7801\"\n\
                    [hosts.ops]\naddress = \"127.0.0.1:7802\"\n\
                    [parts.p]\nhost = \"robot\"\n[parts.p.threads.main]\ncycle = \"1ms\"\n\
                    [modules.plant]\ntype = \"demo.plant\"\npart = \"p\"\n";
        let sys = mca_config::load_str("t.toml", text, &registry()).expect("valid config");
        assert!(!needs_bridge(&sys));
        let robot = plan(&sys, "robot").expect("robot plan");
        assert!(robot.outgoing.is_empty() && robot.incoming.is_empty());
    }
}
