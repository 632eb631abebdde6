//! `planner.supervisor`: the execution supervisor (thesis 3.4) as a module of the planning part.
//!
//! | edge | layout |
//! | ---- | ------ |
//! | control_in | task request ring `r0_*`..`r7_*` from `planner.task_planner` ([`super::wire`]) |
//! | control_out | skill request ring `x0_*`..`x7_*` to `robot.skills` ([`mca_robot::skill::wire`]) |
//! | sensor_in | `robot.skills`' sensor_out: signal ring `s0_*`..`s7_*` and its status elements |
//! | sensor_out | report ring `rep0_*`..`rep7_*` ([`super::wire`]), then `pe_running_instance pe_done_instance pe_abort_instance ignored_signals lost_signals`, then the task buffer (Table 3.2) `buf0_instance buf0_task buf0_state buf0_exec_s` .. `buf3_*` |
//!
//! The `pe_*` elements are what `proactive.execution` reads as `running_instance`,
//! `done_instance`, `abort_instance`: the seq of the suggestion the PE task came from (not the
//! supervisor's own instance), set when the task starts, finishes, or is aborted, timed out,
//! failed or discarded. Buffer states: 0 free, 1 pending, 2 running, 3 aborting, 4 timing out,
//! 5 failing. With `blackboard = true` the skill objects go to the blackboard port `skills`
//! and the start requests name their slot (thesis 3.4.1); without it they ride on the edge.
//!
//! Requests arrive in the control pass and skill signals in the sense pass, but reports can
//! only be written in the sense pass and skill requests only in the control pass: each is
//! queued until the next pass that may write it (at most one cycle of this part).

use mca_core::{
    BlackboardAccess, BlackboardWriter, ControlIo, Cycle, EdgeSpec, Interface, Module, ModuleError,
    SenseIo,
};
use mca_robot::ring::{RingReader, RingWriter, ring_spec};
use mca_robot::skill::wire::{
    BOARD_PORT, EXEC_FIELDS, EXEC_SLOTS, SIGNAL_FIELDS, SIGNAL_SLOTS, SkillBoard, SkillObjectPod,
    decode_signal, encode_exec,
};
use mca_robot::skill::{Domain, ExecRequest};

use super::wire::{
    REP_FIELDS, REP_SLOTS, REQ_FIELDS, REQ_SLOTS, SupervisorOp, decode_op, encode_report,
};
use crate::supervisor::{AbortReason, BUFFER_SLOTS, EntryState, Report, Supervisor};
use crate::taskdb::TaskDb;

/// The status elements `robot.skills` appends to its signal ring.
pub const SKILLS_STATUS: [&str; 6] = [
    "arm_instance",
    "arm_phase",
    "hand_instance",
    "hand_phase",
    "bad_requests",
    "lost_requests",
];

const PE_STATUS: [&str; 5] = [
    "pe_running_instance",
    "pe_done_instance",
    "pe_abort_instance",
    "ignored_signals",
    "lost_signals",
];

/// The supervisor's sensor_out layout (also the task planner's sensor_in).
pub fn report_spec() -> EdgeSpec {
    let mut s = ring_spec("rep", REP_SLOTS, &REP_FIELDS);
    s.elements.extend(EdgeSpec::new(PE_STATUS).elements);
    for k in 0..BUFFER_SLOTS {
        for f in ["instance", "task", "state", "exec_s"] {
            s.elements
                .extend(EdgeSpec::new([format!("buf{k}_{f}")]).elements);
        }
    }
    s
}

/// Width of the report ring at the start of [`report_spec`].
pub fn report_ring_width() -> usize {
    REP_SLOTS * (REP_FIELDS.len() + 1)
}

pub struct SupervisorModule {
    sup: Supervisor,
    ops: RingReader,
    signals: RingReader,
    reports: RingWriter,
    exec: RingWriter,
    use_board: bool,
    board_writer: Option<Box<dyn BlackboardWriter>>,
    board: SkillBoard,
    queued_reports: Vec<Report>,
    queued_requests: Vec<(Domain, ExecRequest)>,
    /// Supervisor instance -> seq of the proactive suggestion it came from.
    pe_of: Vec<(u32, u64)>,
    pe_out: [f64; 3],
    scratch: Vec<f64>,
}

impl SupervisorModule {
    pub fn new(db: TaskDb, use_board: bool) -> SupervisorModule {
        SupervisorModule {
            sup: Supervisor::new(db),
            ops: RingReader::new(REQ_SLOTS, REQ_FIELDS.len()),
            signals: RingReader::new(SIGNAL_SLOTS, SIGNAL_FIELDS.len()),
            reports: RingWriter::new(REP_SLOTS, REP_FIELDS.len()),
            exec: RingWriter::new(EXEC_SLOTS, EXEC_FIELDS.len()),
            use_board,
            board_writer: None,
            board: SkillBoard::default(),
            queued_reports: Vec::new(),
            queued_requests: Vec::new(),
            pe_of: Vec::new(),
            pe_out: [0.0; 3],
            scratch: Vec::with_capacity(64),
        }
    }

    fn pe_event(&mut self, r: &Report) {
        let instance = r.instance();
        let Some(pos) = self.pe_of.iter().position(|(i, _)| *i == instance) else {
            return;
        };
        let seq = self.pe_of[pos].1 as f64;
        match r {
            Report::Started { .. } => self.pe_out[0] = seq,
            Report::Done { .. } => {
                self.pe_out[1] = seq;
                self.pe_of.remove(pos);
            }
            Report::Discarded { .. } => {}
            _ => {
                self.pe_out[2] = seq;
                self.pe_of.remove(pos);
            }
        }
    }

