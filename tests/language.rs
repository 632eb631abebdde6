//! `mca language`: checking DFA files and running words through the project's DFA.

use crate::util::{mca, root};

fn run(args: &[&str]) -> (bool, String) {
    let out = match mca().args(args).current_dir(root()).output() {
        Ok(o) => o,
        Err(e) => panic!("cannot start mca: {e}"),
    };
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.success(), text)
}

#[test]
fn the_project_dfa_checks_clean() {
    let (ok, out) = run(&[
        "language",
        "check",
        "--strict",
        "config/language/tactile.dfa",
    ]);
    assert!(ok, "{out}");
    assert!(out.contains("25 states"), "{out}");
    assert!(!out.contains("warning"), "{out}");
}

#[test]
fn the_thesis_excerpt_checks_with_warnings_at_their_lines() {
    let f = "modules/language/tests/data/thesis-excerpt.dfa";
    let (ok, out) = run(&["language", "check", f]);
    assert!(ok, "{out}");
    assert!(
        out.contains(&format!("{f}:65: warning: symbol 'dir' is not in SIGMA")),
        "{out}"
    );
    let (ok, _) = run(&["language", "check", "--strict", f]);
    assert!(!ok, "--strict fails on warnings");
}

#[test]
fn errors_name_file_and_line_and_fail() {
    let dir = std::env::temp_dir().join(format!("mca-language-cli-{}", std::process::id()));
    assert!(std::fs::create_dir_all(&dir).is_ok());
    let bad = dir.join("bad.dfa");
    let text = "*****\nDFA-File 1.0\n*****\nS:\n3\nSIGMA:\na\nSTART:\n0\nDELTA:\n0,a=1\n0,a=2\n";
    assert!(std::fs::write(&bad, text).is_ok());
    let path = bad.display().to_string();
    let (ok, out) = run(&["language", "check", &path]);
    assert!(!ok);
    assert!(
        out.contains(&format!(
            "{path}:12: state 0 has two transitions for 'a' (first at line 11)"
        )),
        "{out}"
    );
    let (ok, out) = run(&["language", "run", &path, "--word", "a"]);
    assert!(!ok, "run refuses an invalid file: {out}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_word_prints_its_states_and_commands() {
    let (ok, out) = run(&[
        "language",
        "run",
        "config/language/tactile.dfa",
        "--word",
        "@ h dir e & t line(10,10,40,50) e prismatic5(p=2.5,v=1.2) object c",
    ]);
    assert!(ok, "{out}");
    for want in [
        "0 --@--> 1",
        "command direct_tcp (6)",
        "mode direct_tcp",
        "dir ignored in state 2 (direct mode)",
        "command exit (2)",
        "command translate (11) dx=0.0600 dy=0.0800 length=0.1000",
        "command grasp (5) type=prismatic5 force=2.5000 speed=1.2000 object=c",
        "end in state 0",
    ] {
        assert!(out.contains(want), "missing '{want}' in:\n{out}");
    }
}

#[test]
fn a_lone_grasp_symbol_acts_when_its_time_runs_out() {
    let (ok, out) = run(&[
        "language",
        "run",
        "config/language/tactile.dfa",
        "--word",
        "hook q",
    ]);
    assert!(ok, "{out}");
    assert!(
        out.contains("error: no transition for q in state 11; state unchanged"),
        "{out}"
    );
    assert!(out.contains("state 11: no further input in time"), "{out}");
    assert!(out.contains("command grasp (5) type=hook"), "{out}");
}

/// `mca admin set MODULE.file PATH` re-reads the DFA of a running `language.dfa` module: a
/// broken file is refused with its `FILE:LINE:` error and the old DFA stays active, a valid one
/// is taken (the module restarts at the new file's START, which we make observable as 2).
#[test]
fn admin_set_file_reloads_the_dfa_and_refuses_a_broken_one() {
    use crate::util::{Launch, prefix, tempdir};
    use std::time::{Duration, Instant};

    let dir = tempdir("language-reload");
    let config = dir.join("lang.toml");
    let head = "DFA-File 1.0\nS:\n3\nSIGMA:\nhome\nSTART:\n2\nEND:\n1\nDELTA:\n";
    let broken = dir.join("broken.dfa");
    let valid = dir.join("valid.dfa");
    let written = std::fs::write(&broken, format!("{head}2,fly=1\n"))
        .and_then(|()| std::fs::write(&valid, format!("{head}2,home=1\nCOMMAND:\n1=home\n")))
        .and_then(|()| {
            std::fs::write(
                &config,
                "[system]\nname = \"lang\"\n[parts.mmi.threads.main]\ncycle = \"10ms\"\n\
                 [modules.lang]\ntype = \"language.dfa\"\npart = \"mmi\"\n",
            )
        });
    assert!(written.is_ok(), "{written:?}");
    let p = prefix("language-reload");
    let run = Launch::start(&config.display().to_string(), &p, &["--duration", "40"]);
    let admin = |args: &[&str]| match mca()
        .arg("admin")
        .args(args)
        .args(["--prefix", &p])
        .output()
    {
        Ok(o) => o,
        Err(e) => panic!("cannot start mca admin: {e}"),
    };
    let value = |path: &str| -> serde_json::Value {
        let o = admin(&["show", path, "--json"]);
        serde_json::from_slice::<serde_json::Value>(&o.stdout)
            // A parameter shows as {"value"}, an edge element as {"element": {"value"}}.
            .map(|v| {
                if v["element"].is_null() {
                    v["value"].clone()
                } else {
                    v["element"]["value"].clone()
                }
            })
            .unwrap_or(serde_json::Value::Null)
    };
    let until = Instant::now() + Duration::from_secs(30);
    while value("lang.file").is_null() {
        assert!(
            Instant::now() < until,
            "system did not come up:\n{}",
            run.text()
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    assert_eq!(value("lang.file"), "", "built-in DFA first");

    let o = admin(&["set", "lang.file", &broken.display().to_string()]);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(!o.status.success(), "a broken DFA must be refused: {err}");
    assert!(
        err.contains(&format!(
            "{}:11: symbol 'fly' is not in SIGMA",
            broken.display()
        )),
        "{err}"
    );
    assert!(
        err.contains("keeping the DFA from the built-in file"),
        "{err}"
    );
    assert_eq!(value("lang.file"), "", "the parameter keeps its old value");
    assert_eq!(
        value("lang.control_out.state"),
        0.0,
        "the built-in DFA's START is still active"
    );

    let o = admin(&["set", "lang.file", &valid.display().to_string()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(value("lang.file"), valid.display().to_string().as_str());
    let until = Instant::now() + Duration::from_secs(10);
    while value("lang.control_out.state") != 2.0 {
        assert!(
            Instant::now() < until,
            "the new DFA's START 2 never showed: {}",
            String::from_utf8_lossy(&admin(&["show", "lang"]).stdout)
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    drop(run);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `config/language-demo.toml` end to end, through real processes: `mca tactile pad` writes
/// on the simulated pad of the running system, and each input mode of the tactile language
/// reaches the planner or the robot: a handwritten letter (abstract) starts a task, a corner
/// press (button) switches to direct control, a finger path moves the simulated arm (direct)
/// and the EXIT press leaves the mode, `& t` and a stroke (indirect) start a translation, and
/// the fist stops. Frames also go to the `frames` blackboard.
#[test]
fn the_language_demo_shows_every_mode_through_real_processes() {
    use crate::util::{Launch, prefix};
    use std::time::Duration;

    let config = root().join("config/language-demo.toml");
    let p = prefix("language-demo");
    let run = Launch::start(&config.display().to_string(), &p, &["--duration", "90"]);
    let admin = |args: &[&str]| -> (bool, String) {
        match mca().args(args).args(["--prefix", &p]).output() {
            Ok(o) => (
                o.status.success(),
                format!(
                    "{}{}",
                    String::from_utf8_lossy(&o.stdout),
                    String::from_utf8_lossy(&o.stderr)
                ),
            ),
            Err(e) => panic!("cannot start mca: {e}"),
        }
    };
    // A failed `admin show` says why, rather than passing on a NaN that fails as a wrong value.
    let value = |path: &str| -> f64 {
        let out = mca()
            .args(["admin", "show", path, "--json", "--prefix", &p])
            .output()
            .expect("mca admin show");
        let v = serde_json::from_slice::<serde_json::Value>(&out.stdout).ok();
        match v.and_then(|v| v["element"]["value"].as_f64()) {
            Some(x) => x,
            None => panic!(
                "admin show {path}: {}{}",
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            ),
        }
    };
    let pad = |request: &str| {
        let mut args = vec!["tactile", "pad", "--wait", "20"];
        args.extend(request.split_whitespace());
        let (ok, out) = admin(&args);
        assert!(ok, "pad {request}: {out}\n{}", run.text());
    };
    let wait_log = |needle: &str| {
        if run.wait_for(needle, Duration::from_secs(20)).is_none() {
            panic!("no '{needle}' in the log:\n{}", run.text());
        }
    };
    // Up when the sensor answers.
    let until = std::time::Instant::now() + Duration::from_secs(30);
    while !admin(&["tactile", "pad", "status"]).0 {
        assert!(
            std::time::Instant::now() < until,
            "system did not come up:\n{}",
            run.text()
        );
        std::thread::sleep(Duration::from_millis(200));
    }

    // Abstract: a handwritten h is home.
    pad("play h");
    wait_log("task home started");
    assert!(value("planner.sensor_out.tac_seen") >= 1.0);

    // Button: the DIRECT HAND corner.
    pad("draw 0 14.5,0.5");
    assert_eq!(value("dfa.control_out.mode"), 1.0, "{}", run.text());

    // Direct: the middle finger goes 4 cells right and 2 away, slowly; the arm follows, then
    // holds. Pad away = robot forward (+x), pad right = robot right (-y); 0.002 m per mm of
    // finger, so the offset asked for is +24 mm in x and -48 mm in y. The arm lags its target
    // (and more so on a loaded machine), so only direction and an upper bound are checked.
    let (x0, y0) = (value("sim.sensor_out.x"), value("sim.sensor_out.y"));
    pad("draw middle 5,7 9,5 over 3.0");
    wait_log("direct control drives the arm");
    wait_log("direct control ended: the arm holds");
    let (dx, dy) = (
        value("sim.sensor_out.x") - x0,
        value("sim.sensor_out.y") - y0,
    );
    assert!(dx > 0.003 && dx < 0.03, "dx {dx}\n{}", run.text());
    assert!(dy < -0.006 && dy > -0.06, "dy {dy}\n{}", run.text());
    assert!(dy.abs() > dx, "twice as far right as away: dx {dx} dy {dy}");

    // EXIT leaves the direct mode.
    pad("draw 0 0.5,10.5");
    assert_eq!(value("dfa.control_out.mode"), 0.0, "{}", run.text());

    // Indirect: & t, then a vector 6 cells to the right.
    pad("play & t");
    assert_eq!(value("dfa.control_out.mode"), 4.0, "{}", run.text());
    pad("draw 0 4,6 10,6");
    wait_log("task move_tcp started");

    // The fist stops from the indirect mode.
    pad("play stop");
    wait_log("stop from the tac MMI");
    assert_eq!(value("dfa.control_out.mode"), 0.0);
    assert_eq!(
        value("dfa.control_out.error_seq"),
        0.0,
        "no input was rejected:\n{}",
        run.text()
    );
    assert_eq!(
        value("to_planner.sensor_out.passed"),
        3.0,
        "home, move_tcp, stop"
    );

    let (ok, bb) = admin(&["admin", "bb", "ls"]);
    assert!(ok && bb.contains("frames"), "{bb}");
    drop(run);
}
