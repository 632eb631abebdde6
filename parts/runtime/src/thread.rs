//! One thread of a part: its cycle loop (absolute deadlines or input-triggered), the sense and
//! control passes, input gathering, publishing, and the supervisor policy for module failures.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, Sender};
use std::sync::{Arc, Mutex, TryLockError};
use std::time::Duration;

use mca_config::{ErrorPolicy, Trigger};
use mca_core::{
    ControlIo, Cycle, EdgeIn, EdgeKind, EdgeOut, ModuleError, ParamValue, Passes, SenseIo,
};

use crate::clock::{
    first_deadline, mono_ns, pin_to_cpu, set_fifo_priority, set_low_timer_slack, sleep_until,
};
use crate::stats::ThreadStats;
use crate::transport::{EdgeHeader, EdgePublisher, EdgeSubscriber, Transport, TransportError};
use crate::wiring::{InputRun, ModulePlan, SlotData, Source, ThreadPlan};

/// A request to a running thread.
pub enum ThreadCommand {
    /// Change a module parameter; the reply carries the checked value or the refusal.
    SetParam {
        module: String,
        name: String,
        value: String,
        reply: Sender<Result<ParamValue, String>>,
    },
    /// Pass a text request to a module (`Module::request`).
    Request {
        module: String,
        text: String,
        reply: Sender<Result<String, String>>,
    },
}

/// The values a module's edges had at the last snapshot, for the admin tool.
#[derive(Debug, Clone, Default)]
pub struct ModuleSnapshot {
    pub name: String,
    pub values: [Vec<f64>; 4],
    pub stale: [Vec<bool>; 4],
    pub params: mca_core::ParamSet,
}

/// Shared between a thread, its part and the admin tool.
pub struct ThreadShared {
    pub stats: Mutex<ThreadStats>,
    /// Edge values and parameters of the thread's modules, refreshed at [`SNAPSHOT_NS`].
    pub snapshot: Mutex<Vec<ModuleSnapshot>>,
}

/// How often a thread copies its edge values for the admin tool (50 Hz: `watch` draws at most that).
pub const SNAPSHOT_NS: u64 = 20_000_000;

use crate::bufs::{Bufs, CI, CO, SI, SO, input_of};

/// Subscriber polls of an input-triggered thread between two looks at the clock.
const SPIN_BATCH: usize = 16;
/// Commands, connection refresh and snapshots of an input-triggered thread run this often.
const HOUSEKEEPING_NS: u64 = 1_000_000;
/// A periodic thread behind by more periods than this skips them instead of catching up.
pub const MAX_CATCH_UP: u64 = 10;
/// Refresh iceoryx2 connections this often, so parts that start later are found.
const REFRESH_NS: u64 = 100_000_000;
/// An input-triggered thread spins this long without input before it starts napping.
const IDLE_SPIN_NS: u64 = 20_000_000;
/// An input-triggered thread runs a cycle at least this often, so its outputs stay fresh and a
/// module that starts a conversation (a ping, a request) gets to run without input.
const IDLE_CYCLE_NS: u64 = 100_000_000;

pub struct ThreadRunner {
    plan: ThreadPlan,
    bufs: Vec<Bufs>,
    pubs: Vec<EdgePublisher>,
    subs: Vec<EdgeSubscriber>,
    slot_cache: Vec<SlotData>,
    shared: Arc<ThreadShared>,
    stop: Arc<AtomicBool>,
    failed: Arc<AtomicBool>,
    commands: Receiver<ThreadCommand>,
    t0_ns: u64,
    count: u64,
    /// Modules whose sense pass failed this cycle (reused to keep the cycle allocation-free).
    skip: Vec<bool>,
    /// The blackboards of this thread's modules, when any module has blackboard ports.
    boards: Option<mca_blackboard::BlackboardSet>,
    /// A parameter changed since the last snapshot.
    params_changed: bool,
    /// Per module: sensor-input runs, control-input runs, control-input runs from this thread.
    run_sets: Vec<[Vec<InputRun>; 3]>,
    /// Per module: the passes it implements ([`mca_core::Module::passes`], asked once).
    passes: Vec<Passes>,
}

