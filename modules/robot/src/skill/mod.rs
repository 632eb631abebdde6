//! Skills (the task execution layer): plain-data skill objects, the skill state machine, the
//! library of execution objects, and the arm and hand planners that run them.

pub mod engine;
pub mod executor;
pub mod library;
pub mod object;

pub use engine::{Phase, RollbackPlan, Skill, Step};
pub use executor::{Executor, RequestError};
pub use object::{
    Domain, ExceptionCode, ExecObject, ExecRequest, SignalKind, SkillObject, SkillSignal,
};
