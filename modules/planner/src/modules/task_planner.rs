//! `planner.task_planner`: the task planner (thesis 3.3, Fig. 3.4) as a module.
//!
//! | edge | layout |
//! | ---- | ------ |
//! | control_in | three MMI channels in priority order ([`super::wire`]): `dlg_kind dlg_task dlg_p1 dlg_p2 dlg_p3 dlg_answer dlg_seq` (dialog manager), the tactile language's ring `tac0_seq tac0_kind tac0_task tac0_p1 tac0_p2 tac0_p3 tac0_answer` .. `tac3_*`, `mmi_*` (any other MMI, like `dlg_*`); then `pe_action pe_flag pe_seq` from `proactive.execution` |
//! | control_out | task request ring `r0_*`..`r7_*` to `planner.supervisor` |
//! | sensor_in | `planner.supervisor`'s sensor_out (report ring first) |
//! | sensor_out | [`STATUS`]: state, current task, counters, the open question, the telepresence call, and per MMI channel the last command seen, the last one ended and how it ended |
//!
//! `pe_action` k (1..M) is action k of the proactive tables, mapped to a task of the task
//! database by parameter `pe_tasks` (default: the eight actions of Table 5.6 in the order of
//! `config/proactive-tables.toml`). A suggestion whose task has ended is not taken again until
//! `pe_seq` changes, so a done action is not restarted while the proactive module has not yet
//! seen the done signal.
//!
//! Status codes: `state` 0 idle, 1 requested, 2 running, 3 confirming a new command, 4 asking
//! the user about an exception, 5 telepresence. `source` 1 MMI, 2 PE, 3 idle. `q_kind` 1 "stop
//! the running task for the new one?", 2 "the task failed, try again?" (`q_code` the exception
//! code, 0 = it timed out). `*_outcome` 1 done, 2 exception, 3 timed out, 4 aborted,
//! 5 discarded, 6 ignored (a higher-priority MMI spoke in the same cycle, or the user kept the
//! running task), 7 handled at once (stop, yes/no).

use mca_core::{ControlIo, Cycle, EdgeSpec, Interface, Module, ModuleError, SenseIo};
use mca_robot::ring::{RingReader, RingWriter, ring_spec};

use super::supervisor::{report_ring_width, report_spec};
use super::wire::{
    MMI_FIELDS, MMI_RING_FIELDS, MmiEvent, REP_FIELDS, REP_SLOTS, REQ_FIELDS, REQ_SLOTS,
    SupervisorOp, TAC_SLOTS, decode_mmi, decode_report, encode_op, tac_ring_spec,
};
use crate::planner::{
    MmiSource, Output, PeSuggestion, PlannerConfig, Question, State, TaskPlanner,
};
use crate::supervisor::{Report, Source};
use crate::taskdb::{TaskDb, TaskId};

/// Channel prefixes, in priority order (3.3.1).
pub const CHANNELS: [&str; 3] = ["dlg", "tac", "mmi"];

/// The sensor_out elements.
pub const STATUS: [&str; 27] = [
    "state",
    "task",
    "instance",
    "source",
    "started",
    "finished",
    "aborted",
    "timed_out",
    "exceptions",
    "discarded",
    "q_seq",
    "q_kind",
    "q_task",
    "q_new",
    "q_code",
    "tele_seq",
    "tele_task",
    "tele_code",
    "dlg_seen",
    "dlg_ended",
    "dlg_outcome",
    "tac_seen",
    "tac_ended",
    "tac_outcome",
    "mmi_seen",
    "mmi_ended",
    "mmi_outcome",
];

/// The default `pe_tasks`: the actions of Table 5.6, in the order of the proactive tables.
pub const DEFAULT_PE_TASKS: &str = "serve_water,place_pot,take_object_vert,take_object_hor,give_object,shake_hands,happy,offer_help";

#[derive(Debug, Clone, Copy, PartialEq)]
enum Origin {
    Mmi { channel: usize, seq: u64 },
    Pe { seq: u64 },
    Other,
}

#[derive(Debug, Clone, Copy)]
struct Live {
    instance: u32,
    origin: Origin,
    started: f64,
}

