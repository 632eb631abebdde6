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

/// `config/language-demo.toml` end to end: the simulated sensor's prismatic2 gesture goes
/// through the recogniser and the DFA, `language.to_planner` logs the grasp it passes on, and
/// the task planner in the other part counts a command seen on its `tac_*` channel.
#[test]
fn the_language_demo_brings_a_tactile_grasp_to_the_planner() {
    use crate::util::{Launch, prefix};
    use std::time::{Duration, Instant};

    let config = root().join("config/language-demo.toml");
    let p = prefix("language-demo");
    let run = Launch::start(&config.display().to_string(), &p, &["--duration", "12"]);
    let passed = run.wait_for(
        "language command passed to the planner",
        Duration::from_secs(30),
    );
    let line = match passed {
        Some(l) => l,
        None => panic!("no command reached the planner channel:\n{}", run.text()),
    };
    assert!(line.contains("command=\"grasp\""), "{line}");
    assert!(line.contains("kind=1.0"), "a task, not a stop: {line}");

    let seen = || -> f64 {
        let out = mca()
            .args([
                "admin",
                "show",
                "planner.sensor_out.tac_seen",
                "--json",
                "--prefix",
                &p,
            ])
            .output();
        out.ok()
            .and_then(|o| serde_json::from_slice::<serde_json::Value>(&o.stdout).ok())
            .and_then(|v| v["element"]["value"].as_f64())
            .unwrap_or(0.0)
    };
    let until = Instant::now() + Duration::from_secs(10);
    let mut value = seen();
    while value < 1.0 && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(200));
        value = seen();
    }
    assert!(
        value >= 1.0,
        "planner saw no tac_* command:\n{}",
        run.text()
    );
    let (code, out) = run.finish(Duration::from_secs(30));
    assert_eq!(code, Some(0), "{out}");
}
