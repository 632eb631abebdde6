//! How skill requests and signals travel between the execution supervisor and the arm and
//! hand planners (`planner.supervisor` -> `robot.skills` and back), and the blackboard that
//! carries the skill objects (thesis 3.4.1: the supervisor instantiates the skill object on a
//! blackboard, the planner picks it up).
//!
//! * Requests: a ring ([`crate::ring`]) of [`EXEC_SLOTS`] slots with the fields
//!   [`EXEC_FIELDS`]: `op` (1 start, 2 abort, 3 timeout), `domain` (1 arm, 2 hand),
//!   `instance` (the task instance), `exec` (the [`ExecObject::id`], or 0 when the skill object
//!   waits on the blackboard), `p1 p2 p3` (the task parameters, when `exec` is set),
//!   `board_slot` (index into [`SkillBoard::slots`] when `exec` is 0).
//! * Signals: a ring of [`SIGNAL_SLOTS`] slots with [`SIGNAL_FIELDS`]: `instance`, `kind`
//!   (1 done, 2 exception, 3 safe state reached), `code` ([`ExceptionCode::id`], 0 otherwise).

use crate::skill::object::{
    Domain, ExceptionCode, ExecObject, ExecRequest, SignalKind, SkillObject, SkillSignal,
};

pub const EXEC_SLOTS: usize = 8;
pub const EXEC_FIELDS: [&str; 8] = [
    "op",
    "domain",
    "instance",
    "exec",
    "p1",
    "p2",
    "p3",
    "board_slot",
];
pub const SIGNAL_SLOTS: usize = 8;
pub const SIGNAL_FIELDS: [&str; 3] = ["instance", "kind", "code"];

/// The blackboard port name both modules declare (the config binds them to one blackboard).
pub const BOARD_PORT: &str = "skills";

/// A [`SkillObject`] as plain bytes on the blackboard.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct SkillObjectPod {
    /// 0 = empty slot.
    pub instance: u32,
    /// [`ExecObject::id`].
    pub exec: u16,
    pub pad: u16,
    pub params: [f64; 3],
}

/// The whole blackboard: one skill object per request slot.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct SkillBoard {
    pub slots: [SkillObjectPod; EXEC_SLOTS],
}

impl SkillBoard {
    pub const SIZE: usize = std::mem::size_of::<SkillBoard>();
}

impl From<SkillObject> for SkillObjectPod {
    fn from(o: SkillObject) -> SkillObjectPod {
        SkillObjectPod {
            instance: o.instance,
            exec: o.exec.id(),
            pad: 0,
            params: o.params,
        }
    }
}

impl SkillObjectPod {
    /// The skill object, when the slot holds a valid one.
    pub fn object(&self) -> Option<SkillObject> {
        let exec = ExecObject::from_f64(f64::from(self.exec))?;
        (self.instance != 0 && self.params.iter().all(|p| p.is_finite())).then_some(SkillObject {
            instance: self.instance,
            exec,
            params: self.params,
        })
    }
}

fn domain_id(d: Domain) -> f64 {
    match d {
        Domain::Arm => 1.0,
        Domain::Hand => 2.0,
    }
}

/// A decoded request.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ExecWire {
    /// A request complete on the edge.
    Request(ExecRequest),
    /// A start whose skill object is in this blackboard slot.
    StartFromBoard { instance: u32, slot: usize },
}

/// Encodes a request; `board_slot` is `Some` when the skill object of a start was put on the
/// blackboard instead of the edge.
pub fn encode_exec(domain: Domain, req: &ExecRequest, board_slot: Option<usize>) -> [f64; 8] {
    let d = domain_id(domain);
    match *req {
        ExecRequest::Start(o) => match board_slot {
            Some(slot) => [
                1.0,
                d,
                f64::from(o.instance),
                0.0,
                0.0,
                0.0,
                0.0,
                slot as f64,
            ],
            None => [
                1.0,
                d,
                f64::from(o.instance),
                f64::from(o.exec.id()),
                o.params[0],
                o.params[1],
                o.params[2],
                0.0,
            ],
        },
        ExecRequest::Abort { instance } => [2.0, d, f64::from(instance), 0.0, 0.0, 0.0, 0.0, 0.0],
        ExecRequest::Timeout { instance } => [3.0, d, f64::from(instance), 0.0, 0.0, 0.0, 0.0, 0.0],
    }
}