#[derive(Debug, Clone, Copy, Default)]
struct ChannelState {
    last_seq: f64,
    seen: u64,
    ended: u64,
    outcome: u8,
}

pub struct PlannerModule {
    planner: TaskPlanner,
    db: TaskDb,
    pe_tasks: Vec<TaskId>,
    reports: RingReader,
    ops: RingWriter,
    channels: [ChannelState; 3],
    /// Requests out, by request number, until started or discarded.
    requested: Vec<(u32, Origin)>,
    live: Vec<Live>,
    confirming: Option<Origin>,
    pe_ended: u64,
    pe_seq: u64,
    question: [f64; 5],
    tele: [f64; 3],
    tac: RingReader,
    /// Tactile commands read from the ring and not yet handed to the planner: it takes one
    /// command per MMI and cycle, so a burst is spread over the following cycles.
    tac_pending: std::collections::VecDeque<(u64, [f64; 6])>,
}

/// Element offsets of the control_in layout.
const DLG_BASE: usize = 0;
const TAC_BASE: usize = MMI_FIELDS.len();
const TAC_WIDTH: usize = TAC_SLOTS * (MMI_RING_FIELDS.len() + 1);
const MMI_BASE: usize = TAC_BASE + TAC_WIDTH;
const PE_BASE: usize = MMI_BASE + MMI_FIELDS.len();

impl PlannerModule {
    pub fn new(
        db: TaskDb,
        config: PlannerConfig,
        pe_tasks: Vec<TaskId>,
    ) -> Result<PlannerModule, String> {
        let planner = TaskPlanner::new(&db, config).map_err(|e| e.to_string())?;
        Ok(PlannerModule {
            planner,
            db,
            pe_tasks,
            reports: RingReader::new(REP_SLOTS, REP_FIELDS.len()),
            ops: RingWriter::new(REQ_SLOTS, REQ_FIELDS.len()),
            channels: [ChannelState::default(); 3],
            requested: Vec::new(),
            live: Vec::new(),
            confirming: None,
            pe_ended: 0,
            pe_seq: 0,
            question: [0.0; 5],
            tele: [0.0; 3],
            tac: RingReader::new(TAC_SLOTS, MMI_RING_FIELDS.len()),
            tac_pending: std::collections::VecDeque::new(),
        })
    }

    fn ended(&mut self, origin: Origin, outcome: u8) {
        match origin {
            Origin::Mmi { channel, seq } => {
                if let Some(c) = self.channels.get_mut(channel) {
                    c.ended = c.ended.max(seq);
                    c.outcome = outcome;
                }
            }
            Origin::Pe { seq } => self.pe_ended = self.pe_ended.max(seq),
            Origin::Other => {}
        }
    }

    fn on_report(&mut self, r: Report, now: f64) {
        let name = |t: TaskId| self.db.name(t).to_string();
        match r {
            Report::Started {
                instance,
                task,
                req,
            } => {
                let origin = self
                    .requested
                    .iter()
                    .position(|(q, _)| *q == req)
                    .map_or(Origin::Other, |p| self.requested.remove(p).1);
                let how = match origin {
                    Origin::Mmi { .. } => "MMI command",
                    Origin::Pe { .. } => "proactive suggestion",
                    Origin::Other => "idle task",
                };
                tracing::info!("task {} started (instance {instance}, {how})", name(task));
                self.live.push(Live {
                    instance,
                    origin,
                    started: now,
                });
                if self.live.len() > 16 {
                    self.live.remove(0);
                }
            }
            Report::Discarded { task, req, reason } => {
                tracing::info!("task {} discarded ({reason:?})", name(task));
                if let Some(p) = self.requested.iter().position(|(q, _)| *q == req) {
                    let origin = self.requested.remove(p).1;
                    self.ended(origin, 5);
                }
            }
            Report::Done { instance, task }
            | Report::Exception { instance, task, .. }
            | Report::TimedOut { instance, task }
            | Report::Aborted { instance, task } => {
                let (word, outcome) = match r {
                    Report::Done { .. } => ("done", 1),
                    Report::Exception { .. } => ("failed", 2),
                    Report::TimedOut { .. } => ("timed out", 3),
                    _ => ("aborted", 4),
                };
                let live = self
                    .live
                    .iter()
                    .position(|l| l.instance == instance)
                    .map(|p| self.live.remove(p));
                let after = live.map_or(0.0, |l| now - l.started);
                match r {
                    Report::Exception { code, .. } => tracing::info!(
                        "task {} {word} (instance {instance}) after {after:.2} s: {}",
                        name(task),
                        code.describe()
                    ),
                    _ => tracing::info!(
                        "task {} {word} (instance {instance}) after {after:.2} s",
                        name(task)
                    ),
                }
                if let Some(l) = live {
                    self.ended(l.origin, outcome);
                }
            }
        }
        self.planner.report(r, now);
    }

