//! Scenario tests for every branch of Figs 3.4 (planner), 3.6 (start or discard) and 3.7
//! (execution FSM). Supervisor tests feed signals by hand; system tests run the whole stack.

use mca_robot::skill::{Domain, ExceptionCode, ExecRequest, SignalKind, SkillSignal};

use crate::planner::{Answer, MmiAction, MmiSource, PeSuggestion, PlannerConfig, State};
use crate::supervisor::{DiscardReason, EntryState, Report, Source, Supervisor, TaskRequest};
use crate::system::System;
use crate::taskdb::{TaskDb, TaskId};

fn db() -> TaskDb {
    TaskDb::builtin().expect("config/tasks.csv parses")
}

fn id(name: &str) -> TaskId {
    db().find(name).expect("task in database")
}

fn req(name: &str, source: Source, n: u32) -> TaskRequest {
    TaskRequest {
        task: id(name),
        source,
        params: [0.0; 3],
        req: n,
    }
}

fn started(sv: &mut Supervisor, r: TaskRequest) -> u32 {
    sv.submit(r).expect("task starts")
}

fn sig(instance: u32, kind: SignalKind) -> SkillSignal {
    SkillSignal { instance, kind }
}

// ---- Fig. 3.6: start or discard ----

#[test]
fn mmi_task_starts_and_aborts_a_running_task_that_shares_a_resource() {
    let mut sv = Supervisor::new(db());
    let a = started(&mut sv, req("move_tcp", Source::Mmi, 1));
    let h = started(&mut sv, req("gesture_prismatic5", Source::Mmi, 2));
    sv.drain_requests();
    // startrarm needs the arm: move_tcp is aborted, the hand task keeps running.
    let b = started(&mut sv, req("startrarm", Source::Mmi, 3));
    let reqs = sv.drain_requests();
    assert_eq!(
        reqs,
        vec![(Domain::Arm, ExecRequest::Abort { instance: a })]
    );
    let entry = |i| {
        sv.buffer()
            .iter()
            .flatten()
            .find(|e| e.instance == i)
            .map(|e| e.state)
    };
    assert_eq!(entry(b), Some(EntryState::Pending), "waits for the arm");
    assert_eq!(entry(h), Some(EntryState::Running));
    sv.on_signal(sig(a, SignalKind::SafeReached));
    let reqs = sv.drain_requests();
    assert!(matches!(reqs[..], [(Domain::Arm, ExecRequest::Start(o))] if o.instance == b));
    let reports = sv.drain_reports();
    assert!(reports.contains(&Report::Aborted {
        instance: a,
        task: id("move_tcp")
    }));
}

#[test]
fn pe_task_is_discarded_while_a_finite_mmi_task_runs() {
    let mut sv = Supervisor::new(db());
    started(&mut sv, req("startrarm", Source::Mmi, 1));
    let r = sv.submit(req("offer_help", Source::Pe { flag: true }, 2));
    assert_eq!(r, Err(DiscardReason::MmiTaskRunning));
}

#[test]
fn pe_task_starts_beside_an_unbounded_mmi_task_and_displaces_it_on_conflict() {
    let mut sv = Supervisor::new(db());
    let g = started(&mut sv, req("guide_arm_ua", Source::Mmi, 1));
    sv.drain_requests();
    assert!(
        sv.submit(req("offer_help", Source::Pe { flag: false }, 2))
            .is_ok()
    );
    assert_eq!(
        sv.drain_requests(),
        vec![(Domain::Arm, ExecRequest::Abort { instance: g })]
    );
}

#[test]
fn new_pe_task_replaces_a_pe_task_only_with_pe_flag_on() {
    let mut sv = Supervisor::new(db());
    let old = started(&mut sv, req("offer_help", Source::Pe { flag: true }, 1));
    assert_eq!(
        sv.submit(req("happy", Source::Pe { flag: false }, 2)),
        Err(DiscardReason::PeTaskRunning)
    );
    sv.drain_requests();
    assert!(
        sv.submit(req("happy", Source::Pe { flag: true }, 3))
            .is_ok()
    );
    let reqs = sv.drain_requests();
    assert!(reqs.contains(&(Domain::Arm, ExecRequest::Abort { instance: old })));
}