impl ThreadRunner {
    /// Creates the thread's iceoryx2 ports; must run on the thread that will use them.
    pub fn new(
        plan: ThreadPlan,
        transport: &Transport,
        shared: Arc<ThreadShared>,
        stop: Arc<AtomicBool>,
        failed: Arc<AtomicBool>,
        commands: Receiver<ThreadCommand>,
        t0_ns: u64,
    ) -> Result<(ThreadRunner, crate::transport::EdgeNode), TransportError> {
        let node = transport.node(&format!("{}/{}", plan.part, plan.name))?;
        let pubs = plan
            .publications
            .iter()
            .map(|(n, w)| node.publisher(n, *w))
            .collect::<Result<Vec<_>, _>>()?;
        let subs = plan
            .subscriptions
            .iter()
            .map(|n| node.subscriber(n))
            .collect::<Result<Vec<_>, _>>()?;
        let bufs = Bufs::for_plan(&plan);
        let slot_cache = vec![SlotData::default(); plan.slot_inputs.len()];
        let mut plan = plan;
        let boards = attach_blackboards(&mut plan, transport.prefix())?;
        let run_sets = plan
            .modules
            .iter()
            .map(|m| {
                let of = |f: &dyn Fn(&InputRun) -> bool| {
                    m.runs.iter().filter(|r| f(r)).cloned().collect::<Vec<_>>()
                };
                [
                    of(&|r| r.kind == EdgeKind::SensorIn),
                    of(&|r| r.kind == EdgeKind::ControlIn),
                    of(&|r| {
                        r.kind == EdgeKind::ControlIn && matches!(r.source, Source::Local { .. })
                    }),
                ]
            })
            .collect();
        let passes = plan.modules.iter().map(|m| m.module.passes()).collect();
        Ok((
            ThreadRunner {
                skip: vec![false; plan.modules.len()],
                passes,
                boards,
                params_changed: true,
                run_sets,
                plan,
                bufs,
                pubs,
                subs,
                slot_cache,
                shared,
                stop,
                failed,
                commands,
                t0_ns,
                count: 0,
            },
            node,
        ))
    }

    fn apply_scheduling(&self) {
        set_low_timer_slack();
        if let Some(p) = self.plan.priority
            && let Err(e) = set_fifo_priority(p)
        {
            tracing::warn!(thread = %self.plan.name, "SCHED_FIFO priority {p} not available ({e}); running with normal scheduling");
        }
        if let Some(c) = self.plan.cpu
            && let Err(e) = pin_to_cpu(c)
        {
            tracing::warn!(thread = %self.plan.name, "cannot pin to cpu {c} ({e}); running unpinned");
        }
    }

    /// Runs until the stop flag is set. Calls every module's `shutdown` at the end.
    pub fn run(mut self) -> ThreadStats {
        self.apply_scheduling();
        match self.plan.trigger {
            Trigger::Periodic(period) => self.run_periodic(period),
            Trigger::Input => self.run_triggered(),
        }
        for m in &mut self.plan.modules {
            let _ = catch_unwind(AssertUnwindSafe(|| m.module.shutdown()));
        }
        self.publish_snapshot();
        self.shared
            .stats
            .lock()
            .map(|s| s.clone())
            .unwrap_or_default()
    }

    /// Adds the cycles counted by an input-triggered thread since the last flush. Unless `wait`,
    /// a lock held by the admin thread leaves the counts pending for the next flush: the admin
    /// thread runs at normal priority and can be kept off its core by a spinning or SCHED_FIFO
    /// thread, and a reaction thread that waited for it would inherit that wait.
    fn flush_untimed(&self, pending: &mut ThreadStats, wait: bool) {
        if pending.cycles == 0 {
            return;
        }
        let guard = if wait {
            self.shared.stats.lock().ok()
        } else {
            match self.shared.stats.try_lock() {
                Ok(g) => Some(g),
                Err(TryLockError::WouldBlock) => return,
                Err(TryLockError::Poisoned(_)) => None,
            }
        };
        if let Some(mut s) = guard {
            s.merge_untimed(pending);
        }
        *pending = ThreadStats::default();
    }

