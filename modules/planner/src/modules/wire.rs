//! Edge layouts between the planning modules (all lists of f64; events ride on rings of
//! [`mca_robot::ring`], so none is lost between parts or rates).
//!
//! * MMI command channel (dialog manager, other MMI -> task planner), 7 elements
//!   [`MMI_FIELDS`]: `kind` (0 none, 1 task, 2 stop, 3 answer), `task` (task index + 1 in the
//!   task database), `p1 p2 p3`, `answer` (1 yes, 2 no), `seq` (+1 per command; a new value is
//!   a new command). Latest value: of two commands within one planner cycle only the second
//!   arrives, which is fine for an utterance a second.
//! * The tactile language's channel is a ring of [`TAC_SLOTS`] slots ([`tac_ring_spec`]) of
//!   the same fields without `seq` ([`MMI_RING_FIELDS`]): the DFA may send two commands 1 ms
//!   apart, and both must reach the 10 Hz planner.
//! * Task requests (task planner -> supervisor): ring `r0..r7` of [`REQ_FIELDS`]: `op`
//!   (1 submit, 2 abort `instance`, 3 abort all), `task`, `source` (1 MMI, 2 PE, 3 idle),
//!   `pe_flag`, `p1 p2 p3`, `req` (the planner's request number), `pe_seq` (the proactive
//!   suggestion's seq for a PE task, else 0), `instance`.
//! * Reports (supervisor -> task planner): ring `rep0..rep7` of [`REP_FIELDS`]: `kind`
//!   (1 started, 2 discarded, 3 done, 4 exception, 5 timed out, 6 aborted), `instance`, `task`,
//!   `req`, `code` (exception code, or the discard reason).

use mca_robot::skill::ExceptionCode;

use crate::planner::{Answer, MmiAction};
use crate::supervisor::{DiscardReason, Report, Source, TaskRequest};
use crate::taskdb::TaskId;

pub const MMI_FIELDS: [&str; 7] = ["kind", "task", "p1", "p2", "p3", "answer", "seq"];
/// The fields of one slot of an MMI ring: the channel without its `seq` (the ring numbers
/// the events itself).
pub const MMI_RING_FIELDS: [&str; 6] = ["kind", "task", "p1", "p2", "p3", "answer"];
/// Slots of the tactile channel's ring: the language sends commands up to 1 ms apart, the
/// planner reads at 10 Hz, so up to this many commands per planner cycle arrive whole.
pub const TAC_SLOTS: usize = 4;

/// The tactile MMI channel as a ring ([`mca_robot::ring`]): `tac0_seq tac0_kind tac0_task
/// tac0_p1 tac0_p2 tac0_p3 tac0_answer` .. `tac3_*`; event number n is in slot (n-1) % 4.
pub fn tac_ring_spec() -> mca_core::EdgeSpec {
    mca_robot::ring::ring_spec("tac", TAC_SLOTS, &MMI_RING_FIELDS)
}
pub const REQ_SLOTS: usize = 8;
pub const REQ_FIELDS: [&str; 10] = [
    "op", "task", "source", "pe_flag", "p1", "p2", "p3", "req", "pe_seq", "instance",
];
pub const REP_SLOTS: usize = 8;
pub const REP_FIELDS: [&str; 5] = ["kind", "instance", "task", "req", "code"];

/// What an MMI channel carries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MmiEvent {
    Action(MmiAction),
    Answer(Answer),
}

/// Encodes an MMI command (without its seq) as the first six channel elements.
pub fn encode_mmi(e: &MmiEvent) -> [f64; 6] {
    match *e {
        MmiEvent::Action(MmiAction::Task { task, params }) => {
            [1.0, task.to_f64(), params[0], params[1], params[2], 0.0]
        }
        MmiEvent::Action(MmiAction::Stop) => [2.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        MmiEvent::Answer(a) => [
            3.0,
            0.0,
            0.0,
            0.0,
            0.0,
            if a == Answer::Yes { 1.0 } else { 2.0 },
        ],
    }
}

/// Decodes the six command elements; `None` for kind 0 or anything malformed.
pub fn decode_mmi(f: &[f64]) -> Option<MmiEvent> {
    let g = |i: usize| f.get(i).copied().unwrap_or(f64::NAN);
    match g(0) {
        1.0 => {
            let params = [g(2), g(3), g(4)];
            params.iter().all(|p| p.is_finite()).then_some(())?;
            Some(MmiEvent::Action(MmiAction::Task {
                task: TaskId::from_f64(g(1))?,
                params,
            }))
        }
        2.0 => Some(MmiEvent::Action(MmiAction::Stop)),
        3.0 => match g(5) {
            1.0 => Some(MmiEvent::Answer(Answer::Yes)),
            2.0 => Some(MmiEvent::Answer(Answer::No)),
            _ => None,
        },
        _ => None,
    }
}

/// What the task planner asks of the supervisor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SupervisorOp {
    Submit { req: TaskRequest, pe_seq: u64 },
    Abort { instance: u32 },
    AbortAll,
}

fn source_of(id: f64, flag: f64) -> Option<Source> {
    match id {
        1.0 => Some(Source::Mmi),
        2.0 => Some(Source::Pe { flag: flag >= 0.5 }),
        3.0 => Some(Source::Idle),
        _ => None,
    }
}

fn count(v: f64) -> Option<u32> {
    (v.is_finite() && v >= 0.0 && v <= f64::from(u32::MAX) && v.fract() == 0.0).then_some(v as u32)
}

