//! [`System`]: the whole stack in one process on simulated time, without the framework
//! runtime: simulated robot (1 kHz), arm and hand planners (1 kHz), execution supervisor,
//! task planner and dialog manager (100 Hz). The missions and the scenario tests run on it.

use mca_robot::skill::{Domain, Executor};
use mca_robot::{RobotDriver, Setpoints, SimRobot};

use crate::dialog::{DialogManager, DialogOutput};
use crate::planner::{MmiAction, MmiSource, Output, PlannerConfig, TaskPlanner};
use crate::supervisor::{Report, Supervisor};
use crate::taskdb::{TaskDb, UnknownTask};

/// Robot and skill period, seconds (the fast part).
pub const FAST_DT: f64 = 0.001;
/// Fast steps per planning cycle (planner and supervisor at 100 Hz).
pub const SLOW_EVERY: u64 = 10;

/// One line of what happened, for logs and tests.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    Report(Report),
    /// The robot said something (a reply or a question).
    Said(String),
    Telepresence,
}

/// Everything in one process.
pub struct System {
    pub robot: SimRobot,
    pub arm: Executor,
    pub hand: Executor,
    pub supervisor: Supervisor,
    pub planner: TaskPlanner,
    pub dialog: DialogManager,
    setpoints: Setpoints,
    steps: u64,
    /// Everything reported, with the simulated time.
    pub events: Vec<(f64, Event)>,
}

impl System {
    pub fn new(db: TaskDb, robot: SimRobot, config: PlannerConfig) -> Result<System, UnknownTask> {
        Ok(System {
            planner: TaskPlanner::new(&db, config)?,
            dialog: DialogManager::new(db.clone()),
            supervisor: Supervisor::new(db),
            robot,
            arm: Executor::new(Domain::Arm),
            hand: Executor::new(Domain::Hand),
            setpoints: Setpoints::default(),
            steps: 0,
            events: Vec::new(),
        })
    }

    /// Simulated seconds since the start.
    pub fn now(&self) -> f64 {
        self.steps as f64 * FAST_DT
    }

    /// A typed utterance to the dialog manager; returns the robot's reply.
    pub fn say(&mut self, text: &str) -> String {
        let reply = self.dialog.hear(text);
        match reply.output {
            Some(DialogOutput::Command(a)) => self.planner.mmi(MmiSource::Dialog, a),
            Some(DialogOutput::Answer(a)) => self.planner.answer(a),
            None => {}
        }
        let now = self.now();
        self.events.push((now, Event::Said(reply.text.clone())));
        reply.text
    }

    /// A command from another MMI (the tactile language in the missions).
    pub fn command(&mut self, source: MmiSource, action: MmiAction) {
        self.planner.mmi(source, action);
    }

    /// Advances one fast step.
    pub fn step(&mut self) {
        let st = self.robot.state().clone();
        for ex in [&mut self.arm, &mut self.hand] {
            if let Some(sig) = ex.step(&st, FAST_DT, &mut self.setpoints) {
                self.supervisor.on_signal(sig);
            }
        }
        self.robot.command(&self.setpoints);
        self.robot.step(FAST_DT);
        self.steps += 1;
        if self.steps.is_multiple_of(SLOW_EVERY) {
            self.plan();
        }
    }

    /// Runs for `seconds` of simulated time.
    pub fn run_for(&mut self, seconds: f64) {
        let n = (seconds / FAST_DT).round() as u64;
        for _ in 0..n {
            self.step();
        }
    }

    /// Runs until `done` holds or `limit` simulated seconds pass; true when `done` held.
    pub fn run_until(&mut self, limit: f64, mut done: impl FnMut(&System) -> bool) -> bool {
        let end = self.now() + limit;
        while self.now() < end {
            self.step();
            if done(self) {
                return true;
            }
        }
        false
    }

    fn plan(&mut self) {
        let now = self.now();
        self.supervisor.tick(now);
        self.forward_reports(now);
        for out in self.planner.tick(now) {
            match out {
                Output::Submit(req) => {
                    let _ = self.supervisor.submit(req);
                }
                Output::Abort { instance } => self.supervisor.abort(instance),
                Output::AbortAll => self.supervisor.abort_all(),
                Output::Ask(q) => {
                    let text = self.dialog.ask(q);
                    self.events.push((now, Event::Said(text)));
                }
                Output::Telepresence { .. } => self.events.push((now, Event::Telepresence)),
            }
        }
        self.forward_reports(now);
        let st = self.robot.state().clone();
        for (domain, req) in self.supervisor.drain_requests() {
            let ex = match domain {
                Domain::Arm => &mut self.arm,
                Domain::Hand => &mut self.hand,
            };
            // The supervisor routes by the object's domain, so a refusal is a database bug;
            // the task then never signals and its watchdog (if any) ends it.
            let _ = ex.request(&req, &st);
        }
    }

    fn forward_reports(&mut self, now: f64) {
        for r in self.supervisor.drain_reports() {
            self.planner.report(r, now);
            self.events.push((now, Event::Report(r)));
        }
    }

    /// The reports so far, in order.
    pub fn reports(&self) -> impl Iterator<Item = &Report> {
        self.events.iter().filter_map(|(_, e)| match e {
            Event::Report(r) => Some(r),
            _ => None,
        })
    }
}
