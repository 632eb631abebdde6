//! Framework adapters of this crate, one file per module type; edge layouts in [`wire`]:
//!
//! * `planner.dialog` ([`dialog`]): the dialog manager MMI, text in, commands and answers out.
//! * `planner.task_planner` ([`task_planner`]): Fig. 3.4, MMI channels and the proactive
//!   suggestion in, task requests to the supervisor out.
//! * `planner.supervisor` ([`supervisor`]): Figs 3.6 and 3.7, task requests in, skill
//!   requests to `robot.skills` out, skill signals in, reports out.
//! * `planner.script` ([`script`]): a scripted MMI for demos and tests.
//!
//! ```text
//!  dialog / script / language ──MMI──> task_planner ──requests──> supervisor ──skill requests──> robot.skills ──setpoints──> robot.sim
//!  proactive.execution ──pe──────────┘      ^  reports  <────────────┘   ^   signals   <────────────┘   ^   state   <─────────┘
//!                           questions to dialog, status to script      pe_* to proactive.execution
//! ```

pub mod dialog;
pub mod script;
pub mod supervisor;
pub mod task_planner;
pub mod wire;

#[cfg(test)]
mod tests;

use mca_core::{BuildError, ModuleDescriptor, ParamSet, ParamSpec, Registry, RegistryError};

use crate::dialog::DialogManager;
use crate::planner::PlannerConfig;
use crate::taskdb::TaskDb;

fn tasks_param() -> ParamSpec {
    ParamSpec::str(
        "tasks",
        "",
        "task database file; empty = the built-in config/tasks.csv",
    )
    .startup_only()
}

fn load_db(p: &ParamSet) -> Result<TaskDb, BuildError> {
    let path = p.str("tasks")?;
    if path.is_empty() {
        TaskDb::builtin()
    } else {
        TaskDb::load(std::path::Path::new(path))
    }
    .map_err(|e| BuildError::Invalid(e.to_string()))
}

/// Resolves the `pe_tasks` list (one task name per proactive action, in table order).
pub fn pe_tasks(list: &str, db: &TaskDb) -> Result<Vec<crate::taskdb::TaskId>, String> {
    list.split(',')
        .map(str::trim)
        .enumerate()
        .map(|(i, name)| {
            db.find(name)
                .map_err(|e| format!("pe_tasks entry {} (action {}): {e}", i + 1, i + 1))
        })
        .collect()
}

/// Registers every module type of this crate.
pub fn register(r: &mut Registry) -> Result<(), RegistryError> {
    r.register(ModuleDescriptor {
        type_name: "planner.dialog",
        doc: "dialog manager MMI: utterance text in (edge or `mca say` request), task command or yes/no answer and reply text out",
        params: vec![tasks_param()],
        build: |p| Ok(Box::new(dialog::DialogModule::new(DialogManager::new(load_db(p)?)))),
    })?;
    r.register(ModuleDescriptor {
        type_name: "planner.task_planner",
        doc: "task planner (Fig. 3.4): MMI commands by priority, proactive suggestion, idle task; task requests out (10 Hz)",
        params: vec![
            tasks_param(),
            ParamSpec::f64("idle_after", 2.0, "seconds without work before the idle task starts")
                .range(0.0, 3600.0)
                .startup_only(),
            ParamSpec::f64("answer_timeout", 20.0, "seconds a question waits for the user's answer")
                .range(0.1, 3600.0)
                .startup_only(),
            ParamSpec::str(
                "pe_tasks",
                task_planner::DEFAULT_PE_TASKS,
                "task for each proactive action 1..M, comma-separated, in the order of the proactive tables",
            )
            .startup_only(),
        ],
        build: |p| {
            let db = load_db(p)?;
            let pe = pe_tasks(p.str("pe_tasks")?, &db).map_err(BuildError::Invalid)?;
            let config = PlannerConfig {
                idle_after: p.f64("idle_after")?,
                answer_timeout: p.f64("answer_timeout")?,
            };
            let m = task_planner::PlannerModule::new(db, config, pe).map_err(BuildError::Invalid)?;
            Ok(Box::new(m))
        },
    })?;
    r.register(ModuleDescriptor {
        type_name: "planner.supervisor",
        doc: "execution supervisor (Figs 3.6, 3.7): task buffer, start or discard, watchdog; skill requests out, instance-tagged reports up (10 Hz)",
        params: vec![
            tasks_param(),
            ParamSpec::bool(
                "blackboard",
                false,
                "put skill objects on the blackboard port 'skills' (else on the request edge)",
            )
            .startup_only(),
        ],
        build: |p| {
            Ok(Box::new(supervisor::SupervisorModule::new(
                load_db(p)?,
                p.bool("blackboard")?,
            )))
        },
    })?;
    r.register(ModuleDescriptor {
        type_name: "planner.script",
        doc: "scripted MMI: sends a list of commands at given times or after the previous task ended",
        params: vec![
            tasks_param(),
            ParamSpec::str("commands", "", "entries 'WHEN NAME [p1 p2 p3]' separated by ';' (WHEN = @seconds or +seconds after the previous task ended)")
                .startup_only(),
            ParamSpec::str("channel", "tac", "task planner channel the script is wired to: dlg, tac or mmi")
                .startup_only(),
        ],
        build: |p| {
            let db = load_db(p)?;
            let entries = script::parse(p.str("commands")?, &db).map_err(BuildError::Invalid)?;
            let ch = p.str("channel")?;
            let channel = task_planner::CHANNELS
                .iter()
                .position(|c| *c == ch)
                .ok_or_else(|| BuildError::Invalid(format!("channel '{ch}' is not dlg, tac or mmi")))?;
            Ok(Box::new(script::ScriptModule::new(entries, channel)))
        },
    })?;
    Ok(())
}
