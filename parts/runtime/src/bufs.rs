//! Per-module edge memory of a running thread, and which edges go zero-copy.
//!
//! Every edge has a buffer in [`Bufs`]. An input fed whole by one remote producer is read in the
//! received sample instead (the buffer then only keeps its stale flags, and its values for the
//! time before the first sample); an output that feeds only other parts is written in a loaned
//! sample (the buffer then holds its values only while no sample is loaned).

use mca_core::EdgeKind;

use crate::transport::{EdgePublisher, EdgeSubscriber, Loan};
use crate::wiring::{Source, ThreadPlan};

pub(crate) const CI: usize = 0;
pub(crate) const CO: usize = 1;
pub(crate) const SI: usize = 2;
pub(crate) const SO: usize = 3;

/// Per-module edge memory of a running thread.
pub(crate) struct Bufs {
    pub(crate) edge: [Vec<f64>; 4],
    pub(crate) stale: [Vec<bool>; 4],
    /// Monotonic ns of the last successful write of each output (0: never).
    pub(crate) stamp: [u64; 4],
    /// The module wrote the output this cycle (MCA2's changed flag).
    pub(crate) written: [bool; 4],
    /// When each output was last sent to another thread or part.
    pub(crate) sent: [u64; 4],
    /// Zero-copy inputs: the subscriber whose newest sample *is* this input edge (one remote
    /// producer feeds the whole edge, element for element), read in place instead of copied.
    pub(crate) direct_in: [Option<usize>; 4],
    /// Zero-copy outputs: the publisher whose loaned sample the module writes in place (the
    /// output feeds only other parts). While that publisher holds a loan, the loan holds the
    /// edge's values and `edge` is out of date.
    pub(crate) loaned_out: [Option<usize>; 4],
    /// The loaned samples of zero-copy outputs.
    pub(crate) loans: [Option<Loan>; 4],
}

/// See [`Bufs::input`]; by field, so the output edges can be borrowed beside it.
#[inline]
pub(crate) fn input_of<'a>(
    direct: Option<usize>,
    own: &'a [f64],
    subs: &'a [EdgeSubscriber],
) -> &'a [f64] {
    match direct.and_then(|i| subs.get(i)).and_then(|s| s.values()) {
        Some(v) if v.len() == own.len() => v,
        _ => own,
    }
}

impl Bufs {
    /// Buffers for every module of a plan, zero-copy edges marked.
    pub(crate) fn for_plan(plan: &ThreadPlan) -> Vec<Bufs> {
        let mut bufs: Vec<Bufs> = plan
            .modules
            .iter()
            .map(|m| Bufs {
                edge: m.widths.map(|w| vec![0.0; w]),
                stale: m.widths.map(|w| vec![true; w]),
                stamp: [0; 4],
                written: [false; 4],
                sent: [0; 4],
                direct_in: [None; 4],
                loaned_out: [None; 4],
                loans: [None, None, None, None],
            })
            .collect();
        zero_copy_plan(plan, &mut bufs);
        bufs
    }

    /// The values of input `k`: the newest sample itself for a zero-copy input that has one of
    /// the right width, else the own buffer (which then holds the last values and stale flags).
    #[inline]
    pub(crate) fn input<'a>(&'a self, k: usize, subs: &'a [EdgeSubscriber]) -> &'a [f64] {
        input_of(self.direct_in[k], &self.edge[k], subs)
    }

    /// The current values of output `k` (the loan's, while one is held).
    #[inline]
    pub(crate) fn output(&self, k: usize) -> &[f64] {
        match &self.loans[k] {
            Some(l) => l.values(),
            None => &self.edge[k],
        }
    }

    /// The publisher of zero-copy output `k` while it holds a loan for it: the one to
    /// [`EdgePublisher::reclaim`] at the module's first write.
    #[inline]
    pub(crate) fn loaned_publisher<'p>(
        &self,
        k: usize,
        pubs: &'p [EdgePublisher],
    ) -> Option<&'p EdgePublisher> {
        self.loans[k].as_ref()?;
        self.loaned_out[k].and_then(|pi| pubs.get(pi))
    }

    /// Loans samples for zero-copy outputs that have none (at start, or after a failed loan).
    #[inline]
    pub(crate) fn prepare_loans(&mut self, pubs: &mut [EdgePublisher]) {
        for k in [CO, SO] {
            if self.loans[k].is_none()
                && let Some(p) = self.loaned_out[k].and_then(|pi| pubs.get_mut(pi))
            {
                self.loans[k] = p.loan(&self.edge[k]);
            }
        }
    }
}