#[test]
fn pe_task_starts_when_nothing_runs_and_idle_task_only_when_all_is_quiet() {
    let mut sv = Supervisor::new(db());
    assert!(
        sv.submit(req("happy", Source::Pe { flag: false }, 1))
            .is_ok()
    );
    assert_eq!(
        sv.submit(req("idle_search", Source::Idle, 2)),
        Err(DiscardReason::Busy)
    );
}

#[test]
fn a_full_task_buffer_discards() {
    // Aborted tasks keep their slot until they report their safe state.
    let mut sv = Supervisor::new(db());
    for (n, t) in ["move_tcp", "release", "move_tcp", "release"]
        .iter()
        .enumerate()
    {
        started(&mut sv, req(t, Source::Mmi, n as u32));
    }
    assert!(sv.buffer().iter().all(Option::is_some));
    let r = sv.submit(req("home", Source::Mmi, 9));
    assert_eq!(r, Err(DiscardReason::BufferFull));
}

// ---- Fig. 3.7: execution FSM ----

#[test]
fn done_is_forwarded_and_frees_the_slot() {
    let mut sv = Supervisor::new(db());
    let a = started(&mut sv, req("move_tcp", Source::Mmi, 1));
    sv.on_signal(sig(a, SignalKind::Done));
    assert!(sv.drain_reports().contains(&Report::Done {
        instance: a,
        task: id("move_tcp")
    }));
    assert!(sv.buffer().iter().all(Option::is_none));
}

#[test]
fn exception_goes_through_the_safe_state_before_it_is_reported() {
    let mut sv = Supervisor::new(db());
    let a = started(&mut sv, req("gesture_prismatic2", Source::Mmi, 1));
    sv.drain_reports();
    sv.on_signal(sig(a, SignalKind::Exception(ExceptionCode::GraspMissed)));
    assert!(sv.drain_reports().is_empty());
    sv.on_signal(sig(a, SignalKind::SafeReached));
    assert_eq!(
        sv.drain_reports(),
        vec![Report::Exception {
            instance: a,
            task: id("gesture_prismatic2"),
            code: ExceptionCode::GraspMissed
        }]
    );
}

#[test]
fn watchdog_times_out_a_hanging_task_into_its_safe_state() {
    let mut sv = Supervisor::new(db());
    sv.tick(0.0);
    let a = started(&mut sv, req("startrarm", Source::Mmi, 1));
    sv.drain_requests();
    sv.tick(29.9);
    assert!(sv.drain_requests().is_empty());
    sv.tick(30.1);
    assert_eq!(
        sv.drain_requests(),
        vec![(Domain::Arm, ExecRequest::Timeout { instance: a })]
    );
    sv.on_signal(sig(a, SignalKind::SafeReached));
    assert!(sv.drain_reports().contains(&Report::TimedOut {
        instance: a,
        task: id("startrarm")
    }));
}

#[test]
fn unbounded_tasks_have_no_watchdog() {
    let mut sv = Supervisor::new(db());
    started(&mut sv, req("guide_arm_ua", Source::Mmi, 1));
    sv.drain_requests();
    sv.tick(1e6);
    assert!(sv.drain_requests().is_empty());
}

#[test]
fn abort_is_forwarded_and_reported_once_the_safe_state_is_reached() {
    let mut sv = Supervisor::new(db());
    let a = started(&mut sv, req("guide_arm_ua", Source::Mmi, 1));
    sv.drain_requests();
    sv.drain_reports();
    sv.abort(a);
    assert_eq!(
        sv.drain_requests(),
        vec![(Domain::Arm, ExecRequest::Abort { instance: a })]
    );
    assert!(sv.drain_reports().is_empty());
    sv.on_signal(sig(a, SignalKind::SafeReached));
    assert_eq!(
        sv.drain_reports(),
        vec![Report::Aborted {
            instance: a,
            task: id("guide_arm_ua")
        }]
    );
}