    fn status(&self) -> [f64; 27] {
        let s = self.planner.stats;
        let (state, cur) = match self.planner.state() {
            State::Idle { .. } => (0.0, None),
            State::Requested { .. } => (1.0, None),
            State::Running(c) => (2.0, Some(c)),
            State::Confirming { current, .. } => (3.0, Some(current)),
            State::AskingUser { .. } => (4.0, None),
            State::Telepresence => (5.0, None),
        };
        let mut v = [0.0; 27];
        v[0] = state;
        if let Some(c) = cur {
            v[1] = c.task.to_f64();
            v[2] = f64::from(c.instance);
            v[3] = f64::from(c.source.id());
        }
        for (i, n) in [
            s.started,
            s.finished,
            s.aborted,
            s.timed_out,
            s.exceptions,
            s.discarded,
        ]
        .into_iter()
        .enumerate()
        {
            v[4 + i] = f64::from(n);
        }
        v[10..15].copy_from_slice(&self.question);
        v[15..18].copy_from_slice(&self.tele);
        for (k, c) in self.channels.iter().enumerate() {
            v[18 + 3 * k] = c.seen as f64;
            v[19 + 3 * k] = c.ended as f64;
            v[20 + 3 * k] = f64::from(c.outcome);
        }
        v
    }
}

impl Module for PlannerModule {
    fn interface(&self) -> Interface {
        let mut cin = EdgeSpec::default();
        for ch in CHANNELS {
            if ch == "tac" {
                cin.elements.extend(tac_ring_spec().elements);
            } else {
                cin.elements
                    .extend(EdgeSpec::new(MMI_FIELDS.iter().map(|f| format!("{ch}_{f}"))).elements);
            }
        }
        cin.elements
            .extend(EdgeSpec::new(["pe_action", "pe_flag", "pe_seq"]).elements);
        Interface::new()
            .control_in(cin)
            .control_out(ring_spec("r", REQ_SLOTS, &REQ_FIELDS))
            .sensor_in(report_spec())
            .sensor_out(EdgeSpec::new(STATUS))
    }

    fn sense(&mut self, cx: &Cycle, io: &mut SenseIo<'_>) -> Result<(), ModuleError> {
        let width = report_ring_width().min(io.sensor_in.width());
        if width > 0 && !io.sensor_in.is_stale(0) {
            let mut reports = Vec::new();
            self.reports.read(&io.sensor_in.values()[..width], |f| {
                reports.push(decode_report(f))
            });
            for r in reports {
                match r {
                    Some(r) => self.on_report(r, cx.t()),
                    None => tracing::warn!("malformed supervisor report ignored"),
                }
            }
        }
        io.sensor_out.copy_from(&self.status());
        Ok(())
    }