    fn apply(&mut self, op: SupervisorOp) {
        match op {
            SupervisorOp::Submit { req, pe_seq } => match self.sup.submit(req) {
                Ok(instance) if pe_seq > 0 => {
                    self.pe_of.push((instance, pe_seq));
                    // Bounded: a PE task ends long before 16 newer ones start.
                    if self.pe_of.len() > 16 {
                        self.pe_of.remove(0);
                    }
                }
                Ok(_) => {}
                Err(reason) => {
                    tracing::debug!(
                        "task {} discarded: {reason:?}",
                        self.sup.db().name(req.task)
                    );
                    if pe_seq > 0 {
                        self.pe_out[2] = pe_seq as f64;
                    }
                }
            },
            SupervisorOp::Abort { instance } => self.sup.abort(instance),
            SupervisorOp::AbortAll => self.sup.abort_all(),
        }
    }
}

fn state_id(s: EntryState) -> f64 {
    match s {
        EntryState::Pending => 1.0,
        EntryState::Running => 2.0,
        EntryState::Aborting(AbortReason::Abort) => 3.0,
        EntryState::Aborting(AbortReason::Timeout) => 4.0,
        EntryState::Failing(_) => 5.0,
    }
}

impl Module for SupervisorModule {
    fn interface(&self) -> Interface {
        let mut sin = ring_spec("s", SIGNAL_SLOTS, &SIGNAL_FIELDS);
        sin.elements.extend(EdgeSpec::new(SKILLS_STATUS).elements);
        let i = Interface::new()
            .control_in(ring_spec("r", REQ_SLOTS, &REQ_FIELDS))
            .control_out(ring_spec("x", EXEC_SLOTS, &EXEC_FIELDS))
            .sensor_in(sin)
            .sensor_out(report_spec());
        if self.use_board {
            i.writes(BOARD_PORT, SkillBoard::SIZE)
        } else {
            i
        }
    }

    fn attach(&mut self, blackboards: &mut dyn BlackboardAccess) -> Result<(), ModuleError> {
        if self.use_board {
            match blackboards.writer(BOARD_PORT) {
                Ok(w) => self.board_writer = Some(w),
                Err(e) => tracing::warn!(
                    "no skill blackboard ({e}): skill objects go on the request edge"
                ),
            }
        }
        Ok(())
    }

    fn sense(&mut self, cx: &Cycle, io: &mut SenseIo<'_>) -> Result<(), ModuleError> {
        let width = self.signals.width().min(io.sensor_in.width());
        if width > 0 && !io.sensor_in.is_stale(0) {
            let sup = &mut self.sup;
            self.signals.read(&io.sensor_in.values()[..width], |f| {
                match decode_signal(f) {
                    Some(s) => sup.on_signal(s),
                    None => sup.ignored_signals += 1,
                }
            });
        }
        self.sup.tick(cx.t());
        let mut reports = std::mem::take(&mut self.queued_reports);
        reports.extend(self.sup.drain_reports());
        let ring = report_ring_width();
        let out = io.sensor_out.values_mut();
        let (region, rest) = out.split_at_mut(ring.min(out.len()));
        for r in &reports {
            self.reports.push(region, &encode_report(r));
            self.pe_event(r);
        }
        self.queued_reports = reports;
        self.queued_reports.clear();
        self.queued_requests.extend(self.sup.drain_requests());
        self.scratch.clear();
        self.scratch.extend(self.pe_out);
        self.scratch.push(self.sup.ignored_signals as f64);
        self.scratch.push(self.signals.lost as f64);
        for slot in self.sup.buffer() {
            match slot {
                Some(e) => self.scratch.extend([
                    f64::from(e.instance),
                    e.task.to_f64(),
                    state_id(e.state),
                    e.exec_time,
                ]),
                None => self.scratch.extend([0.0; 4]),
            }
        }
        let n = self.scratch.len().min(rest.len());
        rest[..n].copy_from_slice(&self.scratch[..n]);
        Ok(())
    }

    fn control(&mut self, _cx: &Cycle, io: &mut ControlIo<'_>) -> Result<(), ModuleError> {
        let width = self.ops.width().min(io.control_in.width());
        if width > 0 && !io.control_in.is_stale(0) {
            let mut ops = Vec::new();
            self.ops
                .read(&io.control_in.values()[..width], |f| ops.push(decode_op(f)));
            for op in ops {
                match op {
                    Some(op) => self.apply(op),
                    None => tracing::warn!("malformed task request ignored"),
                }
            }
        }
        self.queued_reports.extend(self.sup.drain_reports());
        let mut requests = std::mem::take(&mut self.queued_requests);
        requests.extend(self.sup.drain_requests());
        let region = io.control_out.values_mut();
        for (domain, req) in requests.drain(..) {
            if let ExecRequest::Timeout { instance } = req {
                tracing::info!(
                    "watchdog: task instance {instance} timed out, aborting it into its safe state"
                );
            }
            let mut slot = None;
            if let (ExecRequest::Start(obj), Some(w)) = (req, self.board_writer.as_mut()) {
                let s = self.exec.next_slot();
                self.board.slots[s] = SkillObjectPod::from(obj);
                match mca_core::write_pod(w.as_mut(), &self.board) {
                    Ok(_) => slot = Some(s),
                    Err(e) => tracing::warn!(
                        "skill blackboard write failed ({e}): object sent on the edge"
                    ),
                }
            }
            self.exec.push(region, &encode_exec(domain, &req, slot));
        }
        self.queued_requests = requests;
        Ok(())
    }
}