/// Regression for thesis 5.9.4: the previous task's late `done` must not end the current one.
#[test]
fn late_done_from_a_previous_instance_is_ignored() {
    let mut sv = Supervisor::new(db());
    let serve = started(&mut sv, req("offer_help", Source::Pe { flag: true }, 1));
    let place = started(&mut sv, req("place_pot", Source::Pe { flag: true }, 2));
    assert_ne!(serve, place);
    sv.on_signal(sig(serve, SignalKind::SafeReached)); // old one leaves (aborted)
    sv.drain_reports();
    sv.on_signal(sig(serve, SignalKind::Done)); // late done of the old instance
    assert!(sv.drain_reports().is_empty());
    assert_eq!(sv.ignored_signals, 1);
    let live: Vec<_> = sv
        .buffer()
        .iter()
        .flatten()
        .map(|e| (e.instance, e.state))
        .collect();
    assert_eq!(live, vec![(place, EntryState::Running)]);
}

// ---- Fig. 3.4: task selection, on the whole stack ----

fn system() -> System {
    System::new(
        db(),
        mca_robot::SimRobot::kitchen(),
        PlannerConfig::default(),
    )
    .expect("system")
}

fn running(sys: &System) -> Option<TaskId> {
    match sys.planner.state() {
        State::Running(c) => Some(c.task),
        _ => None,
    }
}

#[test]
fn idle_task_starts_after_idle_after_and_ends_in_standby() {
    let mut sys = system();
    sys.run_for(2.5);
    assert_eq!(running(&sys), Some(id("idle_search")));
    // idle_search has a 20 s watchdog; then the planner parks the robot.
    assert!(sys.run_until(30.0, |s| running(s) == Some(id("standby"))));
}

#[test]
fn a_command_during_the_idle_task_starts_without_confirmation() {
    let mut sys = system();
    sys.run_for(3.0);
    sys.say("move up 5 cm");
    sys.run_for(0.05);
    assert_eq!(running(&sys), Some(id("move_tcp")));
}

#[test]
fn new_command_while_busy_is_confirmed_yes_stops_no_ignores() {
    let mut sys = system();
    sys.say("get the bottle");
    sys.run_for(0.5);
    assert_eq!(running(&sys), Some(id("fetch_bottle")));
    sys.say("go home");
    sys.run_for(0.05);
    assert!(matches!(sys.planner.state(), State::Confirming { .. }));
    assert!(
        sys.events.iter().any(
            |(_, e)| matches!(e, crate::system::Event::Said(t) if t.contains("Shall I stop it"))
        )
    );
    sys.say("no");
    sys.run_for(0.05);
    assert_eq!(running(&sys), Some(id("fetch_bottle")));
    sys.say("go home");
    sys.run_for(0.05);
    sys.say("yes");
    assert!(sys.run_until(20.0, |s| running(s) == Some(id("home"))));
    assert!(
        sys.reports()
            .any(|r| matches!(r, Report::Aborted { task, .. } if *task == id("fetch_bottle")))
    );
}

#[test]
fn dialog_wins_over_tactile_in_the_same_cycle() {
    let mut sys = system();
    let tactile = MmiAction::Task {
        task: id("move_tcp"),
        params: [0.0, 0.0, 0.05],
    };
    sys.command(MmiSource::Tactile, tactile);
    sys.say("go home");
    sys.run_for(0.05);
    let started: Vec<TaskId> = sys
        .reports()
        .filter_map(|r| match r {
            Report::Started { task, .. } => Some(*task),
            _ => None,
        })
        .collect();
    assert_eq!(started, vec![id("home")]);
}