pub fn encode_op(op: &SupervisorOp) -> [f64; 10] {
    match *op {
        SupervisorOp::Submit { req, pe_seq } => {
            let flag = matches!(req.source, Source::Pe { flag: true });
            [
                1.0,
                req.task.to_f64(),
                f64::from(req.source.id()),
                f64::from(u8::from(flag)),
                req.params[0],
                req.params[1],
                req.params[2],
                f64::from(req.req),
                pe_seq as f64,
                0.0,
            ]
        }
        SupervisorOp::Abort { instance } => [
            2.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            f64::from(instance),
        ],
        SupervisorOp::AbortAll => [3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    }
}

pub fn decode_op(f: &[f64]) -> Option<SupervisorOp> {
    let g = |i: usize| f.get(i).copied().unwrap_or(f64::NAN);
    match g(0) {
        1.0 => {
            let params = [g(4), g(5), g(6)];
            params.iter().all(|p| p.is_finite()).then_some(())?;
            Some(SupervisorOp::Submit {
                req: TaskRequest {
                    task: TaskId::from_f64(g(1))?,
                    source: source_of(g(2), g(3))?,
                    params,
                    req: count(g(7))?,
                },
                pe_seq: u64::from(count(g(8))?),
            })
        }
        2.0 => Some(SupervisorOp::Abort {
            instance: count(g(9)).filter(|i| *i > 0)?,
        }),
        3.0 => Some(SupervisorOp::AbortAll),
        _ => None,
    }
}

pub fn encode_report(r: &Report) -> [f64; 5] {
    let t = |t: TaskId| t.to_f64();
    match *r {
        Report::Started {
            instance,
            task,
            req,
        } => [1.0, f64::from(instance), t(task), f64::from(req), 0.0],
        Report::Discarded { task, req, reason } => {
            [2.0, 0.0, t(task), f64::from(req), f64::from(reason.id())]
        }
        Report::Done { instance, task } => [3.0, f64::from(instance), t(task), 0.0, 0.0],
        Report::Exception {
            instance,
            task,
            code,
        } => [4.0, f64::from(instance), t(task), 0.0, f64::from(code.id())],
        Report::TimedOut { instance, task } => [5.0, f64::from(instance), t(task), 0.0, 0.0],
        Report::Aborted { instance, task } => [6.0, f64::from(instance), t(task), 0.0, 0.0],
    }
}

fn discard_reason(v: f64) -> Option<DiscardReason> {
    [
        DiscardReason::MmiTaskRunning,
        DiscardReason::PeTaskRunning,
        DiscardReason::Busy,
        DiscardReason::BufferFull,
        DiscardReason::UnknownTask,
    ]
    .into_iter()
    .find(|r| f64::from(r.id()) == v)
}

pub fn decode_report(f: &[f64]) -> Option<Report> {
    let g = |i: usize| f.get(i).copied().unwrap_or(f64::NAN);
    let instance = count(g(1))?;
    let task = TaskId::from_f64(g(2))?;
    let req = count(g(3))?;
    Some(match g(0) {
        1.0 => Report::Started {
            instance,
            task,
            req,
        },
        2.0 => Report::Discarded {
            task,
            req,
            reason: discard_reason(g(4))?,
        },
        3.0 => Report::Done { instance, task },
        4.0 => Report::Exception {
            instance,
            task,
            code: ExceptionCode::from_f64(g(4))?,
        },
        5.0 => Report::TimedOut { instance, task },
        6.0 => Report::Aborted { instance, task },
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn everything_round_trips() {
        let task = TaskId(3);
        for e in [
            MmiEvent::Action(MmiAction::Task {
                task,
                params: [0.1, -0.2, 0.3],
            }),
            MmiEvent::Action(MmiAction::Stop),
            MmiEvent::Answer(Answer::Yes),
            MmiEvent::Answer(Answer::No),
        ] {
            assert_eq!(decode_mmi(&encode_mmi(&e)), Some(e));
        }
        for op in [
            SupervisorOp::Submit {
                req: TaskRequest {
                    task,
                    source: Source::Pe { flag: true },
                    params: [1.0, 2.0, 3.0],
                    req: 17,
                },
                pe_seq: 5,
            },
            SupervisorOp::Submit {
                req: TaskRequest {
                    task,
                    source: Source::Idle,
                    params: [0.0; 3],
                    req: 1,
                },
                pe_seq: 0,
            },
            SupervisorOp::Abort { instance: 9 },
            SupervisorOp::AbortAll,
        ] {
            assert_eq!(decode_op(&encode_op(&op)), Some(op));
        }
        for r in [
            Report::Started {
                instance: 4,
                task,
                req: 2,
            },
            Report::Discarded {
                task,
                req: 3,
                reason: DiscardReason::PeTaskRunning,
            },
            Report::Done { instance: 4, task },
            Report::Exception {
                instance: 4,
                task,
                code: ExceptionCode::GraspMissed,
            },
            Report::TimedOut { instance: 4, task },
            Report::Aborted { instance: 4, task },
        ] {
            assert_eq!(decode_report(&encode_report(&r)), Some(r));
        }
    }

    proptest! {
        #[test]
        fn garbage_never_panics(v in proptest::collection::vec(proptest::num::f64::ANY, 0..12)) {
            let _ = decode_mmi(&v);
            let _ = decode_op(&v);
            let _ = decode_report(&v);
        }
    }
}
