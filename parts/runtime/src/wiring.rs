//! Turns the checked system graph into per-thread plans: which module reads which elements from
//! where (same thread, another thread of the part, another part), resolved to contiguous runs of
//! indices once so a cycle copies slices and never looks up names.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};

use mca_config::{ErrorPolicy, ModuleId, PartId, System};
use mca_core::{EdgeKind, Module, ParamSet};

/// Latest value of an output edge shared between threads of one part.
#[derive(Debug, Default)]
pub struct Slot {
    pub inner: Mutex<SlotData>,
}

#[derive(Debug, Default, Clone)]
pub struct SlotData {
    pub values: Vec<f64>,
    pub stamp_ns: u64,
}

/// Where an input run reads from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// A module of the same thread (local index), its output of this kind.
    Local { module: usize, kind: EdgeKind },
    /// A cross-thread slot of this thread (index into the thread's slot inputs).
    Slot(usize),
    /// A remote edge (index into the thread's subscribers).
    Remote(usize),
}

/// A contiguous run of input elements copied from a contiguous run of source elements.
#[derive(Debug, Clone)]
pub struct InputRun {
    pub kind: EdgeKind,
    pub dst: usize,
    pub src: usize,
    pub len: usize,
    pub source: Source,
    pub stale_after_ns: u64,
    /// Stale already after this long when the producing process has exited (remote sources).
    pub gone_after_ns: u64,
}

/// One module of a thread with its plan.
pub struct ModulePlan {
    pub id: ModuleId,
    pub name: String,
    pub module: Box<dyn Module>,
    pub params: ParamSet,
    pub on_error: ErrorPolicy,
    pub widths: [usize; 4],
    pub runs: Vec<InputRun>,
    /// Output kinds that other threads or parts read: (kind, slot outputs, publisher indices).
    pub slot_outputs: Vec<(EdgeKind, Arc<Slot>)>,
    pub remote_outputs: Vec<(EdgeKind, usize)>,
    /// Blackboard bindings: (port, blackboard, size, writes?).
    pub blackboards: Vec<(String, String, usize, bool)>,
}

/// Everything a thread needs, built on the part's main thread and moved into the thread.
pub struct ThreadPlan {
    pub part: String,
    pub name: String,
    pub trigger: mca_config::Trigger,
    pub priority: Option<i32>,
    pub cpu: Option<usize>,
    pub spin_ns: u64,
    /// Deadlines fall at `k * period + phase_ns` on CLOCK_MONOTONIC.
    pub phase_ns: u64,
    pub modules: Vec<ModulePlan>,
    /// Local indices in sense and control order.
    pub sense_order: Vec<usize>,
    pub control_order: Vec<usize>,
    /// Service names of remote outputs to subscribe to.
    pub subscriptions: Vec<String>,
    /// Service names and widths of outputs to publish.
    pub publications: Vec<(String, usize)>,
    /// Cross-thread slots read by this thread.
    pub slot_inputs: Vec<Arc<Slot>>,
}

/// The iceoryx2 service name of an output edge.
pub fn service_name(prefix: &str, system: &str, module: &str, kind: EdgeKind) -> String {
    format!("{prefix}/{system}/{module}/{kind}")
}