    /// Records one cycle straight into the shared statistics: an uncontended lock is cheaper
    /// than copying the lateness window for the admin tool now and then (which showed in p99).
    #[inline]
    fn record(&self, start: u64, lateness: u64, exec: u64, overrun: bool, skipped: u64) {
        if let Ok(mut s) = self.shared.stats.lock() {
            s.record(start, lateness, exec);
            s.overruns += u64::from(overrun);
            s.skipped += skipped;
        }
    }

    fn run_periodic(&mut self, period: Duration) {
        let period = period.as_nanos() as u64;
        let spin = self.plan.spin_ns.min(period);
        let mut deadline = first_deadline(mono_ns(), period, self.plan.phase_ns, spin);
        let mut last_refresh = 0;
        let mut last_stats = 0;
        while !self.stop.load(Ordering::Relaxed) {
            let start = sleep_until(deadline, spin);
            self.poll_inputs();
            self.cycle(deadline, period);
            let end = mono_ns();
            let lateness = start - deadline;
            deadline += period;
            let (mut overrun, mut skipped) = (false, 0);
            if end > deadline {
                overrun = true;
                // Behind by a few periods: run the missed cycles at once so the rate holds.
                // Far behind (a stall): skip to the grid rather than burst, and count it.
                let behind = (end - deadline) / period;
                if behind > MAX_CATCH_UP {
                    skipped = behind;
                    deadline += behind * period;
                }
            }
            self.record(start, lateness, end - start, overrun, skipped);
            self.housekeeping(end, &mut last_refresh, &mut last_stats);
        }
    }

    fn run_triggered(&mut self) {
        let mut last_input = mono_ns();
        let mut last_cycle = 0;
        let mut last_housekeeping = 0;
        let mut pending = ThreadStats::default();
        let mut last_refresh = 0;
        let mut last_stats = 0;
        // The clock is read before each batch of polls, not after a sample is seen: a clock
        // read costs ~25 ns here (TSC probes), on the path from arrival to reaction. The cycle's time is
        // then at most one batch (well under a microsecond) before the arrival, far inside
        // any stale timeout.
        let mut now = mono_ns();
        let yield_after = self.plan.spin_ns;
        while !self.stop.load(Ordering::Relaxed) {
            // A tight poll of the subscribers only: the latency of this path is the time to
            // notice a sample, so nothing else runs between two looks.
            let mut got = false;
            for _ in 0..SPIN_BATCH {
                if self.poll_subs() {
                    got = true;
                    break;
                }
                std::hint::spin_loop();
            }
            if got || now - last_cycle > IDLE_CYCLE_NS {
                self.read_slots();
                self.cycle(now, 0);
                let end = mono_ns();
                // No deadline, no lateness: keep counts here and hand them over in batches,
                // so the reaction path takes no lock.
                pending.record_untimed(now, end - now);
                last_cycle = end;
                if got {
                    last_input = end;
                }
                now = end;
            } else {
                now = mono_ns();
                let idle = now - last_input;
                if idle > IDLE_SPIN_NS {
                    std::thread::sleep(Duration::from_micros(200));
                    now = mono_ns();
                } else if idle > yield_after {
                    // Past the thread's `spin`, other threads on this core (a bridge, the
                    // producer) get their turn between two batches; with none it costs a
                    // system call.
                    std::thread::yield_now();
                }
            }
            if now - last_housekeeping > HOUSEKEEPING_NS {
                last_housekeeping = now;
                self.flush_untimed(&mut pending, false);
                self.housekeeping(now, &mut last_refresh, &mut last_stats);
                now = mono_ns();
            }
        }
        self.flush_untimed(&mut pending, true);
    }

    fn housekeeping(&mut self, now: u64, last_refresh: &mut u64, last_stats: &mut u64) {
        self.handle_commands();
        if now - *last_refresh > REFRESH_NS {
            *last_refresh = now;
            for p in &self.pubs {
                p.refresh();
            }
            for s in &self.subs {
                s.refresh();
            }
            if let Some(b) = &self.boards {
                b.refresh();
            }
        }
        if now - *last_stats > SNAPSHOT_NS {
            *last_stats = now;
            self.publish_snapshot();
        }
    }

