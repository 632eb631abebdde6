//! Module-level tests: the planner, supervisor, skills and robot modules wired by copying edge
//! vectors, one 1 kHz robot thread and one 10 Hz planning thread, as a launch would run them.

use std::time::Duration;

use mca_core::{Cycle, EdgeKind, ParamSet, ParamValue, Registry};
use mca_robot::modules::harness::Harness;
use mca_robot::ring::RingReader;
use mca_robot::skill::wire::{SIGNAL_FIELDS, SIGNAL_SLOTS, decode_signal};
use mca_robot::skill::{SignalKind, SkillSignal};

use super::wire::MMI_FIELDS;

const PLAN_EVERY_MS: u64 = 100;

fn registry() -> Registry {
    let mut r = Registry::new();
    mca_robot::register(&mut r).expect("robot types");
    super::register(&mut r).expect("planner types");
    r
}

fn build(r: &Registry, ty: &str, params: &[(&str, ParamValue)]) -> Harness {
    let d = r.get(ty).expect("type");
    let mut p = ParamSet::defaults(&d.params);
    for (k, v) in params {
        p.set(k, v.clone()).expect("param");
    }
    Harness::new(r.build(ty, &p).expect("builds"))
}

/// The robot part (sim + skills at 1 kHz) and the planning part (planner + supervisor at
/// 10 Hz), with a dialog module and optionally a script on the planner's tactile channel.
struct Stack {
    sim: Harness,
    skills: Harness,
    sup: Harness,
    planner: Harness,
    dialog: Harness,
    script: Option<Harness>,
    ms: u64,
    signals: RingReader,
    /// Every skill signal with the robot cycle it appeared in.
    seen: Vec<(u64, SkillSignal)>,
}

impl Stack {
    fn new(script: Option<&str>) -> Stack {
        let r = registry();
        Stack {
            sim: build(&r, "robot.sim", &[]),
            skills: build(&r, "robot.skills", &[]),
            sup: build(&r, "planner.supervisor", &[]),
            planner: build(
                &r,
                "planner.task_planner",
                &[("idle_after", ParamValue::F64(1000.0))],
            ),
            dialog: build(&r, "planner.dialog", &[]),
            script: script.map(|s| {
                build(
                    &r,
                    "planner.script",
                    &[("commands", ParamValue::Str(s.into()))],
                )
            }),
            ms: 0,
            signals: RingReader::new(SIGNAL_SLOTS, SIGNAL_FIELDS.len()),
            seen: Vec::new(),
        }
    }

    fn robot_cycle(&mut self) {
        let c = Cycle {
            count: self.ms,
            now: Duration::from_millis(self.ms),
            period: Duration::from_millis(1),
        };
        let sp = self.skills.control_out.clone();
        self.sim.feed_control(0, &sp);
        self.sim.sense(&c).expect("sim");
        let st = self.sim.sensor_out.clone();
        self.skills.feed_sensor(0, &st);
        let req = self.sup.control_out.clone();
        self.skills.feed_control(0, &req);
        self.skills.sense(&c).expect("skills sense");
        self.skills.control(&c).expect("skills control");
        let w = self.signals.width();
        let ms = self.ms;
        let seen = &mut self.seen;
        self.signals.read(&self.skills.sensor_out[..w], |f| {
            seen.extend(decode_signal(f).map(|s| (ms, s)))
        });
    }

    fn planning_cycle(&mut self) {
        let c = Cycle {
            count: self.ms / PLAN_EVERY_MS,
            now: Duration::from_millis(self.ms),
            period: Duration::from_millis(PLAN_EVERY_MS),
        };
        // Sense pass, lower modules first.
        let s = self.skills.sensor_out.clone();
        self.sup.feed_sensor(0, &s);
        self.sup.sense(&c).expect("supervisor sense");
        let s = self.sup.sensor_out.clone();
        self.planner.feed_sensor(0, &s);
        self.planner.sense(&c).expect("planner sense");
        let s = self.planner.sensor_out.clone();
        self.dialog.feed_sensor(0, &s);
        self.dialog.sense(&c).expect("dialog sense");
        if let Some(sc) = &mut self.script {
            sc.feed_sensor(0, &s);
            sc.sense(&c).expect("script sense");
        }
        // Control pass, upper modules first.
        self.dialog.control(&c).expect("dialog control");
        let d = self.dialog.control_out.clone();
        self.planner.feed_control(0, &d);
        if let Some(sc) = &mut self.script {
            sc.control(&c).expect("script control");
            let t = sc.control_out.clone();
            self.planner.feed_control(MMI_FIELDS.len(), &t);
        }
        self.planner.control(&c).expect("planner control");
        let p = self.planner.control_out.clone();
        self.sup.feed_control(0, &p);
        self.sup.control(&c).expect("supervisor control");
    }

