//! The default robot system's scripted demonstration (issue 9), shortened: real parts, the
//! launcher playing the script through the admin interface, and the summary it writes.

use std::time::Duration;

use crate::util::{mca, prefix, root, shm_files, tempdir};

fn summary(dir: &std::path::Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json written");
    serde_json::from_str(&text).expect("summary.json is JSON")
}

/// Plays the shortened script on the default system under `prefix`, for at most `duration`
/// seconds, with its run folder in `out_dir`: the launcher's status, its terminal output and
/// the summary it wrote.
fn play_short_demo(
    prefix: &str,
    out_dir: &std::path::Path,
    duration: &str,
) -> (std::process::ExitStatus, String, serde_json::Value) {
    let script = root().join("tests/data/demo-short.toml");
    let out = mca()
        .args(["launch", "--prefix", prefix, "--script"])
        .arg(&script)
        .arg("--out")
        .arg(out_dir)
        .args(["--duration", duration])
        .output()
        .expect("runs");
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    (out.status, text, summary(out_dir))
}

#[test]
fn the_shortened_demonstration_completes_every_mission_and_honours_stop() {
    let _turn = crate::util::robot_system_alone();
    let p = prefix("demo");
    let out_dir = tempdir("demo-run");
    let (status, text, s) = play_short_demo(&p, &out_dir, "240");
    assert!(status.success(), "{text}\n{s:#}");
    assert_eq!(s["passed"], true, "{s:#}");
    assert_eq!(s["steps_done"], s["steps_total"], "{s:#}");
    let checks = s["checks"].as_array().expect("checks");
    for name in [
        "bottle mission completed",
        "stop honoured within 2 robot cycles",
        "pot mission completed",
        "a proactive action was corrected",
    ] {
        assert!(
            checks
                .iter()
                .any(|c| c["name"] == name && c["passed"] == true),
            "{name}: {s:#}"
        );
    }
    assert!(s["stop"]["stops"].as_f64() >= Some(1.0), "{s:#}");
    assert!(s["stop"]["halt_cycles"].as_f64() <= Some(2.0), "{s:#}");
    assert!(
        s["events"]["proactive_tasks_started"].as_u64() >= Some(1),
        "{s:#}"
    );
    assert!(
        s["events"]["proactive_tasks_corrected"].as_u64() >= Some(1),
        "{s:#}"
    );
    assert!(
        s["counters"]["tasks_aborted"].as_f64() >= Some(1.0),
        "{s:#}"
    );
    // prismatic5 and h at least: the tactile language's commands reached the planner.
    assert!(
        s["counters"]["tactile_commands_recognised"].as_f64() >= Some(2.0),
        "{s:#}"
    );
    // Every part of the system ran and reported its timing.
    let timing = s["timing"].as_array().expect("timing");
    for part in ["tactile", "language", "robot", "planning", "dialog"] {
        assert!(
            timing
                .iter()
                .any(|t| t["part"] == part && t["cycles"].as_u64() > Some(0)),
            "{part}: {s:#}"
        );
    }
    // The summary on the terminal, the run folder's files, the plots from the recorded RUN file.
    assert!(
        text.contains("summary of 'shortened demonstration"),
        "{text}"
    );
    for f in [
        "run.log",
        "summary.txt",
        "proactive-run.csv",
        "proactive-intentions.png",
        "proactive-actions.png",
    ] {
        let meta = std::fs::metadata(out_dir.join(f)).unwrap_or_else(|_| panic!("{f} missing"));
        assert!(meta.len() > 0, "{f} empty");
    }
    let log = std::fs::read_to_string(out_dir.join("run.log")).expect("log");
    assert!(
        log.contains("[planning]") && log.contains("[robot]"),
        "part logs go to run.log"
    );
    std::thread::sleep(Duration::from_millis(200));
    assert!(shm_files(&p).is_empty(), "left behind: {:?}", shm_files(&p));
}

#[test]
fn a_demonstration_cut_short_by_duration_is_reported_and_is_no_failure() {
    let _turn = crate::util::robot_system_shared();
    let p = prefix("democut");
    let out_dir = tempdir("demo-cut");
    let (status, text, s) = play_short_demo(&p, &out_dir, "4");
    // No part failed and no step failed: the run stopped cleanly, as asked.
    assert!(status.success(), "{text}\n{s:#}");
    assert_eq!(s["passed"], false, "not every step ran: {s:#}");
    assert!(s["failed_step"].is_null(), "{s:#}");
    let cut = s["interrupted"].as_str().unwrap_or_default();
    assert!(cut.ends_with("--duration 4 s ran out"), "{s:#}");
    assert!(
        s["steps_done"].as_u64() < s["steps_total"].as_u64(),
        "{s:#}"
    );
    assert!(text.contains("cut short: "), "{text}");
    assert!(!text.contains("FAILED"), "{text}");
    std::thread::sleep(Duration::from_millis(200));
    assert!(shm_files(&p).is_empty(), "left behind: {:?}", shm_files(&p));
}

#[test]
fn a_bad_script_names_file_and_line_and_starts_nothing() {
    let dir = tempdir("demo-bad");
    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        "[demo]\ntitle = \"t\"\n\n[[step]]\nwait = 1\n\n[[step]]\nuntil = { value = \"sim.sensor_out.x\" }\n",
    )
    .expect("write");
    let out = mca()
        .args(["launch", "--script"])
        .arg(&bad)
        .args(["--prefix", &prefix("demo-bad")])
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("bad.toml:7: step 2:") && err.contains("compares nothing"),
        "{err}"
    );
    assert!(!String::from_utf8_lossy(&out.stdout).contains("started part"));
}