    /// Copies edge values (and parameters, when they changed) for the admin tool.
    fn publish_snapshot(&mut self) {
        // As for the statistics: skip a snapshot rather than wait for the admin thread.
        let Ok(mut snap) = self.shared.snapshot.try_lock() else {
            return;
        };
        let params = std::mem::take(&mut self.params_changed);
        snap.resize_with(self.plan.modules.len(), ModuleSnapshot::default);
        for ((m, b), s) in self
            .plan
            .modules
            .iter()
            .zip(&self.bufs)
            .zip(snap.iter_mut())
        {
            if s.name != m.name {
                s.name.clone_from(&m.name);
            }
            for k in 0..4 {
                let v = if k == CI || k == SI {
                    b.input(k, &self.subs)
                } else {
                    b.output(k)
                };
                s.values[k].clear();
                s.values[k].extend_from_slice(v);
                s.stale[k].clone_from(&b.stale[k]);
            }
            if params || s.params.specs().is_empty() {
                s.params.clone_from(&m.params);
            }
        }
    }

    fn handle_commands(&mut self) {
        while let Ok(cmd) = self.commands.try_recv() {
            match cmd {
                ThreadCommand::SetParam {
                    module,
                    name,
                    value,
                    reply,
                } => {
                    let result = match self.plan.modules.iter_mut().find(|m| m.name == module) {
                        None => Err(format!(
                            "module '{module}' is not in thread {}",
                            self.plan.name
                        )),
                        Some(m) => match m.params.set_text(&name, &value) {
                            Err(e) => Err(e.to_string()),
                            Ok(v) => {
                                let params = m.params.clone();
                                match catch_unwind(AssertUnwindSafe(|| {
                                    m.module.param_changed(&name, &v, &params)
                                })) {
                                    Ok(Ok(())) => Ok(v),
                                    Ok(Err(e)) => Err(format!("module refused: {e}")),
                                    Err(_) => Err("module panicked in param_changed".into()),
                                }
                            }
                        },
                    };
                    self.params_changed |= result.is_ok();
                    let _ = reply.send(result);
                }
                ThreadCommand::Request {
                    module,
                    text,
                    reply,
                } => {
                    let result = match self.plan.modules.iter_mut().find(|m| m.name == module) {
                        None => Err(format!(
                            "module '{module}' is not in thread {}",
                            self.plan.name
                        )),
                        Some(m) => match catch_unwind(AssertUnwindSafe(|| m.module.request(&text)))
                        {
                            Ok(Ok(answer)) => Ok(answer),
                            Ok(Err(e)) => Err(e.to_string()),
                            Err(_) => Err("module panicked in request".into()),
                        },
                    };
                    let _ = reply.send(result);
                }
            }
        }
    }

    /// Receives remote samples and reads cross-thread slots. True when a remote sample arrived.
    fn poll_inputs(&mut self) -> bool {
        let got = self.poll_subs();
        self.read_slots();
        got
    }

    /// Receives remote samples; true when one arrived.
    #[inline]
    fn poll_subs(&mut self) -> bool {
        let mut got = false;
        for s in &mut self.subs {
            match s.poll() {
                Ok(g) => got |= g,
                Err(e) => tracing::warn!("{e}"),
            }
        }
        got
    }

    fn read_slots(&mut self) {
        for (i, slot) in self.plan.slot_inputs.iter().enumerate() {
            if let Ok(d) = slot.inner.lock() {
                let cache = &mut self.slot_cache[i];
                cache.values.clone_from(&d.values);
                cache.stamp_ns = d.stamp_ns;
            }
        }
    }