    fn step(&mut self) {
        if self.ms.is_multiple_of(PLAN_EVERY_MS) {
            self.planning_cycle();
        }
        self.robot_cycle();
        self.ms += 1;
    }

    fn run(&mut self, seconds: f64) {
        for _ in 0..(seconds * 1000.0) as u64 {
            self.step();
        }
    }

    fn run_until(&mut self, seconds: f64, mut f: impl FnMut(&Stack) -> bool) -> bool {
        for _ in 0..(seconds * 1000.0) as u64 {
            self.step();
            if f(self) {
                return true;
            }
        }
        false
    }

    fn status(&self, name: &str) -> f64 {
        let i = self
            .planner
            .index(EdgeKind::SensorOut, name)
            .expect("planner status element");
        self.planner.sensor_out[i]
    }

    fn robot(&self, name: &str) -> f64 {
        let i = self
            .sim
            .index(EdgeKind::SensorOut, name)
            .expect("robot element");
        self.sim.sensor_out[i]
    }

    fn say(&mut self, text: &str) -> String {
        self.dialog.module.request(text).expect("dialog answers")
    }
}

/// Start pose (0.30, -0.25, -0.15); bottle grasp point (0.72, 0.02, -0.28).
const BOTTLE: &str = "+0.2 startrarm; +0.2 move_tcp 0.30 0 0; +0.2 move_tcp 0 0.27 0; \
    +0.2 move_tcp 0 0 -0.13; +0.2 move_tcp 0.12 0 0; +0.2 gesture_prismatic5 10; +0.2 startrarm";

#[test]
fn the_bottle_mission_runs_through_the_modules() {
    let mut s = Stack::new(Some(BOTTLE));
    let done = s.run_until(60.0, |s| s.status("tac_ended") >= 7.0);
    assert!(
        done,
        "script did not finish; finished {} tasks",
        s.status("finished")
    );
    assert_eq!(s.status("tac_outcome"), 1.0, "last command done");
    assert_eq!(s.status("finished"), 7.0);
    assert_eq!(s.status("started"), 7.0);
    assert_eq!(
        s.status("aborted") + s.status("exceptions") + s.status("timed_out"),
        0.0
    );
    assert_eq!(s.robot("held"), 4.0, "the robot holds the bottle");
    let back = ((s.robot("x") - 0.30).powi(2)
        + (s.robot("y") + 0.25).powi(2)
        + (s.robot("z") + 0.15).powi(2))
    .sqrt();
    assert!(back < 0.01, "tool {back} m from the start pose");
    // Every signal carried the instance of a task the supervisor ran: none was ignored.
    let ign = s
        .sup
        .index(EdgeKind::SensorOut, "ignored_signals")
        .expect("element");
    assert_eq!(s.sup.sensor_out[ign], 0.0);
}

#[test]
fn stop_halts_the_robot_within_two_robot_cycles_of_the_abort() {
    let mut s = Stack::new(None);
    s.run(0.2);
    assert_eq!(s.say("move forward 20 cm"), "Moving 20 cm.");
    assert!(s.run_until(1.0, |s| s.status("state") == 2.0), "task runs");
    s.run(0.3);
    let instance = s.status("instance") as u32;
    let mode = s
        .skills
        .index(EdgeKind::ControlOut, "mode")
        .expect("element");
    assert_eq!(s.skills.control_out[mode], 2.0, "moving");
    assert_eq!(s.say("stop"), "Stopping.");
    // Run the robot until the planning part has passed the abort on.
    while !s.ms.is_multiple_of(PLAN_EVERY_MS) {
        s.step();
    }
    let before = s.sup.control_out.clone();
    s.planning_cycle(); // dialog -> planner -> supervisor: the abort request goes out
    assert_ne!(before, s.sup.control_out, "the supervisor sent the abort");
    let sent_at = s.ms;
    s.robot_cycle();
    s.ms += 1;
    s.robot_cycle();
    s.ms += 1;
    let safe = s
        .seen
        .iter()
        .find(|(_, sig)| sig.instance == instance && sig.kind == SignalKind::SafeReached);
    let at = safe.map(|(ms, _)| ms - sent_at);
    assert!(
        at.is_some_and(|d| d < 2),
        "safe state reached {at:?} robot cycles after the abort"
    );
    assert_eq!(s.skills.control_out[mode], 0.0, "the arm holds");
    let dq: f64 = (0..7).map(|i| s.robot(&format!("dq{i}")).abs()).sum();
    assert_eq!(dq, 0.0, "the robot stands still");
    s.run(0.3);
    assert_eq!(
        s.status("aborted"),
        1.0,
        "the planner got the aborted report"
    );
    assert_eq!(s.status("state"), 0.0, "idle again");
}

