//! Stage two's result: a checked system graph with every name resolved to an index.

use std::time::Duration;

use mca_core::{EdgeKind, Interface, ParamSet};

use crate::error::Loc;

pub type PartId = usize;
pub type ModuleId = usize;
pub type GroupId = usize;

/// A whole, valid system.
#[derive(Debug, Clone)]
pub struct System {
    pub name: String,
    pub description: String,
    pub hosts: Vec<Host>,
    pub parts: Vec<Part>,
    pub groups: Vec<Group>,
    pub modules: Vec<ModuleInst>,
    pub connections: Vec<Connection>,
    pub blackboards: Vec<Blackboard>,
}

/// A named blackboard with its writer and readers.
#[derive(Debug, Clone)]
pub struct Blackboard {
    pub name: String,
    pub description: String,
    /// Bytes, as the writer declared.
    pub size: usize,
    /// (module, port) of the writer.
    pub writer: (ModuleId, String),
    pub readers: Vec<(ModuleId, String)>,
}

#[derive(Debug, Clone)]
pub struct Host {
    pub name: String,
    /// Where other hosts' bridges connect to.
    pub address: String,
    /// What this host's bridge binds (`address` unless the config says otherwise).
    pub listen: String,
    /// Mutual-TLS files; `None` means plain TCP, which the checker allows on loopback only.
    pub tls: Option<HostTls>,
    /// How long this host's bridge keeps polling a link (yielding between rounds) after its last
    /// frame, before it naps between rounds: latency against CPU.
    pub hot: std::time::Duration,
}

impl Host {
    /// The bridge's polling time after a frame when the config gives none.
    pub const DEFAULT_HOT: std::time::Duration = std::time::Duration::from_millis(2);
}

/// PEM files of one host for the bridge's mutual TLS, resolved against the config file's folder.
#[derive(Debug, Clone)]
pub struct HostTls {
    pub ca: std::path::PathBuf,
    pub cert: std::path::PathBuf,
    pub key: std::path::PathBuf,
}

impl Host {
    /// Whether `listen` stays on this machine (`127.0.0.0/8`, `::1` or `localhost`).
    pub fn listens_on_loopback(&self) -> bool {
        match self.listen.parse::<std::net::SocketAddr>() {
            Ok(a) => a.ip().is_loopback(),
            Err(_) => self
                .listen
                .rsplit_once(':')
                .is_some_and(|(h, _)| h == "localhost"),
        }
    }
}

/// What the launcher does when a part exits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RestartPolicy {
    Never,
    OnFailure,
    Always,
}

impl RestartPolicy {
    pub fn parse(s: &str) -> Option<RestartPolicy> {
        match s {
            "never" => Some(RestartPolicy::Never),
            "on-failure" => Some(RestartPolicy::OnFailure),
            "always" => Some(RestartPolicy::Always),
            _ => None,
        }
    }
    pub fn as_str(self) -> &'static str {
        match self {
            RestartPolicy::Never => "never",
            RestartPolicy::OnFailure => "on-failure",
            RestartPolicy::Always => "always",
        }
    }
}

/// What a module error means for its part (the supervisor's decision).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorPolicy {
    /// Log it, publish what the module wrote, go on.
    Ignore,
    /// Skip the rest of this module's cycle: its outputs keep last cycle's values.
    SkipCycle,
    /// Stop the part in order (the launcher's restart policy then applies).
    StopPart,
}

impl ErrorPolicy {
    pub fn parse(s: &str) -> Option<ErrorPolicy> {
        match s {
            "ignore" => Some(ErrorPolicy::Ignore),
            "skip-cycle" => Some(ErrorPolicy::SkipCycle),
            "stop-part" => Some(ErrorPolicy::StopPart),
            _ => None,
        }
    }
    pub fn as_str(self) -> &'static str {
        match self {
            ErrorPolicy::Ignore => "ignore",
            ErrorPolicy::SkipCycle => "skip-cycle",
            ErrorPolicy::StopPart => "stop-part",
        }
    }
}

/// An OS process.
#[derive(Debug, Clone)]
pub struct Part {
    pub name: String,
    pub description: String,
    pub host: Option<String>,
    pub restart: RestartPolicy,
    pub max_restarts: u32,
    pub backoff: Duration,
    pub threads: Vec<Thread>,
    pub loc: Loc,
}

/// When a thread runs its cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Trigger {
    /// On absolute deadlines every period.
    Periodic(Duration),
    /// As soon as any input from another part arrives (busy-polling).
    Input,
}

impl Trigger {
    pub fn period(self) -> Option<Duration> {
        match self {
            Trigger::Periodic(d) => Some(d),
            Trigger::Input => None,
        }
    }
}

