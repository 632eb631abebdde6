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
    /// To each peer that consumes something of ours (one dialled link each).
    pub outgoing: Vec<(Host, Direction)>,
    /// From each peer that produces something we consume (one accepted link each).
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

/// Whether any edge or blackboard crosses hosts (the launcher starts a bridge only then).
pub fn has_crossings(sys: &System) -> bool {
    !crossings(sys).is_empty() || !board_crossings(sys).is_empty()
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
    for peer in sys.hosts.iter().filter(|h| h.name != host) {
        let out = direction(sys, host, &peer.name);
        if !out.edges.is_empty() || !out.boards.is_empty() {
            outgoing.push((peer.clone(), out));
        }
        let inc = direction(sys, &peer.name, host);
        if !inc.edges.is_empty() || !inc.boards.is_empty() {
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