    fn control(&mut self, cx: &Cycle, io: &mut ControlIo<'_>) -> Result<(), ModuleError> {
        let now = cx.t();
        let cin = &io.control_in;
        let stride = MMI_FIELDS.len();
        if !cin.is_stale(TAC_BASE) && cin.width() >= MMI_BASE {
            let mut new: Vec<[f64; 6]> = Vec::new();
            self.tac.read(&cin.values()[TAC_BASE..MMI_BASE], |f| {
                let mut v = [0.0; 6];
                v.copy_from_slice(&f[..6]);
                new.push(v);
            });
            // Events are numbered consecutively up to the last one read.
            let first = self.tac.last() + 1 - new.len() as u64;
            for (i, v) in new.into_iter().enumerate() {
                self.tac_pending.push_back((first + i as u64, v));
            }
            if self.tac.lost > 0 {
                tracing::warn!(
                    "{} tactile commands overwritten before the planner read them",
                    self.tac.lost
                );
                self.tac.lost = 0;
            }
        }
        // The command this cycle's planner tick will act on: the highest-priority channel's.
        let mut used: Option<Origin> = None;
        for k in 0..CHANNELS.len() {
            let (seq, fields) = if k == 1 {
                match self.tac_pending.pop_front() {
                    Some((seq, f)) => (seq, f),
                    None => continue,
                }
            } else {
                let base = if k == 0 { DLG_BASE } else { MMI_BASE };
                let seq = cin.get(base + stride - 1);
                if cin.is_stale(base + stride - 1)
                    || seq == self.channels[k].last_seq
                    || !seq.is_finite()
                    || seq < 1.0
                {
                    continue;
                }
                self.channels[k].last_seq = seq;
                let mut f = [0.0; 6];
                f.copy_from_slice(&cin.values()[base..base + stride - 1]);
                (seq as u64, f)
            };
            self.channels[k].seen = seq;
            let origin = Origin::Mmi { channel: k, seq };
            match decode_mmi(&fields) {
                Some(MmiEvent::Answer(a)) => {
                    self.planner.answer(a);
                    self.ended(origin, 7);
                }
                Some(MmiEvent::Action(a)) if used.is_none() => {
                    let source = [MmiSource::Dialog, MmiSource::Tactile, MmiSource::Other][k];
                    self.planner.mmi(source, a);
                    match a {
                        crate::planner::MmiAction::Stop => {
                            tracing::info!("stop from the {} MMI", CHANNELS[k]);
                            self.ended(origin, 7);
                        }
                        crate::planner::MmiAction::Task { .. } => used = Some(origin),
                    }
                    if matches!(a, crate::planner::MmiAction::Stop) {
                        used = Some(Origin::Other);
                    }
                }
                // Only the highest-priority MMI is used in a cycle (3.3.1).
                Some(MmiEvent::Action(_)) => self.ended(origin, 6),
                None => {
                    tracing::warn!(
                        "malformed command on the {} MMI channel ignored",
                        CHANNELS[k]
                    );
                    self.ended(origin, 6);
                }
            }
        }
        let pe_base = PE_BASE;
        let (action, flag, seq) = (cin.get(pe_base), cin.get(pe_base + 1), cin.get(pe_base + 2));
        let pe_fresh = !cin.is_stale(pe_base) && !cin.is_stale(pe_base + 2);
        let suggestion = if pe_fresh
            && action >= 1.0
            && action.fract() == 0.0
            && seq.is_finite()
            && seq >= 1.0
        {
            self.pe_seq = seq as u64;
            self.pe_tasks
                .get(action as usize - 1)
                .filter(|_| self.pe_seq > self.pe_ended)
                .map(|task| PeSuggestion {
                    task: *task,
                    params: [0.0; 3],
                    flag: flag >= 0.5,
                })
        } else {
            None
        };
        self.planner.proactive(suggestion);
        let outs = self.planner.tick(now);
        let mut submitted_mmi = false;
        let region = io.control_out.values_mut();
        for out in outs {
            match out {
                Output::Submit(req) => {
                    let origin = match req.source {
                        Source::Mmi => {
                            submitted_mmi = true;
                            match used.filter(|o| matches!(o, Origin::Mmi { .. })) {
                                Some(o) => o,
                                None => self.confirming.take().unwrap_or(Origin::Other),
                            }
                        }
                        Source::Pe { .. } => Origin::Pe { seq: self.pe_seq },
                        Source::Idle => Origin::Other,
                    };
                    let pe_seq = match origin {
                        Origin::Pe { seq } => seq,
                        _ => 0,
                    };
                    self.requested.push((req.req, origin));
                    if self.requested.len() > 16 {
                        self.requested.remove(0);
                    }
                    self.ops
                        .push(region, &encode_op(&SupervisorOp::Submit { req, pe_seq }));
                }
                Output::Abort { instance } => {
                    self.ops
                        .push(region, &encode_op(&SupervisorOp::Abort { instance }));
                }
                Output::AbortAll => {
                    self.ops.push(region, &encode_op(&SupervisorOp::AbortAll));
                }
                Output::Ask(q) => {
                    let (kind, task, new, code) = match q {
                        Question::ConfirmStop { running, new } => {
                            (1.0, running.to_f64(), new.to_f64(), 0.0)
                        }
                        Question::Exception { task, code } => (
                            2.0,
                            task.to_f64(),
                            0.0,
                            code.map_or(0.0, |c| f64::from(c.id())),
                        ),
                    };
                    tracing::info!(
                        "asking the user: {}",
                        if kind == 1.0 {
                            "stop the running task?"
                        } else {
                            "try the failed task again?"
                        }
                    );
                    self.question = [self.question[0] + 1.0, kind, task, new, code];
                }
                Output::Telepresence { task, code } => {
                    tracing::warn!(
                        "no answer from the user: calling a telepresence operator for task {}",
                        self.db.name(task)
                    );
                    self.tele = [
                        self.tele[0] + 1.0,
                        task.to_f64(),
                        code.map_or(0.0, |c| f64::from(c.id())),
                    ];
                }
            }
        }
        let confirming = matches!(self.planner.state(), State::Confirming { .. });
        if let Some(o @ Origin::Mmi { .. }) = used
            && !submitted_mmi
        {
            if confirming {
                self.confirming = Some(o);
            } else {
                self.ended(o, 6);
            }
        }
        if !confirming
            && !submitted_mmi
            && let Some(o) = self.confirming.take()
        {
            // The user said no, or did not answer: the running task goes on (no queue, 3.3).
            self.ended(o, 6);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mca_robot::modules::harness::{Harness, cycle};
    use std::time::Duration;

    /// Two tactile commands 1 ms apart (one planner cycle) both reach the planner, in order,
    /// one per cycle; the dialog channel keeps its latest-value layout.
    #[test]
    fn a_burst_on_the_tactile_ring_is_taken_command_by_command() {
        let db = TaskDb::builtin().expect("builtin");
        let home = db.find("home").expect("home");
        let m = PlannerModule::new(db, PlannerConfig::default(), Vec::new()).expect("builds");
        let mut h = Harness::new(Box::new(m));
        let width = h.control_in.len();
        h.feed_control(0, &vec![0.0; width]);
        let mut ring = RingWriter::new(TAC_SLOTS, MMI_RING_FIELDS.len());
        let mut region = vec![0.0; TAC_WIDTH];
        let task = MmiEvent::Action(crate::planner::MmiAction::Task {
            task: home,
            params: [0.0; 3],
        });
        ring.push(&mut region, &super::super::wire::encode_mmi(&task));
        ring.push(
            &mut region,
            &super::super::wire::encode_mmi(&MmiEvent::Action(crate::planner::MmiAction::Stop)),
        );
        h.feed_control(TAC_BASE, &region);
        let period = Duration::from_millis(100);
        let seen = h.iface.sensor_out.index_of("tac_seen").expect("element");
        let outcome = h.iface.sensor_out.index_of("tac_outcome").expect("element");
        let mut seen_after = Vec::new();
        for k in 0..3 {
            h.control(&cycle(k, period)).expect("control");
            h.sense(&cycle(k, period)).expect("sense");
            seen_after.push(h.sensor_out[seen]);
        }
        assert_eq!(seen_after, [1.0, 2.0, 2.0], "one tactile command per cycle");
        assert_eq!(
            h.sensor_out[outcome], 7.0,
            "the stop, handled at once, came second"
        );
        assert_eq!(
            h.iface.control_in.index_of("tac0_seq"),
            Some(TAC_BASE),
            "the ring sits where tac_* was"
        );
        assert_eq!(h.iface.control_in.index_of("mmi_seq"), Some(MMI_BASE + 6));
    }
}
