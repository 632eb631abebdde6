//! Task planner, execution supervisor, task database and dialog manager MMI (thesis ch. 3).
//!
//! * [`TaskDb`] is the task information database (Table 3.1), read from `config/tasks.csv`.
//! * [`TaskPlanner`] selects what to run (Fig. 3.4): MMI commands by priority, confirmation
//!   through the dialog manager, the proactive suggestion, the idle task, exception handling.
//!   It emits [`planner::Output`]s and consumes [`supervisor::Report`]s.
//! * [`Supervisor`] decides start or discard (Fig. 3.6), keeps the task buffer (Table 3.2),
//!   runs the watchdog and the execution FSM (Fig. 3.7), and sends
//!   [`mca_robot::skill::ExecRequest`]s to the arm and hand planners of `mca-robot`.
//! * [`DialogManager`] turns typed utterances into commands and answers.
//! * [`System`] wires all of them to the simulated robot on simulated time; [`mission`] runs
//!   the test missions of thesis 4.5.2 on it. `modules` wraps the layers as framework modules.
//!
//! ```
//! use mca_planner::{System, TaskDb, planner::PlannerConfig};
//! let mut sys = System::new(TaskDb::builtin().unwrap(), mca_robot::SimRobot::kitchen(),
//!                           PlannerConfig::default()).unwrap();
//! assert_eq!(sys.say("get the bottle"), "OK, I will get the bottle.");
//! sys.run_until(60.0, |s| s.robot.world.held().is_some());
//! assert_eq!(sys.robot.world.held().map(|o| o.kind), Some(mca_robot::ObjectKind::Bottle));
//! ```

pub mod dialog;
pub mod mission;
pub mod modules;
pub mod planner;
pub mod supervisor;
pub mod system;
pub mod taskdb;

#[cfg(test)]
mod scenario_tests;

pub use dialog::{DialogManager, DialogOutput, DialogReply};
pub use modules::register;
pub use planner::TaskPlanner;
pub use supervisor::Supervisor;
pub use system::System;
pub use taskdb::{TaskDb, TaskDbError, TaskId};