fn instance_of(v: f64) -> Option<u32> {
    (v.is_finite() && v >= 1.0 && v <= f64::from(u32::MAX) && v.fract() == 0.0).then_some(v as u32)
}

/// Decodes a request; `None` for anything malformed (the caller counts it).
pub fn decode_exec(f: &[f64]) -> Option<(Domain, ExecWire)> {
    let g = |i: usize| f.get(i).copied().unwrap_or(f64::NAN);
    let domain = match g(1) {
        1.0 => Domain::Arm,
        2.0 => Domain::Hand,
        _ => return None,
    };
    let instance = instance_of(g(2))?;
    let wire = match g(0) {
        1.0 if g(3) == 0.0 => {
            let slot = g(7);
            if !(slot >= 0.0 && slot < EXEC_SLOTS as f64 && slot.fract() == 0.0) {
                return None;
            }
            ExecWire::StartFromBoard {
                instance,
                slot: slot as usize,
            }
        }
        1.0 => {
            let params = [g(4), g(5), g(6)];
            if !params.iter().all(|p| p.is_finite()) {
                return None;
            }
            ExecWire::Request(ExecRequest::Start(SkillObject {
                instance,
                exec: ExecObject::from_f64(g(3))?,
                params,
            }))
        }
        2.0 => ExecWire::Request(ExecRequest::Abort { instance }),
        3.0 => ExecWire::Request(ExecRequest::Timeout { instance }),
        _ => return None,
    };
    Some((domain, wire))
}

pub fn encode_signal(s: &SkillSignal) -> [f64; 3] {
    let code = match s.kind {
        SignalKind::Exception(c) => f64::from(c.id()),
        _ => 0.0,
    };
    [f64::from(s.instance), f64::from(s.kind.id()), code]
}

pub fn decode_signal(f: &[f64]) -> Option<SkillSignal> {
    let g = |i: usize| f.get(i).copied().unwrap_or(f64::NAN);
    let instance = instance_of(g(0))?;
    let kind = match g(1) {
        1.0 => SignalKind::Done,
        2.0 => SignalKind::Exception(ExceptionCode::from_f64(g(2))?),
        3.0 => SignalKind::SafeReached,
        _ => return None,
    };
    Some(SkillSignal { instance, kind })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn requests_and_signals_round_trip() {
        let o = SkillObject {
            instance: 7,
            exec: ExecObject::GraspPrism5,
            params: [10.0, 0.0, -1.5],
        };
        for req in [
            ExecRequest::Start(o),
            ExecRequest::Abort { instance: 7 },
            ExecRequest::Timeout { instance: 9 },
        ] {
            let v = encode_exec(Domain::Hand, &req, None);
            assert_eq!(
                decode_exec(&v),
                Some((Domain::Hand, ExecWire::Request(req)))
            );
        }
        let v = encode_exec(Domain::Arm, &ExecRequest::Start(o), Some(3));
        assert_eq!(
            decode_exec(&v),
            Some((
                Domain::Arm,
                ExecWire::StartFromBoard {
                    instance: 7,
                    slot: 3
                }
            ))
        );
        for kind in [
            SignalKind::Done,
            SignalKind::SafeReached,
            SignalKind::Exception(ExceptionCode::GraspMissed),
        ] {
            let s = SkillSignal { instance: 42, kind };
            assert_eq!(decode_signal(&encode_signal(&s)), Some(s));
        }
        let pod = SkillObjectPod::from(o);
        assert_eq!(pod.object(), Some(o));
        assert_eq!(SkillObjectPod::default().object(), None);
    }

    proptest! {
        #[test]
        fn garbage_never_panics(v in proptest::collection::vec(proptest::num::f64::ANY, 0..10)) {
            let _ = decode_exec(&v);
            let _ = decode_signal(&v);
        }
    }
}