#[test]
fn set_overrides_are_checked_against_the_module_parameters() {
    let out = mca()
        .args([
            "launch",
            "--no-script",
            "--duration",
            "1",
            "--set",
            "planner.idle_after=oops",
        ])
        .args(["--prefix", &prefix("demo-set")])
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("--set planner.idle_after=oops"), "{err}");
    let out = mca()
        .args([
            "launch",
            "--no-script",
            "--duration",
            "1",
            "--set",
            "nobody.x=1",
        ])
        .args(["--prefix", &prefix("demo-set")])
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no module 'nobody'"), "{err}");
}

#[test]
fn interactive_mode_talks_to_the_dialog_manager_and_the_pad() {
    let _turn = crate::util::robot_system_alone();
    use std::io::Write;
    use std::process::Stdio;
    let p = prefix("demo-int");
    let out_dir = tempdir("demo-int");
    let mut child = mca()
        .args([
            "launch",
            "--interactive",
            "--prefix",
            &p,
            "--duration",
            "60",
            "--out",
        ])
        .arg(&out_dir)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("starts");
    let mut stdin = child.stdin.take().expect("stdin");
    // Typed before the parts are up: the console reads it once the system answers.
    writeln!(stdin, "go home").expect("write");
    writeln!(stdin, ":scene 0.9 1 1 0 1").expect("write");
    writeln!(stdin, ":status").expect("write");
    writeln!(stdin, ":quit").expect("write");
    drop(stdin);
    let out = child.wait_with_output().expect("ends");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(text.contains("robot: Going home."), "{text}");
    assert!(text.contains("scene: person 0.90 m"), "{text}");
    assert!(text.contains("planner: state"), "{text}");
    std::thread::sleep(Duration::from_millis(200));
    assert!(shm_files(&p).is_empty(), "left behind: {:?}", shm_files(&p));
}

/// Reads one element through `mca admin show PATH --json`.
fn show(prefix: &str, path: &str) -> Option<f64> {
    let out = mca()
        .args(["admin", "show", path, "--json", "--prefix", prefix])
        .output()
        .ok()?;
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).ok()?;
    v["element"]["value"].as_f64()
}

#[test]
fn the_planning_part_moves_to_a_second_host_by_config_alone() {
    let _turn = crate::util::robot_system_alone();
    use crate::util::Launch;
    let (pa, pb) = (prefix("rs2-robot"), prefix("rs2-plan"));
    let cfg = root().join("config/robot-system-two-hosts.toml");
    let cfg = cfg.display().to_string();
    let robot = Launch::start(&cfg, &pa, &["--host", "robot-pc", "--duration", "120"]);
    let plan = Launch::start(&cfg, &pb, &["--host", "planner-pc", "--duration", "120"]);
    for (l, part) in [(&robot, "robot"), (&robot, "dialog"), (&plan, "planning")] {
        assert!(
            l.wait_for(&format!("started part {part}"), Duration::from_secs(30))
                .is_some(),
            "{part}:\n{}",
            l.text()
        );
    }
    assert!(
        robot
            .text()
            .lines()
            .all(|l| !l.contains("started part planning")),
        "planning runs on the other host only"
    );
    // The dialog manager on the robot's computer, the task planner and the supervisor (and its
    // skill objects on the blackboard) on the planning computer, the skills and the arm back on
    // the robot's: a whole fetch crosses the bridge both ways.
    let mut said = false;
    let until = std::time::Instant::now() + Duration::from_secs(60);
    let mut held = None;
    while std::time::Instant::now() < until {
        if !said {
            let out = mca()
                .args(["say", "--prefix", &pa, "bring me the pot"])
                .output()
                .expect("say runs");
            said = String::from_utf8_lossy(&out.stdout).contains("I will get the pot");
        }
        held = show(&pa, "sim.sensor_out.held");
        if held == Some(3.0) {
            break;
        }
        std::thread::sleep(Duration::from_millis(500));
    }
    assert!(said, "the dialog manager did not take the command");
    assert_eq!(
        held,
        Some(3.0),
        "robot:\n{}\nplanning:\n{}",
        robot.text(),
        plan.text()
    );
    // The pot is in the hand when the grasp closes; the fetch ends after the lift and the move
    // to the hand-over pose, and the planner on the other host hears of it through the bridge.
    let until = std::time::Instant::now() + Duration::from_secs(40);
    let mut finished = None;
    while std::time::Instant::now() < until {
        finished = show(&pb, "planner.sensor_out.finished");
        if finished >= Some(1.0) {
            break;
        }
        std::thread::sleep(Duration::from_millis(300));
    }
    assert!(finished >= Some(1.0), "planning:\n{}", plan.text());
    crate::util::kill(robot.child.id() as i32, libc::SIGTERM);
    crate::util::kill(plan.child.id() as i32, libc::SIGTERM);
    let (code_a, out_a) = robot.finish(Duration::from_secs(150));
    let (code_b, out_b) = plan.finish(Duration::from_secs(150));
    assert_eq!(
        (code_a, code_b),
        (Some(0), Some(0)),
        "robot-pc:\n{out_a}\n---\nplanner-pc:\n{out_b}"
    );
    assert!(shm_files(&pa).is_empty() && shm_files(&pb).is_empty());
}
