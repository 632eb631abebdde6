//! `mca mission bottle|cup [--json]`: runs a test mission of thesis 4.5.2 in one process on
//! simulated time (planner, supervisor, skills and simulated robot) and prints the outcome.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use mca_planner::TaskDb;
use mca_planner::mission::{self, Mission};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Which mission: `bottle` or `cup`.
    #[arg(value_enum)]
    mission: Which,
    /// Print the outcome as JSON.
    #[arg(long)]
    json: bool,
    /// Task database to use instead of the built-in config/tasks.csv.
    #[arg(long)]
    tasks: Option<PathBuf>,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
enum Which {
    Bottle,
    Cup,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let db = match &args.tasks {
        Some(p) => TaskDb::load(p)?,
        None => TaskDb::builtin().context("the built-in task database")?,
    };
    let m = match args.mission {
        Which::Bottle => Mission::Bottle,
        Which::Cup => Mission::Cup,
    };
    let o = mission::run(m, db).context("the mission needs a task the database lacks")?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&o)?);
    } else {
        println!("mission {}", o.mission.name());
        for s in &o.steps {
            println!(
                "  {:>7.2} s  {:<20} [{:>6.3} {:>6.3} {:>6.3}]  {} at {:.2} s",
                s.issued_s, s.task, s.params[0], s.params[1], s.params[2], s.outcome, s.ended_s
            );
        }
        println!(
            "tasks started {}, finished {}, aborted {}, failed {}",
            o.tasks_started, o.tasks_finished, o.tasks_aborted, o.tasks_failed
        );
        println!("mission time {:.2} s (simulated)", o.mission_time_s);
        println!(
            "{} {} (grasp {}), completed: {}",
            o.object,
            o.object_place,
            o.grasp.as_deref().unwrap_or("none"),
            o.completed
        );
    }
    Ok(if o.completed {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