    /// One cycle: sense pass, control pass, publish. `due_ns` is the deadline (monotonic).
    fn cycle(&mut self, due_ns: u64, period_ns: u64) {
        let cycle = Cycle {
            count: self.count,
            now: Duration::from_nanos(due_ns.saturating_sub(self.t0_ns)),
            period: Duration::from_nanos(period_ns),
        };
        self.count += 1;
        // The cycle starts at its deadline (periodic) or at the arrival it reacts to (input):
        // inputs are judged stale against that instant.
        let now = due_ns;
        self.skip.fill(false);
        for oi in 0..self.plan.sense_order.len() {
            let li = self.plan.sense_order[oi];
            if !self.passes[li].sense() {
                continue;
            }
            // sense() reads the control input too: bring both up to date.
            self.gather(li, EdgeKind::SensorIn, now, false);
            self.gather(li, EdgeKind::ControlIn, now, false);
            let m = &mut self.plan.modules[li];
            let b = &mut self.bufs[li];
            b.prepare_loans(&mut self.pubs);
            let reclaim = b
                .loaned_publisher(SO, &self.pubs)
                .map(|p| move || p.reclaim());
            let [ci_own, _, si_own, so_own] = &mut b.edge;
            let ci = input_of(b.direct_in[CI], ci_own, &self.subs);
            let si = input_of(b.direct_in[SI], si_own, &self.subs);
            // A loan made at the last send is filled only if the module writes part of it.
            let (so, so_previous) = match &mut b.loans[SO] {
                Some(l) => l.out_parts(),
                None => (so_own.as_mut_slice(), None),
            };
            let lazy = so_previous.is_some();
            let mut io = SenseIo {
                sensor_in: EdgeIn::new(si, &b.stale[SI]),
                control_in: EdgeIn::new(ci, &b.stale[CI]),
                sensor_out: EdgeOut::with_previous(so, so_previous)
                    .on_first_write(reclaim.as_ref()),
            };
            let r = catch_unwind(AssertUnwindSafe(|| m.module.sense(&cycle, &mut io)));
            let (written, filled) = (io.sensor_out.written(), lazy && io.sensor_out.is_filled());
            if filled && let Some(l) = &mut self.bufs[li].loans[SO] {
                l.mark_filled();
            }
            self.bufs[li].written[SO] = written;
            if self.outcome(li, r, "sense") {
                self.bufs[li].stamp[SO] = due_ns;
                // The sensor output is final after sense (control only reads it): send it now,
                // so a consumer in another part does not wait for this thread's control pass.
                self.publish_output(li, SO, due_ns);
            } else {
                self.skip[li] = true;
            }
        }
        for oi in 0..self.plan.control_order.len() {
            let li = self.plan.control_order[oi];
            if self.skip[li] || !self.passes[li].control() {
                continue;
            }
            if self.passes[li].sense() {
                // Commands of upper modules of this thread were produced in this control pass.
                self.gather(li, EdgeKind::ControlIn, now, true);
            } else {
                // No sense pass took this module's inputs: all of them now.
                self.gather(li, EdgeKind::SensorIn, now, false);
                self.gather(li, EdgeKind::ControlIn, now, false);
            }
            let m = &mut self.plan.modules[li];
            let b = &mut self.bufs[li];
            b.prepare_loans(&mut self.pubs);
            let reclaim = b
                .loaned_publisher(CO, &self.pubs)
                .map(|p| move || p.reclaim());
            let [ci_own, co_own, si_own, so_own] = &mut b.edge;
            let ci = input_of(b.direct_in[CI], ci_own, &self.subs);
            let si = input_of(b.direct_in[SI], si_own, &self.subs);
            let [_, co_loan, _, so_loan] = &mut b.loans;
            let so = match so_loan {
                Some(l) => l.values(),
                None => so_own,
            };
            let (co, co_previous) = match co_loan {
                Some(l) => l.out_parts(),
                None => (co_own.as_mut_slice(), None),
            };
            let lazy = co_previous.is_some();
            let mut io = ControlIo {
                control_in: EdgeIn::new(ci, &b.stale[CI]),
                sensor_in: EdgeIn::new(si, &b.stale[SI]),
                sensor_out: so,
                control_out: EdgeOut::with_previous(co, co_previous)
                    .on_first_write(reclaim.as_ref()),
            };
            let r = catch_unwind(AssertUnwindSafe(|| m.module.control(&cycle, &mut io)));
            let (written, filled) = (io.control_out.written(), lazy && io.control_out.is_filled());
            if filled && let Some(l) = &mut self.bufs[li].loans[CO] {
                l.mark_filled();
            }
            self.bufs[li].written[CO] = written;
            if self.outcome(li, r, "control") {
                self.bufs[li].stamp[CO] = due_ns;
                self.publish_output(li, CO, due_ns);
            }
        }
        for sub in &mut self.subs {
            sub.release();
        }
    }

