//! The admin tool against a running system: ls, graph, show, set, watch, stats, errors, and the
//! terminal UI driven in a pseudo-terminal.

use std::io::{Read, Write};
use std::process::{Output, Stdio};
use std::time::{Duration, Instant};

use crate::util::{Launch, mca, prefix, root};

fn admin(prefix: &str, args: &[&str]) -> Output {
    mca()
        .arg("admin")
        .args(args)
        .args(["--prefix", prefix])
        .output()
        .expect("mca admin runs")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).to_string()
}

/// Starts the demo and waits until all three parts answer.
fn running_demo(name: &str, seconds: &str) -> (Launch, String) {
    let p = prefix(name);
    let run = Launch::start(
        &root().join("config/demo.toml").display().to_string(),
        &p,
        &["--duration", seconds],
    );
    let until = Instant::now() + Duration::from_secs(30);
    while Instant::now() < until {
        let o = admin(&p, &["ls", "--json"]);
        if let Ok(v) = serde_json::from_slice::<serde_json::Value>(&o.stdout)
            && v.as_array()
                .map(|a| a.iter().filter(|x| x["state"] == "running").count())
                == Some(3)
        {
            return (run, p);
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    panic!("demo did not come up:\n{}", run.text());
}

#[test]
fn ls_graph_show_set_and_stats_on_a_running_system() {
    let (run, p) = running_demo("admin", "30");

    let ls = stdout(&admin(&p, &["ls"]));
    for (part, cycle) in [
        ("plant", "main 1ms"),
        ("controller", "main 10ms"),
        ("supervisor", "main 100ms"),
    ] {
        let line = ls
            .lines()
            .find(|l| l.starts_with(part))
            .unwrap_or_else(|| panic!("{part} missing:\n{ls}"));
        assert!(line.contains("running") && line.contains(cycle), "{line}");
    }

    let g: serde_json::Value =
        serde_json::from_str(&stdout(&admin(&p, &["graph", "--format", "json"])))
            .expect("graph json");
    let modules: Vec<&str> = g["modules"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|m| m["name"].as_str())
        .collect();
    assert_eq!(modules, ["slide", "pid", "setpoints"]);
    assert_eq!(g["edges"].as_array().map(Vec::len), Some(4));
    assert!(
        g["parts"].as_array().unwrap().iter().all(|p| p["state"]
            .as_str()
            .is_some_and(|s| s.starts_with("running pid"))),
        "{g}"
    );
    let dot = stdout(&admin(&p, &["graph", "--format", "dot"]));
    assert!(
        dot.contains("subgraph cluster_part_controller") && dot.contains("[running pid"),
        "{dot}"
    );

    // set changes a parameter the module then reports.
    let set = admin(&p, &["set", "pid.kp", "55.5"]);
    assert!(
        set.status.success(),
        "{}",
        String::from_utf8_lossy(&set.stderr)
    );
    let show: serde_json::Value =
        serde_json::from_slice(&admin(&p, &["show", "pid.kp", "--json"]).stdout).expect("json");
    assert_eq!(show["value"], 55.5);
    // Wrong name, type and range are refused with a clear message.
    for (args, msg) in [
        (
            ["set", "pid.kq", "1"],
            "unknown parameter 'kq' (known: kp, ki, kd, limit)",
        ),
        (["set", "pid.kp", "abc"], "parameter 'kp' is a float"),
        (["set", "pid.kp", "1e9"], "is outside [0, 10000]"),
        (
            ["set", "pdi.kp", "1"],
            "no module 'pdi' in the running system (did you mean pid?)",
        ),
    ] {
        let o = admin(&p, &args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(msg), "{args:?}: {err}");
    }
    let o = admin(&p, &["show", "slide.sensor_out.positon"]);
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("did you mean position?"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );

    // show gives element names and values; inputs say whether they are stale.
    let v: serde_json::Value =
        serde_json::from_slice(&admin(&p, &["show", "pid", "--json"]).stdout).expect("json");
    let sin = v["edges"]["sensor_in"].as_array().unwrap();
    assert_eq!(sin[0]["name"], "position");
    assert_eq!(sin[0]["stale"], false);
    assert!(
        v["params"]
            .as_array()
            .unwrap()
            .iter()
            .any(|x| x["name"] == "kd")
    );

    // watch streams changing values.
    let w = stdout(&admin(
        &p,
        &[
            "watch",
            "slide.sensor_out.position",
            "--hz",
            "10",
            "--count",
            "5",
            "--json",
        ],
    ));
    let vals: Vec<f64> = w
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter_map(|x| x["values"]["element"]["value"].as_f64())
        .collect();
    assert_eq!(vals.len(), 5, "{w}");
    assert!(
        vals.windows(2).any(|p| p[0] != p[1]),
        "values never changed: {vals:?}"
    );

    // stats shows the configured cycle times.
    let s: serde_json::Value =
        serde_json::from_slice(&admin(&p, &["stats", "--json"]).stdout).expect("json");
    let cycle_of = |part: &str| {
        s.as_array()
            .unwrap()
            .iter()
            .find(|x| x["part"] == part)
            .map(|x| x["threads"][0]["cycle_us"].as_f64().unwrap_or(0.0))
    };
    assert_eq!(cycle_of("plant"), Some(1000.0));
    assert_eq!(cycle_of("controller"), Some(10000.0));
    assert_eq!(cycle_of("supervisor"), Some(100000.0));

    // Blackboards: the plant's trace, written every 100 ms, read by the supervisor.
    let bb: serde_json::Value =
        serde_json::from_slice(&admin(&p, &["bb", "ls", "--json"]).stdout).expect("json");
    let trace = bb
        .as_array()
        .and_then(|a| a.iter().find(|b| b["name"] == "trace"))
        .cloned()
        .unwrap_or_else(|| panic!("{bb}"));
    assert_eq!(trace["size"], 16000);
    assert_eq!(
        (trace["writers"].as_u64(), trace["readers"].as_u64()),
        (Some(1), Some(1)),
        "{trace}"
    );
    let v1 = trace["version"].as_u64().unwrap_or(0);
    std::thread::sleep(Duration::from_millis(500));
    let again: serde_json::Value =
        serde_json::from_slice(&admin(&p, &["bb", "show", "trace", "--json"]).stdout)
            .expect("json");
    assert!(again[0]["version"].as_u64().unwrap_or(0) > v1, "{again}");
    assert!(
        again[0]["age_ms"].as_f64().is_some_and(|a| a < 1000.0),
        "{again}"
    );
    assert_eq!(g["blackboards"][0]["writer"], "slide.trace");
    let o = admin(&p, &["bb", "show", "trac"]);
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("trace"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );

    drop(run);
}

#[test]
fn top_draws_parts_and_quits_on_q() {
    let (run, p) = running_demo("top", "30");
    // `script` gives the TUI a real pseudo-terminal; vt100 turns its output back into a screen.
    let exe = env!("CARGO_BIN_EXE_mca");
    let cmd = format!("stty rows 30 cols 120; {exe} admin top --prefix {p}");
    let mut child = std::process::Command::new("script")
        .args(["-qfec", &cmd, "/dev/null"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .expect("script runs");
    let mut out = child.stdout.take().expect("stdout");
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut buf = [0u8; 4096];
        while let Ok(n) = out.read(&mut buf) {
            if n == 0 || tx.send(buf[..n].to_vec()).is_err() {
                break;
            }
        }
    });
    let mut parser = vt100::Parser::new(30, 120, 0);
    let until = Instant::now() + Duration::from_secs(20);
    let mut screen = String::new();
    while Instant::now() < until {
        while let Ok(bytes) = rx.try_recv() {
            parser.process(&bytes);
        }
        screen = parser.screen().contents();
        if screen.contains("plant")
            && screen.contains("controller")
            && screen.contains("supervisor")
            && screen.contains("1000 us")
        {
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    assert!(screen.contains("mca admin top"), "{screen}");
    assert!(
        screen.contains("1000 us") && screen.contains("10000 us") && screen.contains("100000 us"),
        "{screen}"
    );
    assert!(screen.contains("slide.sensor_out.position"), "{screen}");
    child
        .stdin
        .as_mut()
        .expect("stdin")
        .write_all(b"q")
        .expect("send q");
    let until = Instant::now() + Duration::from_secs(10);
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break Some(s);
        }
        if Instant::now() > until {
            let _ = child.kill();
            break None;
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    assert!(status.is_some_and(|s| s.success()), "top did not quit on q");
    drop(run);
}
