//! Skills (the task execution layer): plain-data skill objects, the skill state machine, the
//! library of execution objects, the arm and hand planners that run them, and the wire formats
//! between the execution supervisor and the planners.

pub mod engine;
pub mod executor;
pub mod library;
pub mod object;
pub mod wire;

pub use engine::{Phase, RollbackPlan, Skill, Step};
pub use executor::{Executor, RequestError};
pub use object::{
    Domain, ExceptionCode, ExecObject, ExecRequest, SignalKind, SkillObject, SkillSignal,
};