    /// Applies the supervisor policy; true when the module's outputs count as fresh.
    fn outcome(
        &mut self,
        li: usize,
        r: std::thread::Result<Result<(), ModuleError>>,
        pass: &str,
    ) -> bool {
        let err = match r {
            Ok(Ok(())) => return true,
            Ok(Err(e)) => e,
            Err(p) => {
                let msg = p
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| p.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "panic".into());
                ModuleError::Fatal(format!("panicked: {msg}"))
            }
        };
        let n = match self.shared.stats.lock() {
            Ok(mut s) => {
                s.module_errors += 1;
                s.module_errors
            }
            Err(_) => 1,
        };
        let m = &self.plan.modules[li];
        if n == 1 || n.is_power_of_two() {
            tracing::error!(module = %m.name, "{pass} failed ({} so far, policy {}): {err}", n, m.on_error.as_str());
        }
        match m.on_error {
            ErrorPolicy::Ignore => true,
            ErrorPolicy::SkipCycle => false,
            ErrorPolicy::StopPart => {
                tracing::error!(module = %m.name, "stopping the part (on_error = stop-part)");
                self.failed.store(true, Ordering::SeqCst);
                self.stop.store(true, Ordering::SeqCst);
                false
            }
        }
    }

    /// Copies a module's input runs of one kind from their sources and marks staleness.
    #[inline]
    fn gather(&mut self, li: usize, kind: EdgeKind, now: u64, local_only: bool) {
        // Which runs apply was sorted out once at start (`run_sets`); most calls find none.
        let set = match (kind, local_only) {
            (EdgeKind::SensorIn, _) => 0,
            (_, false) => 1,
            (_, true) => 2,
        };
        if self.run_sets[li][set].is_empty() {
            return;
        }
        let k = kind.index();
        let direct = self.bufs[li].direct_in[k].is_some();
        let mut dst = std::mem::take(&mut self.bufs[li].edge[k]);
        let mut stale = std::mem::take(&mut self.bufs[li].stale[k]);
        for r in &self.run_sets[li][set] {
            let (src, stamp): (Option<&[f64]>, u64) = match r.source {
                Source::Local { module, kind } => {
                    let b = &self.bufs[module];
                    (Some(b.edge[kind.index()].as_slice()), b.stamp[kind.index()])
                }
                Source::Slot(i) => {
                    let c = &self.slot_cache[i];
                    (Some(c.values.as_slice()), c.stamp_ns)
                }
                Source::Remote(i) => {
                    // A bridge flags values of an unreachable producer: stale at once.
                    let mut stamp = self.subs[i]
                        .header()
                        .filter(|h| h.flags() & EdgeHeader::STALE == 0)
                        .map_or(0, |h| h.stamp_ns);
                    // Older than three producer cycles: stale already if the producing
                    // process has exited (a killed part), not only after the timeout.
                    if stamp != 0
                        && now.saturating_sub(stamp) > r.gone_after_ns
                        && self.subs[i].producer_gone()
                    {
                        stamp = 0;
                    }
                    (self.subs[i].values(), stamp)
                }
            };
            // A producer of another build may publish another width: treat as stale, never index past.
            let from = src.and_then(|s| s.get(r.src..r.src + r.len));
            let fresh =
                from.is_some() && stamp != 0 && now.saturating_sub(stamp) <= r.stale_after_ns;
            // A zero-copy input is read in the sample itself when the sample is exactly the
            // edge (`input_of` decides alike); only its stale flags live here. A wider sample
            // (the run takes the first elements of a wider output) is copied as usual.
            let in_place = direct && src.map(<[f64]>::len) == Some(dst.len());
            if !in_place && let (Some(from), Some(to)) = (from, dst.get_mut(r.dst..r.dst + r.len)) {
                to.copy_from_slice(from);
            }
            // Only this run writes these flags (an input element has one source, the config
            // check refuses two), so they are all alike: when the first already says so, the
            // rest do too. Freshness rarely changes, and a wide edge's flags are hundreds of
            // bytes to rewrite on the path from arrival to reaction.
            if let Some(st) = stale.get_mut(r.dst..r.dst + r.len)
                && st.first() != Some(&!fresh)
            {
                st.fill(!fresh);
            }
        }
        self.bufs[li].edge[k] = dst;
        self.bufs[li].stale[k] = stale;
    }

    /// Sends output `k` of module `li` to the other threads and parts that read it, as soon as
    /// its pass is done.
    #[inline]
    fn publish_output(&mut self, li: usize, k: usize, due_ns: u64) {
        // Periodic threads send every fresh output every cycle: the stamp is the consumers'
        // proof of life. Input-triggered threads send what was written, plus a heartbeat.
        let every_cycle = self.plan.trigger.period().is_some();
        let m = &self.plan.modules[li];
        let b = &mut self.bufs[li];
        publish_module(m, b, k, due_ns, every_cycle, &mut self.pubs);
    }
}