#[test]
fn stop_while_a_proactive_task_runs_aborts_it() {
    let mut sys = system();
    sys.planner.proactive(Some(PeSuggestion {
        task: id("offer_help"),
        params: [0.0; 3],
        flag: true,
    }));
    sys.run_for(0.5);
    assert_eq!(running(&sys), Some(id("offer_help")));
    sys.planner.proactive(None);
    sys.say("stop");
    assert!(sys.run_until(10.0, |s| s.reports().any(
        |r| matches!(r, Report::Aborted { task, .. } if *task == id("offer_help"))
    )));
    assert!(
        !sys.reports()
            .any(|r| matches!(r, Report::Done { task, .. } if *task == id("offer_help")))
    );
}

#[test]
fn exception_is_put_to_the_user_then_to_telepresence() {
    let mut sys = system();
    // Closing the hand on nothing: the grasp misses.
    sys.say("grasp with two fingers");
    assert!(sys.run_until(10.0, |s| matches!(
        s.planner.state(),
        State::AskingUser { .. }
    )));
    assert!(sys.events.iter().any(
        |(_, e)| matches!(e, crate::system::Event::Said(t) if t.contains("the grasp missed"))
    ));
    assert!(sys.run_until(25.0, |s| s.planner.state() == State::Telepresence));
    assert!(
        sys.events
            .iter()
            .any(|(_, e)| *e == crate::system::Event::Telepresence)
    );
}

#[test]
fn exception_answered_yes_retries_the_task() {
    let mut sys = system();
    sys.say("grasp with two fingers");
    assert!(sys.run_until(10.0, |s| matches!(
        s.planner.state(),
        State::AskingUser { .. }
    )));
    sys.planner.answer(Answer::Yes);
    sys.run_for(0.05);
    let starts = sys
        .reports()
        .filter(|r| matches!(r, Report::Started { task, .. } if *task == id("gesture_prismatic2")))
        .count();
    assert_eq!(starts, 2);
}

#[test]
fn rollback_puts_the_object_back_before_the_safe_state() {
    let mut sys = system();
    sys.say("get the bottle");
    assert!(sys.run_until(30.0, |s| s.robot.world.held().is_some()));
    sys.run_for(0.3);
    sys.say("stop");
    let aborted = sys.run_until(30.0, |s| {
        s.reports().any(|r| matches!(r, Report::Aborted { .. }))
    });
    assert!(aborted, "{:#?}", sys.events);
    let bottle = sys
        .robot
        .world
        .object(mca_robot::ObjectKind::Bottle)
        .map(|o| o.place);
    assert_eq!(bottle, Some(mca_robot::Place::OnTable));
}

#[test]
fn both_missions_complete() {
    for m in [
        crate::mission::Mission::Bottle,
        crate::mission::Mission::Cup,
    ] {
        let o = crate::mission::run(m, db()).expect("mission tasks exist");
        assert!(o.completed, "{o:#?}");
        assert_eq!(o.tasks_aborted + o.tasks_failed, 0);
        assert_eq!(o.tasks_finished as usize, o.steps.len());
    }
}

/// Tasks done so far.
fn dones(sys: &System) -> usize {
    sys.reports()
        .filter(|r| matches!(r, Report::Done { .. }))
        .count()
}

/// Runs until more than `before` tasks are done or one raised an exception (at most `limit`
/// simulated seconds): whether that happened, and every exception reported so far.
fn run_past(sys: &mut System, limit: f64, before: usize) -> (bool, Vec<String>) {
    let ok = sys.run_until(limit, |s| {
        dones(s) > before || s.reports().any(|r| matches!(r, Report::Exception { .. }))
    });
    let failures = sys
        .reports()
        .filter(|r| matches!(r, Report::Exception { .. }))
        .map(|r| format!("{r:?}"))
        .collect();
    (ok, failures)
}