/// Decides which edges go zero-copy. An input fed whole by one remote producer, element `i`
/// from element `i`, is read in the received sample. An output that feeds only other parts is
/// written in a loaned sample; one read in this part (by a module of this thread or through a
/// slot) keeps its buffer, which those readers read during the cycle.
fn zero_copy_plan(plan: &ThreadPlan, bufs: &mut [Bufs]) {
    for (li, m) in plan.modules.iter().enumerate() {
        for kind in [EdgeKind::ControlIn, EdgeKind::SensorIn] {
            let k = kind.index();
            let mut runs = m.runs.iter().filter(|r| r.kind == kind);
            if let (Some(r), None) = (runs.next(), runs.next())
                && let Source::Remote(i) = r.source
                && r.src == 0
                && r.dst == 0
                && r.len == m.widths[k]
                && r.len > 0
            {
                bufs[li].direct_in[k] = Some(i);
            }
        }
        for &(kind, pi) in &m.remote_outputs {
            let read_here = m.slot_outputs.iter().any(|(sk, _)| *sk == kind)
                || plan.modules.iter().any(|other| {
                    other
                        .runs
                        .iter()
                        .any(|r| r.source == Source::Local { module: li, kind })
                });
            if !read_here && m.widths[kind.index()] > 0 {
                bufs[li].loaned_out[kind.index()] = Some(pi);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::*;

    /// `ping` (part a) feeds `echo` in part b and `local` beside it; `echo` answers `ping`.
    const SYSTEM: &str = r#"
[system]
name = "zc"
[parts.a.threads.main]
cycle = "input"
[parts.b.threads.main]
cycle = "input"
[modules.ping]
type = "bench.ping"
part = "a"
params = { width = 4 }
[modules.local]
type = "bench.echo"
part = "a"
params = { width = 4 }
[modules.echo]
type = "bench.echo"
part = "b"
params = { width = 4 }
[[edges]]
from = "ping.control_out"
to = "echo.control_in"
[[edges]]
from = "ping.control_out"
to = "local.control_in"
[[edges]]
from = "echo.sensor_out"
to = "ping.sensor_in"
"#;

    fn bufs_of(part: &str) -> (ThreadPlan, Vec<Bufs>) {
        let mut reg = mca_core::Registry::new();
        mca_demo_modules::register(&mut reg).expect("demo modules register");
        let sys = mca_config::load_str("zc.toml", SYSTEM, &reg).expect("test config is valid");
        let pid = sys.part_by_name(part).expect("part exists");
        let instances: BTreeMap<_, _> = sys
            .modules
            .iter()
            .enumerate()
            .filter(|(_, m)| m.part == pid)
            .map(|(id, m)| (id, reg.build(&m.type_name, &m.params).expect("builds")))
            .collect();
        let plan = crate::wiring::plan_part(&sys, pid, "t", instances)
            .into_iter()
            .next()
            .expect("one thread");
        let bufs = Bufs::for_plan(&plan);
        (plan, bufs)
    }

    fn module<'a>(plan: &ThreadPlan, bufs: &'a [Bufs], name: &str) -> &'a Bufs {
        let i = plan
            .modules
            .iter()
            .position(|m| m.name == name)
            .expect("module");
        &bufs[i]
    }

    #[test]
    fn whole_remote_edges_go_zero_copy() {
        let (plan, bufs) = bufs_of("b");
        let echo = module(&plan, &bufs, "echo");
        assert_eq!(echo.direct_in[CI], Some(0), "read in ping's sample");
        assert_eq!(echo.loaned_out[SO], Some(0), "written in a loaned sample");
        assert_eq!(echo.direct_in[SI], None, "not wired");
        assert_eq!(echo.loaned_out[CO], None, "not wired");
    }

    #[test]
    fn outputs_read_in_the_part_keep_their_buffer() {
        let (plan, bufs) = bufs_of("a");
        let ping = module(&plan, &bufs, "ping");
        assert_eq!(ping.direct_in[SI], Some(0));
        // `local` reads ping's control output from its buffer during the cycle.
        assert_eq!(ping.loaned_out[CO], None);
        let local = module(&plan, &bufs, "local");
        assert_eq!(local.direct_in[CI], None, "a local source is copied");
    }

    #[test]
    fn inputs_fall_back_to_the_buffer_without_a_sample() {
        let (plan, bufs) = bufs_of("b");
        let echo = module(&plan, &bufs, "echo");
        // No subscriber has received anything: the buffer (zeros) is the input.
        let v = echo.input(CI, &[]);
        assert_eq!(v, &[0.0; 4]);
        assert_eq!(echo.output(SO), &[0.0; 4], "no loan yet: the buffer");
    }
}
