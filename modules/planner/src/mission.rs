//! The two test missions of thesis 4.5.2, run from scripted tactile commands on [`System`].
//!
//! * Bottle: from the start pose move the hand along all three axes to a bottle about 50 cm
//!   away, grasp it sideways with a 5-finger prismatic grasp, return to the start pose.
//! * Cup: from the same start turn the hand by 90 degrees (approach pointing down), move over
//!   a cup, grasp it from the top with two fingers inside and the thumb outside, lift it.
//!
//! The moves are computed from where the objects stand, as a user steering in direct robot
//! control mode would; each command is given `THINK_S` after the previous task finished.

use serde::Serialize;

use mca_robot::world::{Place, TABLE_Z};
use mca_robot::{GraspType, ObjectKind, RobotDriver, SimRobot};

use crate::planner::{MmiAction, MmiSource, PlannerConfig};
use crate::supervisor::Report;
use crate::system::{Event, System};
use crate::taskdb::{TaskDb, UnknownTask};

/// The user's pause between the end of a task and the next command, seconds.
pub const THINK_S: f64 = 0.5;
/// A mission that has not ended after this many simulated seconds fails.
pub const LIMIT_S: f64 = 300.0;

/// Which mission.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Mission {
    Bottle,
    Cup,
}

impl Mission {
    pub fn name(self) -> &'static str {
        match self {
            Mission::Bottle => "bottle",
            Mission::Cup => "cup",
        }
    }

    fn object(self) -> ObjectKind {
        match self {
            Mission::Bottle => ObjectKind::Bottle,
            Mission::Cup => ObjectKind::Cup,
        }
    }
}

/// One scripted command and how it ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepLog {
    pub task: String,
    pub params: [f64; 3],
    pub issued_s: f64,
    pub ended_s: f64,
    pub outcome: String,
}

/// What a mission run produced.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MissionOutcome {
    pub mission: Mission,
    pub tasks_started: u32,
    pub tasks_finished: u32,
    pub tasks_aborted: u32,
    pub tasks_failed: u32,
    /// Simulated seconds from the first command to the end of the last task.
    pub mission_time_s: f64,
    /// The object ends where the mission wants it.
    pub completed: bool,
    pub object: &'static str,
    pub object_place: String,
    pub grasp: Option<String>,
    /// Distance of the tool from the pose the mission ends in, metres.
    pub final_tool_error_m: f64,
    pub steps: Vec<StepLog>,
}

fn script(m: Mission, sim: &SimRobot) -> Vec<(&'static str, [f64; 3])> {
    let start = sim.state().tool.position;
    let target = sim
        .state()
        .object(m.object())
        .map(|o| o.grasp_point)
        .unwrap_or(start);
    let d = target - start;
    match m {
        Mission::Bottle => vec![
            ("startrarm", [0.0; 3]),
            // Forward to just short of the bottle, across, down, then the last 12 cm along the
            // approach axis so the open hand slides around the bottle from the side.
            ("move_tcp", [d.x - 0.12, 0.0, 0.0]),
            ("move_tcp", [0.0, d.y, 0.0]),
            ("move_tcp", [0.0, 0.0, d.z]),
            ("move_tcp", [0.12, 0.0, 0.0]),
            ("gesture_prismatic5", [10.0, 0.0, 0.0]),
            ("startrarm", [0.0; 3]),
        ],
        Mission::Cup => vec![
            ("startrarm", [0.0; 3]),
            // Pitch the hand 90 degrees: the approach axis now points down.
            ("rotate_hand", [90.0, 0.0, 0.0]),
            ("move_tcp", [0.0, d.y, 0.0]),
            ("move_tcp", [d.x, 0.0, 0.0]),
            ("move_tcp", [0.0, 0.0, d.z]),
            ("gesture_cup_top", [8.0, 0.0, 0.0]),
            ("move_tcp", [0.0, 0.0, 0.10]),
        ],
    }
}

/// Runs a mission on the kitchen scene.
pub fn run(m: Mission, db: TaskDb) -> Result<MissionOutcome, UnknownTask> {
    let robot = SimRobot::kitchen();
    let start_pose = mca_robot::sim::start_pose();
    let steps = script(m, &robot);
    let mut ids = Vec::new();
    for (name, params) in &steps {
        ids.push((db.find(name)?, *params, *name));
    }
    let mut sys = System::new(db, robot, PlannerConfig::default())?;
    let mut log: Vec<StepLog> = Vec::new();
    let mut first = None;
    let mut failed = false;
    for (task, params, name) in ids {
        sys.run_for(THINK_S);
        let issued = sys.now();
        first.get_or_insert(issued);
        let seen = sys.events.len();
        sys.command(MmiSource::Tactile, MmiAction::Task { task, params });
        // The task this command started ends with a terminal report for its instance.
        let mut instance = None;
        let mut outcome = None;
        let ended = sys.run_until(LIMIT_S, |s| {
            for (_, e) in &s.events[seen..] {
                if let Event::Report(r) = e {
                    match *r {
                        Report::Started {
                            instance: i,
                            task: t,
                            ..
                        } if t == task => {
                            instance.get_or_insert(i);
                        }
                        Report::Discarded { task: t, .. } if t == task => {
                            outcome = Some("discarded");
                        }
                        Report::Done { instance: i, .. } if Some(i) == instance => {
                            outcome = Some("done");
                        }
                        Report::Exception { instance: i, .. } if Some(i) == instance => {
                            outcome = Some("exception");
                        }
                        Report::TimedOut { instance: i, .. } if Some(i) == instance => {
                            outcome = Some("timed out");
                        }
                        Report::Aborted { instance: i, .. } if Some(i) == instance => {
                            outcome = Some("aborted");
                        }
                        _ => {}
                    }
                }
            }
            outcome.is_some()
        });
        let outcome = if ended {
            outcome.unwrap_or("?")
        } else {
            "hung"
        };
        log.push(StepLog {
            task: name.to_string(),
            params,
            issued_s: issued,
            ended_s: sys.now(),
            outcome: outcome.to_string(),
        });
        if outcome != "done" {
            failed = true;
            break;
        }
    }
    let st = sys.robot.state().clone();
    let obj = sys.robot.world.object(m.object()).copied();
    let place = obj.map(|o| o.place);
    let grasp = obj.and_then(|o| o.held_with);
    let (want_grasp, tool_error) = match m {
        Mission::Bottle => (GraspType::Prismatic5, st.tool.distance(&start_pose).0),
        Mission::Cup => (GraspType::RimTwoInThumbOut, 0.0),
    };
    let lifted = obj.is_some_and(|o| o.grasp_point.z > TABLE_Z + 0.09 + 0.05);
    let completed = !failed
        && place == Some(Place::InHand)
        && grasp == Some(want_grasp)
        && match m {
            Mission::Bottle => tool_error < 0.01,
            Mission::Cup => lifted,
        };
    let stats = sys.planner.stats;
    Ok(MissionOutcome {
        mission: m,
        tasks_started: stats.started,
        tasks_finished: stats.finished,
        tasks_aborted: stats.aborted + stats.timed_out,
        tasks_failed: stats.exceptions,
        mission_time_s: log.last().map_or(0.0, |l| l.ended_s) - first.unwrap_or(0.0),
        completed,
        object: m.object().name(),
        object_place: format!("{:?}", place.unwrap_or(Place::Dropped)),
        grasp: grasp.map(|g| format!("{g:?}")),
        final_tool_error_m: tool_error,
        steps: log,
    })
}
