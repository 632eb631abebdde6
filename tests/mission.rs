//! `mca mission`: both test missions of thesis 4.5.2 complete in the simulation.

use crate::util::mca;

fn mission_json(name: &str) -> serde_json::Value {
    let out = mca()
        .args(["mission", name, "--json"])
        .output()
        .expect("mca runs");
    assert!(
        out.status.success(),
        "mission {name} failed: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    serde_json::from_slice(&out.stdout).expect("JSON on stdout")
}

#[test]
fn bottle_and_cup_missions_complete() {
    for name in ["bottle", "cup"] {
        let v = mission_json(name);
        assert_eq!(v["mission"], name);
        assert_eq!(v["completed"], true);
        assert_eq!(v["tasks_aborted"], 0);
        assert_eq!(v["tasks_started"], v["tasks_finished"]);
        assert!(v["mission_time_s"].as_f64().is_some_and(|t| t > 0.0));
    }
}

#[test]
fn text_output_names_the_outcome() {
    let out = mca().args(["mission", "cup"]).output().expect("mca runs");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("completed: true"), "{text}");
    assert!(text.contains("gesture_cup_top"), "{text}");
}

/// `mca launch config/robot-demo.toml` under `prefix`, ending after `duration` seconds.
fn launch_robot_demo(prefix: &str, duration: &str) -> crate::util::Launch {
    let config = crate::util::root().join("config/robot-demo.toml");
    crate::util::Launch::start(
        &config.display().to_string(),
        prefix,
        &["--duration", duration],
    )
}

/// The launched robot demo (three parts, 1 kHz and 10 Hz) performs the bottle mission from
/// its scripted tactile commands: every task starts, finishes, and the robot ends holding the
/// bottle.
#[test]
fn launched_robot_demo_performs_the_bottle_mission() {
    let _turn = crate::util::robot_system_alone();
    let prefix = format!("t-robot-demo-{}", std::process::id());
    // The mission takes ~21 s once the parts run; their start takes seconds on a loaded
    // machine, so the run ends when the script is through (or after 120 s), not at a fixed time.
    let run = launch_robot_demo(&prefix, "120");
    let _ = run.wait_for(
        "script: all 7 commands ended",
        std::time::Duration::from_secs(115),
    );
    crate::util::kill(run.child.id() as i32, libc::SIGTERM);
    let (code, text) = run.finish(std::time::Duration::from_secs(60));
    assert_eq!(code, Some(0), "launch failed:\n{text}");
    let count = |needle: &str| text.lines().filter(|l| l.contains(needle)).count();
    for part in ["robot", "planning", "dialog"] {
        assert!(
            text.contains(&format!("part {part} stopped")),
            "{part} did not stop cleanly:\n{text}"
        );
    }
    let script: Vec<&str> = text
        .lines()
        .filter(|l| l.contains("script: command ") && l.contains(" on the tac MMI: "))
        .collect();
    assert_eq!(script.len(), 7, "the script sent every command:\n{text}");
    for task in ["startrarm", "move_tcp", "gesture_prismatic5"] {
        assert!(
            count(&format!("task {task} started (instance")) >= 1,
            "{task} never started:\n{text}"
        );
        assert!(
            count(&format!("task {task} done (instance")) >= 1,
            "{task} never finished:\n{text}"
        );
    }
    assert_eq!(count(" started (instance"), 7, "{text}");
    assert_eq!(count(" done (instance"), 7, "{text}");
    assert_eq!(
        count(" aborted (instance") + count(" failed (instance") + count(" timed out (instance"),
        0,
        "{text}"
    );
    assert!(
        text.contains("script: all 7 commands ended, 7 of them done"),
        "{text}"
    );
    assert!(text.contains("robot holds the bottle"), "{text}");
}

#[test]
fn robot_demo_config_checks() {
    let out = mca()
        .arg("check")
        .arg(crate::util::root().join("config/robot-demo.toml"))
        .output()
        .expect("mca check runs");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains("3 parts") && text.contains("6 modules"),
        "{text}"
    );
}

/// `mca say` reaches the dialog manager of the running robot demo; "stop" is answered at once
/// and halts the running task, which the planning part reports.
#[test]
fn say_stop_to_the_running_robot_demo() {
    let _turn = crate::util::robot_system_alone();
    let p = crate::util::prefix("say");
    let run = launch_robot_demo(&p, "30");
    // Wait until the mission is under way, then stop at once: the first move lasts ~1.8 s, and
    // a stop in the 0.5 s gap between two tasks would find nothing to abort.
    let started = run.wait_for(
        "task move_tcp started (instance",
        std::time::Duration::from_secs(40),
    );
    assert!(started.is_some(), "mission did not start:\n{}", run.text());
    let out = mca()
        .args(["say", "stop", "--prefix", &p])
        .output()
        .expect("mca say runs");
    let answer = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{answer}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(answer.contains("Stopping"), "{answer}");
    let halted = run.wait_for("aborted (instance", std::time::Duration::from_secs(10));
    assert!(
        halted.is_some(),
        "stop did not abort the running task:\n{}",
        run.text()
    );
    // The skill objects of the tasks came through the `skills` blackboard.
    let bb = mca()
        .args(["admin", "bb", "show", "skills", "--json", "--prefix", &p])
        .output()
        .expect("mca admin runs");
    let bb: serde_json::Value = serde_json::from_slice(&bb.stdout).expect("bb json");
    assert!(bb[0]["version"].as_u64().is_some_and(|v| v >= 1), "{bb}");
    assert_eq!(
        (bb[0]["writers"].as_u64(), bb[0]["readers"].as_u64()),
        (Some(1), Some(1)),
        "{bb}"
    );
    // An unknown module is refused with the reason.
    let out = mca()
        .args(["say", "hello", "--module", "nobody", "--prefix", &p])
        .output()
        .expect("runs");
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("no module 'nobody'"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