/// Builds the thread plans of one part from already-constructed module instances.
pub fn plan_part(
    sys: &System,
    part: PartId,
    prefix: &str,
    mut instances: BTreeMap<ModuleId, Box<dyn Module>>,
) -> Vec<ThreadPlan> {
    let p = &sys.parts[part];
    // Global module id -> (thread, local index) for modules of this part.
    let mut place: BTreeMap<ModuleId, (usize, usize)> = BTreeMap::new();
    for (ti, t) in p.threads.iter().enumerate() {
        for (li, &m) in t.modules.iter().enumerate() {
            place.insert(m, (ti, li));
        }
    }
    let mut plans: Vec<ThreadPlan> = p
        .threads
        .iter()
        .map(|t| ThreadPlan {
            part: p.name.clone(),
            name: t.name.clone(),
            trigger: t.trigger,
            priority: t.priority,
            cpu: t.cpu,
            spin_ns: t.spin.as_nanos() as u64,
            phase_ns: t.phase.as_nanos() as u64,
            modules: Vec::new(),
            sense_order: t
                .sense_order
                .iter()
                .filter_map(|m| place.get(m).map(|x| x.1))
                .collect(),
            control_order: t
                .control_order
                .iter()
                .filter_map(|m| place.get(m).map(|x| x.1))
                .collect(),
            subscriptions: Vec::new(),
            publications: Vec::new(),
            slot_inputs: Vec::new(),
        })
        .collect();
    for (ti, t) in p.threads.iter().enumerate() {
        for &m in &t.modules {
            let mi = &sys.modules[m];
            let Some(module) = instances.remove(&m) else {
                continue;
            };
            let w = |k: EdgeKind| mi.interface.edge(k).width();
            plans[ti].modules.push(ModulePlan {
                id: m,
                name: mi.name.clone(),
                module,
                params: mi.params.clone(),
                on_error: mi.on_error,
                widths: [
                    w(EdgeKind::ControlIn),
                    w(EdgeKind::ControlOut),
                    w(EdgeKind::SensorIn),
                    w(EdgeKind::SensorOut),
                ],
                runs: Vec::new(),
                slot_outputs: Vec::new(),
                remote_outputs: Vec::new(),
                blackboards: sys.blackboard_ports(m),
            });
        }
    }

    // Shared slots per (producer, kind), publishers per (producer, kind), subscribers per (thread, service).
    let mut slots: BTreeMap<(ModuleId, EdgeKind), Arc<Slot>> = BTreeMap::new();
    let mut slot_in_index: BTreeMap<(usize, ModuleId, EdgeKind), usize> = BTreeMap::new();
    let mut pub_index: BTreeMap<(ModuleId, EdgeKind), usize> = BTreeMap::new();
    let mut sub_index: BTreeMap<(usize, String), usize> = BTreeMap::new();

    for c in &sys.connections {
        let producer_here = place.get(&c.from_module).copied();
        let consumer_here = place.get(&c.to_module).copied();
        let from = &sys.modules[c.from_module];
        match (producer_here, consumer_here) {
            (Some((pt, pl)), Some((ct, cl))) if pt == ct => {
                push_runs(
                    &mut plans[ct].modules[cl].runs,
                    c,
                    Source::Local {
                        module: pl,
                        kind: c.from_kind,
                    },
                );
            }
            (Some((pt, pl)), Some((ct, cl))) => {
                let slot = slots
                    .entry((c.from_module, c.from_kind))
                    .or_insert_with(|| {
                        let s = Arc::new(Slot::default());
                        plans[pt].modules[pl]
                            .slot_outputs
                            .push((c.from_kind, s.clone()));
                        s
                    })
                    .clone();
                let idx = *slot_in_index
                    .entry((ct, c.from_module, c.from_kind))
                    .or_insert_with(|| {
                        plans[ct].slot_inputs.push(slot);
                        plans[ct].slot_inputs.len() - 1
                    });
                push_runs(&mut plans[ct].modules[cl].runs, c, Source::Slot(idx));
            }
            (Some((pt, pl)), None) => {
                pub_index
                    .entry((c.from_module, c.from_kind))
                    .or_insert_with(|| {
                        let name = service_name(prefix, &sys.name, &from.name, c.from_kind);
                        let width = from.interface.edge(c.from_kind).width();
                        plans[pt].publications.push((name, width));
                        let i = plans[pt].publications.len() - 1;
                        plans[pt].modules[pl].remote_outputs.push((c.from_kind, i));
                        i
                    });
            }
            (None, Some((ct, cl))) => {
                let name = service_name(prefix, &sys.name, &from.name, c.from_kind);
                let idx = *sub_index.entry((ct, name.clone())).or_insert_with(|| {
                    plans[ct].subscriptions.push(name);
                    plans[ct].subscriptions.len() - 1
                });
                push_runs(&mut plans[ct].modules[cl].runs, c, Source::Remote(idx));
            }
            (None, None) => {}
        }
    }
    plans
}

/// Merges a connection's element pairs into contiguous runs.
fn push_runs(runs: &mut Vec<InputRun>, c: &mca_config::Connection, source: Source) {
    let mut pairs = c.pairs.clone();
    pairs.sort_by_key(|&(_, d)| d);
    let stale_after_ns = c.stale_after.as_nanos() as u64;
    let gone_after_ns = c.gone_after.as_nanos() as u64;
    let mut cur: Option<InputRun> = None;
    for (s, d) in pairs {
        match &mut cur {
            Some(r) if r.src + r.len == s && r.dst + r.len == d => r.len += 1,
            _ => {
                if let Some(r) = cur.take() {
                    runs.push(r);
                }
                cur = Some(InputRun {
                    kind: c.to_kind,
                    dst: d,
                    src: s,
                    len: 1,
                    source,
                    stale_after_ns,
                    gone_after_ns,
                });
            }
        }
    }
    runs.extend(cur);
}