#[test]
fn a_command_while_a_task_runs_is_confirmed_through_the_dialog() {
    let mut s = Stack::new(None);
    s.run(0.2);
    assert_eq!(s.say("get the bottle"), "OK, I will get the bottle.");
    assert!(s.run_until(1.0, |s| s.status("state") == 2.0));
    let first = s.status("instance");
    s.say("go home");
    s.run(0.3);
    assert_eq!(s.status("state"), 3.0, "confirming");
    let q = s.say("");
    assert!(
        q.contains("Shall I stop it") && q.ends_with("(yes/no)"),
        "{q}"
    );
    assert_eq!(s.say("yes"), "OK.");
    assert!(s.run_until(20.0, |s| s.status("state") == 2.0
        && s.status("instance") != first));
    assert_eq!(
        s.status("aborted"),
        1.0,
        "the fetch was aborted for the new command"
    );
    assert_eq!(s.say(""), "(nothing new)");
}

#[test]
fn the_supervisor_echoes_the_proactive_seq_and_ignores_late_signals() {
    let r = registry();
    let mut planner = build(
        &r,
        "planner.task_planner",
        &[("idle_after", ParamValue::F64(1000.0))],
    );
    let mut sup = build(&r, "planner.supervisor", &[]);
    let pe = planner
        .index(EdgeKind::ControlIn, "pe_action")
        .expect("element");
    // Action 7 of the proactive tables is "happy" (a nod), suggestion seq 12.
    planner.feed_control(pe, &[7.0, 0.0, 12.0]);
    let mut signals = mca_robot::ring::RingWriter::new(SIGNAL_SLOTS, SIGNAL_FIELDS.len());
    let mut sig_edge = vec![0.0; sup.sensor_in.len()];
    let running = sup
        .index(EdgeKind::SensorOut, "pe_running_instance")
        .expect("element");
    let done = sup
        .index(EdgeKind::SensorOut, "pe_done_instance")
        .expect("element");
    let ignored = sup
        .index(EdgeKind::SensorOut, "ignored_signals")
        .expect("element");
    let mut instance = 0;
    for k in 0..6u64 {
        let c = Cycle {
            count: k,
            now: Duration::from_millis(100 * k),
            period: Duration::from_millis(100),
        };
        if k == 3 {
            // A late done of some earlier instance (thesis 5.9.4), then the real one.
            let w = signals.width();
            signals.push(
                &mut sig_edge[..w],
                &mca_robot::skill::wire::encode_signal(&SkillSignal {
                    instance: 99,
                    kind: SignalKind::Done,
                }),
            );
            signals.push(
                &mut sig_edge[..w],
                &mca_robot::skill::wire::encode_signal(&SkillSignal {
                    instance,
                    kind: SignalKind::Done,
                }),
            );
        }
        sup.feed_sensor(0, &sig_edge);
        sup.sense(&c).expect("sense");
        if k == 2 {
            assert_eq!(
                sup.sensor_out[running], 12.0,
                "running signal carries the suggestion's seq"
            );
            let inst = sup
                .index(EdgeKind::SensorOut, "buf0_instance")
                .expect("element");
            instance = sup.sensor_out[inst] as u32;
            assert!(instance > 0);
        }
        let s = sup.sensor_out.clone();
        planner.feed_sensor(0, &s);
        planner.sense(&c).expect("sense");
        planner.control(&c).expect("control");
        let p = planner.control_out.clone();
        sup.feed_control(0, &p);
        sup.control(&c).expect("control");
    }
    assert_eq!(
        sup.sensor_out[done], 12.0,
        "done signal carries the suggestion's seq"
    );
    assert_eq!(
        sup.sensor_out[ignored], 1.0,
        "the late done of instance 99 was ignored"
    );
    let started = planner
        .index(EdgeKind::SensorOut, "started")
        .expect("element");
    assert_eq!(
        planner.sensor_out[started], 1.0,
        "the finished suggestion was not started again"
    );
}

#[test]
fn pe_tasks_cover_every_proactive_action_in_table_order() {
    let tables = include_str!("../../../../config/proactive-tables.toml");
    let line = tables
        .lines()
        .find(|l| l.starts_with("actions"))
        .expect("actions line");
    let actions: Vec<&str> = line.split('"').skip(1).step_by(2).collect();
    let db = crate::taskdb::TaskDb::builtin().expect("builtin");
    let tasks = super::pe_tasks(super::task_planner::DEFAULT_PE_TASKS, &db).expect("tasks exist");
    assert_eq!(tasks.len(), actions.len());
    for (a, t) in actions.iter().zip(tasks) {
        // The task names are the action names, shortened where Table 5.6 is verbose.
        assert!(
            a.starts_with(db.name(t)),
            "action {a} mapped to task {}",
            db.name(t)
        );
    }
}
