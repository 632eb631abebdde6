//! The arm planner and the hand planner (thesis 3.4.1): each takes [`ExecRequest`]s from the
//! execution supervisor, instantiates the skill, runs it every cycle and raises its signals.

use crate::driver::{RobotState, Setpoints};
use crate::skill::engine::{Phase, Skill};
use crate::skill::library;
use crate::skill::object::{Domain, ExecRequest, SignalKind, SkillSignal};

/// One planner: at most one skill at a time.
#[derive(Debug, Clone)]
pub struct Executor {
    pub domain: Domain,
    skill: Option<Skill>,
}

/// A request the executor refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum RequestError {
    /// The execution object belongs to the other planner.
    #[error("execution object for the {0:?} planner sent to the other one")]
    WrongDomain(Domain),
}

impl Executor {
    pub fn new(domain: Domain) -> Executor {
        Executor {
            domain,
            skill: None,
        }
    }

    /// The instance currently instantiated, if any (done or safe skills are dropped).
    pub fn current(&self) -> Option<u32> {
        self.skill.as_ref().map(|s| s.object.instance)
    }

    /// Phase of the current skill.
    pub fn phase(&self) -> Option<Phase> {
        self.skill.as_ref().map(Skill::phase)
    }

    /// Takes a request. A start replaces whatever ran (the supervisor aborts first; a skill it
    /// replaces without an abort simply stops, holding). Abort and timeout for an instance
    /// that is not the current one are ignored: they belong to a finished task.
    pub fn request(&mut self, req: &ExecRequest, st: &RobotState) -> Result<(), RequestError> {
        match req {
            ExecRequest::Start(obj) => {
                if obj.exec.domain() != self.domain {
                    return Err(RequestError::WrongDomain(obj.exec.domain()));
                }
                self.skill = Some(library::build(*obj, st));
            }
            ExecRequest::Abort { instance } | ExecRequest::Timeout { instance } => {
                if let Some(s) = self
                    .skill
                    .as_mut()
                    .filter(|s| s.object.instance == *instance)
                {
                    s.abort(st);
                }
            }
        }
        Ok(())
    }

    /// Runs the current skill for one cycle.
    pub fn step(&mut self, st: &RobotState, dt: f64, out: &mut Setpoints) -> Option<SkillSignal> {
        let skill = self.skill.as_mut()?;
        let kind = skill.step(st, dt, out)?;
        let instance = skill.object.instance;
        if matches!(kind, SignalKind::Done | SignalKind::SafeReached) {
            self.skill = None;
        }
        Some(SkillSignal { instance, kind })
    }
}