/// The default robot system's demonstration fetches the pot for the serving scenario, and the
/// dialog manager offers every object: each must be reachable where the kitchen puts it.
#[test]
fn every_object_of_the_kitchen_can_be_fetched() {
    use mca_robot::driver::RobotDriver;
    for object in ["cup", "plate", "pot", "bottle"] {
        let mut sys = system();
        sys.say(&format!("bring me the {object}"));
        let (done, failures) = run_past(&mut sys, 60.0, 0);
        assert!(done && failures.is_empty(), "{object}: {failures:?}");
        let held = sys.robot.state().held.map(|k| k.name());
        assert_eq!(held, Some(object), "{object} not in the hand");
    }
}

/// The demonstration's sequence: a fetch stopped half way, home, then the pot.
#[test]
fn the_pot_can_be_fetched_after_a_stopped_fetch_and_home() {
    use mca_robot::driver::RobotDriver;
    for stop_after in [1.0, 2.3, 3.0, 4.0] {
        let mut sys = system();
        sys.say("bring me the plate");
        sys.run_for(stop_after);
        sys.say("stop");
        sys.run_for(1.0);
        sys.say("go home");
        assert!(sys.run_until(30.0, |s| dones(s) > 0));
        sys.say("bring me the pot");
        run_past(&mut sys, 60.0, 1);
        let held = sys.robot.state().held.map(|k| k.name());
        assert_eq!(
            held,
            Some("pot"),
            "stopped after {stop_after} s: {:?}",
            sys.reports().collect::<Vec<_>>()
        );
    }
}

/// The demonstration's cup mission by voice, as the dialog manager words it.
#[test]
fn the_cup_mission_by_voice() {
    use mca_robot::driver::RobotDriver;
    let mut sys = system();
    // The demonstration's bottle mission before it: to the bottle, grasp, home, put it down.
    for (task, p) in [
        ("move_tcp", [0.30, 0.27, -0.13]),
        ("move_tcp", [0.12, 0.0, 0.0]),
        ("gesture_prismatic5", [10.0, 0.0, 0.0]),
        ("home", [0.0; 3]),
    ] {
        let before = dones(&sys);
        sys.command(
            MmiSource::Tactile,
            MmiAction::Task {
                task: id(task),
                params: p,
            },
        );
        assert!(sys.run_until(30.0, |s| dones(s) > before), "{task}");
        sys.run_for(0.3);
    }
    for words in [
        "move down 13 cm",
        "release",
        "go home",
        "turn the hand 90 degrees",
        "move right 20 cm",
        "move forward 30 cm",
        "move down 16 cm",
        "grasp it from the top",
        "move up 10 cm",
    ] {
        let before = dones(&sys);
        sys.say(words);
        let (ok, failures) = run_past(&mut sys, 30.0, before);
        assert!(ok && failures.is_empty(), "{words}: {failures:?}");
        sys.run_for(0.3);
    }
    assert_eq!(sys.robot.state().held.map(|k| k.name()), Some("cup"));
}

/// The serving scenario's robot side: with the pot fetched, pour, then put the pot on the plate.
#[test]
fn the_pot_is_poured_and_placed_on_the_plate() {
    use mca_robot::driver::RobotDriver;
    let mut sys = system();
    for (done, (task, words)) in [
        (None, "bring me the pot"),
        (Some("serve_water"), ""),
        (Some("place_pot"), ""),
    ]
    .into_iter()
    .enumerate()
    {
        match task {
            None => {
                sys.say(words);
            }
            Some(t) => sys.command(
                MmiSource::Tactile,
                MmiAction::Task {
                    task: id(t),
                    params: [0.0; 3],
                },
            ),
        }
        let (ok, failures) = run_past(&mut sys, 40.0, done);
        assert!(ok && failures.is_empty(), "{task:?} {words}: {failures:?}");
        sys.run_for(0.3);
    }
    assert_eq!(sys.robot.state().held, None, "the pot is on the plate");
}