/// The phase of a periodic thread whose config names none: half a millisecond for cycles of a
/// millisecond or more, else half the cycle. Linux puts its scheduler tick on whole multiples
/// of the tick period (1, 4 or 10 ms) of CLOCK_MONOTONIC, and a tick that interrupts the spin
/// before a deadline makes that cycle late (by ~27 us on the 2-vCPU VMs we measure on); a
/// deadline half-way between two milliseconds never meets a tick boundary.
pub fn default_phase(cycle: Duration) -> Duration {
    const HALF_MS: Duration = Duration::from_micros(500);
    if cycle >= 2 * HALF_MS {
        HALF_MS
    } else {
        cycle / 2
    }
}

/// A thread of a part with its own cycle.
#[derive(Debug, Clone)]
pub struct Thread {
    pub name: String,
    pub trigger: Trigger,
    pub priority: Option<i32>,
    pub cpu: Option<usize>,
    pub spin: Duration,
    /// Deadlines of a periodic thread fall at `k * cycle + phase` on CLOCK_MONOTONIC.
    pub phase: Duration,
    /// Modules in declaration order.
    pub modules: Vec<ModuleId>,
    /// Producers of sensor data before their consumers ("lower modules first").
    pub sense_order: Vec<ModuleId>,
    /// Producers of commands before their consumers ("upper modules first").
    pub control_order: Vec<ModuleId>,
}

/// An element a group exposes, resolved to module elements.
#[derive(Debug, Clone)]
pub struct Exposed {
    pub kind: EdgeKind,
    pub element: String,
    pub targets: Vec<ElemRef>,
}

#[derive(Debug, Clone)]
pub struct Group {
    pub name: String,
    pub description: String,
    pub parent: Option<GroupId>,
    pub exposed: Vec<Exposed>,
}

/// One element of one edge of one module.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ElemRef {
    pub module: ModuleId,
    pub kind: EdgeKind,
    pub element: usize,
}

#[derive(Debug, Clone)]
pub struct ModuleInst {
    pub name: String,
    pub type_name: String,
    pub description: String,
    pub part: PartId,
    pub thread: usize,
    pub group: Option<GroupId>,
    pub params: ParamSet,
    pub interface: Interface,
    pub on_error: ErrorPolicy,
    pub loc: Loc,
}

/// Data flowing from elements of one output edge to elements of one input edge.
#[derive(Debug, Clone)]
pub struct Connection {
    pub from_module: ModuleId,
    pub from_kind: EdgeKind,
    pub to_module: ModuleId,
    pub to_kind: EdgeKind,
    /// (output element, input element) pairs.
    pub pairs: Vec<(usize, usize)>,
    pub delay: bool,
    /// No update for this long: the input is stale (the producer is late or gone).
    pub stale_after: Duration,
    /// No update for this long and the producing process has exited: stale already. Three
    /// producer cycles (at most `stale_after`), so a killed part is noticed at once without
    /// making a merely late producer's input flap.
    pub gone_after: Duration,
    /// As written in the config, for messages and graphs.
    pub text: String,
    pub loc: Loc,
}

impl System {
    pub fn module_by_name(&self, name: &str) -> Option<ModuleId> {
        self.modules.iter().position(|m| m.name == name)
    }
    pub fn part_by_name(&self, name: &str) -> Option<PartId> {
        self.parts.iter().position(|p| p.name == name)
    }

    /// Group path from the outermost group to the module's own, e.g. `["robot", "arm"]`.
    pub fn group_path(&self, group: Option<GroupId>) -> Vec<GroupId> {
        let mut path = Vec::new();
        let mut g = group;
        while let Some(id) = g {
            if path.contains(&id) {
                break;
            }
            path.push(id);
            g = self.groups[id].parent;
        }
        path.reverse();
        path
    }

    /// Parts that run on `host` (parts without a host run on every host's default, `None`).
    pub fn parts_on_host<'a>(&'a self, host: Option<&'a str>) -> impl Iterator<Item = PartId> + 'a {
        self.parts
            .iter()
            .enumerate()
            .filter(move |(_, p)| host.is_none() || p.host.as_deref() == host)
            .map(|(i, _)| i)
    }

    /// Blackboard bindings of a module: (port, blackboard name, size, writes?).
    pub fn blackboard_ports(&self, module: ModuleId) -> Vec<(String, String, usize, bool)> {
        let mut out = Vec::new();
        for b in &self.blackboards {
            if b.writer.0 == module {
                out.push((b.writer.1.clone(), b.name.clone(), b.size, true));
            }
            for (m, port) in &b.readers {
                if *m == module {
                    out.push((port.clone(), b.name.clone(), b.size, false));
                }
            }
        }
        out
    }

    /// Connections whose producer runs in another part than the consumer.
    pub fn is_cross_part(&self, c: &Connection) -> bool {
        self.modules[c.from_module].part != self.modules[c.to_module].part
    }
}