/// Hands every module with blackboard ports its handles (on the module's own thread).
fn attach_blackboards(
    plan: &mut ThreadPlan,
    prefix: &str,
) -> Result<Option<mca_blackboard::BlackboardSet>, TransportError> {
    if plan.modules.iter().all(|m| m.blackboards.is_empty()) {
        return Ok(None);
    }
    let setup = |what: &'static str, who: &str, detail: String| TransportError::Setup {
        what,
        service: who.to_string(),
        detail,
    };
    let set = mca_blackboard::BlackboardSet::new(prefix)
        .map_err(|e| setup("blackboards", prefix, e.to_string()))?;
    for m in &mut plan.modules {
        if m.blackboards.is_empty() {
            continue;
        }
        let mut b = mca_blackboard::Bindings::new(&set, &m.name);
        for (port, board, size, writes) in &m.blackboards {
            b = if *writes {
                b.write(port, board, *size)
            } else {
                b.read(port, board)
            };
        }
        let module = &mut m.module;
        match catch_unwind(AssertUnwindSafe(|| module.attach(&mut b))) {
            Ok(Ok(())) => {}
            Ok(Err(e)) => return Err(setup("module attach", &m.name, e.to_string())),
            Err(_) => return Err(setup("module attach", &m.name, "panicked".into())),
        }
    }
    Ok(Some(set))
}

fn publish_module(
    m: &ModulePlan,
    b: &mut Bufs,
    only: usize,
    due_ns: u64,
    every_cycle: bool,
    pubs: &mut [EdgePublisher],
) {
    let due = |b: &Bufs, k: usize| {
        b.stamp[k] == due_ns
            && (every_cycle || b.written[k] || due_ns.saturating_sub(b.sent[k]) > HEARTBEAT_NS)
    };
    for &(kind, pi) in &m.remote_outputs {
        let k = kind.index();
        if k == only
            && due(b, k)
            && let Some(p) = pubs.get_mut(pi)
        {
            b.sent[k] = due_ns;
            let r = match b.loans[k].take() {
                Some(l) => p
                    .send_loan(l, b.stamp[k], 0, &mut b.edge[k])
                    .map(|next| b.loans[k] = next),
                None => p.send(&b.edge[k], b.stamp[k]),
            };
            if let Err(e) = r {
                tracing::warn!("{e}");
            }
        }
    }
    for (kind, slot) in &m.slot_outputs {
        let k = kind.index();
        if k == only
            && due(b, k)
            && let Ok(mut d) = slot.inner.lock()
        {
            b.sent[k] = due_ns;
            d.values.clone_from(&b.edge[k]);
            debug_assert!(
                b.loans[k].is_none(),
                "an output read in this part is never loaned"
            );
            d.stamp_ns = b.stamp[k];
        }
    }
}

/// Input-triggered threads resend unchanged outputs this often, well inside the 1 s default
/// stale timeout of their consumers.
const HEARTBEAT_NS: u64 = 100_000_000;
