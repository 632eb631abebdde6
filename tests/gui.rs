//! `mca gui` against running systems: the served layout and event stream over plain HTTP, the
//! access rules for controls, and the page itself in headless Chromium (tests/browser/gui.mjs):
//! it loads, plots update, a slider sets a parameter that `mca admin show` then reports, and the
//! stop button stops the running task. The browser part is skipped with a note when node,
//! Chromium or playwright-core are missing (`.ci/run` installs them).

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{IpAddr, SocketAddr, TcpStream};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

use crate::util::{Launch, mca, prefix, root, tempdir};

const INTENTIONS: [&str; 6] = [
    "pour_drink",
    "put_down_pot",
    "give_object_to_robot",
    "take_object_from_robot",
    "shake_hands",
    "happy",
];

/// The proactive experiment with the robot, task planner, supervisor and dialog manager, under
/// the default system's instance names (the test must not depend on config/robot-system.toml).
fn proactive_system() -> String {
    let mut s = String::from(
        r#"[system]
name = "gui-proactive"
[parts.robot.threads.main]
cycle = "1ms"
[parts.planning.threads.main]
cycle = "100ms"
[parts.dialog.threads.main]
cycle = "100ms"
[modules.sim]
type = "robot.sim"
part = "robot"
[modules.skills]
type = "robot.skills"
part = "robot"
params = { blackboard = true }
[modules.supervisor]
type = "planner.supervisor"
part = "planning"
params = { blackboard = true }
[modules.planner]
type = "planner.task_planner"
part = "planning"
params = { idle_after = 30.0 }
[modules.human]
type = "proactive.human_sim"
part = "planning"
[modules.intention]
type = "proactive.intention"
part = "planning"
[modules.proactive]
type = "proactive.execution"
part = "planning"
[modules.dialog]
type = "planner.dialog"
part = "dialog"
[blackboards.skills]
writer = "supervisor.skills"
readers = ["skills.skills"]
"#,
    );
    let mut edge = |from: &str, to: &str| {
        s.push_str(&format!("[[edges]]\nfrom = \"{from}\"\nto = \"{to}\"\n"));
    };
    for (a, b) in [
        ("skills.control_out", "sim.control_in"),
        ("sim.sensor_out", "skills.sensor_in"),
        ("supervisor.control_out", "skills.control_in"),
        ("skills.sensor_out", "supervisor.sensor_in"),
        ("planner.control_out", "supervisor.control_in"),
        ("supervisor.sensor_out", "planner.sensor_in"),
        ("planner.sensor_out", "dialog.sensor_in"),
        ("human.sensor_out", "intention.sensor_in"),
    ] {
        edge(a, b);
    }
    for (a, b) in [
        ("cmd_kind", "dlg_kind"),
        ("cmd_task", "dlg_task"),
        ("p1", "dlg_p1"),
        ("p2", "dlg_p2"),
        ("p3", "dlg_p3"),
        ("answer", "dlg_answer"),
        ("cmd_seq", "dlg_seq"),
    ] {
        edge(
            &format!("dialog.control_out.{a}"),
            &format!("planner.control_in.{b}"),
        );
    }
    for i in INTENTIONS {
        edge(
            &format!("intention.sensor_out.p_{i}"),
            &format!("proactive.sensor_in.p_{i}"),
        );
    }
    for (a, b) in [
        ("pe_running_instance", "running_instance"),
        ("pe_done_instance", "done_instance"),
        ("pe_abort_instance", "abort_instance"),
    ] {
        edge(
            &format!("supervisor.sensor_out.{a}"),
            &format!("proactive.sensor_in.{b}"),
        );
    }
    for (a, b) in [
        ("action", "pe_action"),
        ("pe_flag", "pe_flag"),
        ("seq", "pe_seq"),
    ] {
        edge(
            &format!("proactive.control_out.{a}"),
            &format!("planner.control_in.{b}"),
        );
    }
    s
}

/// `mca admin show PATH --json` as a number, when the system answers.
fn admin_value(prefix: &str, path: &str) -> Option<f64> {
    let o = mca()
        .args(["admin", "show", path, "--json", "--prefix", prefix])
        .output()
        .ok()?;
    let v: Value = serde_json::from_slice(&o.stdout).ok()?;
    v["element"]["value"].as_f64().or(v["value"].as_f64())
}

fn wait_until(what: &str, timeout: Duration, mut ok: impl FnMut() -> bool) {
    let until = Instant::now() + timeout;
    while Instant::now() < until {
        if ok() {
            return;
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    panic!("timed out waiting for {what}");
}

/// A running `mca gui`, stopped when dropped.
struct GuiProc {
    child: Child,
    addr: SocketAddr,
    url: String,
}

impl GuiProc {
    fn start(layout: &str, prefix: &str, extra: &[&str]) -> GuiProc {
        let mut child = mca()
            .current_dir(root())
            .args(["gui", layout, "--prefix", prefix, "--port", "0"])
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("mca gui starts");
        let mut out = BufReader::new(child.stdout.take().expect("stdout"));
        let mut line = String::new();
        out.read_line(&mut line).expect("first line");
        // Keep draining so the GUI never blocks on a full pipe.
        std::thread::spawn(move || for _ in out.lines() {});
        let url = line
            .split_whitespace()
            .find(|w| w.starts_with("http://"))
            .unwrap_or_else(|| panic!("no URL in '{line}'"))
            .to_string();
        let hostport = url
            .trim_start_matches("http://")
            .split('/')
            .next()
            .unwrap_or_default();
        let port: u16 = hostport
            .rsplit(':')
            .next()
            .and_then(|p| p.parse().ok())
            .expect("port");
        GuiProc {
            child,
            addr: SocketAddr::from(([127, 0, 0, 1], port)),
            url,
        }
    }
}

impl Drop for GuiProc {
    fn drop(&mut self) {
        crate::util::kill(self.child.id() as i32, libc::SIGTERM);
        let until = Instant::now() + Duration::from_secs(5);
        while Instant::now() < until {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// One HTTP exchange (the server closes after each response): status and body.
fn http(addr: SocketAddr, method: &str, path: &str, headers: &[&str], body: &str) -> (u16, String) {
    let mut s = TcpStream::connect_timeout(&addr, Duration::from_secs(5)).expect("connect");
    s.set_read_timeout(Some(Duration::from_secs(10))).ok();
    let mut req = format!("{method} {path} HTTP/1.1\r\nHost: {addr}\r\n");
    for h in headers {
        req.push_str(h);
        req.push_str("\r\n");
    }
    req.push_str(&format!("Content-Length: {}\r\n\r\n{body}", body.len()));
    s.write_all(req.as_bytes()).expect("send");
    let mut text = String::new();
    let _ = s.read_to_string(&mut text);
    let status = text
        .split(' ')
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    let body = text.split_once("\r\n\r\n").map(|x| x.1).unwrap_or_default();
    (status, body.to_string())
}

/// The first `n` frames of the event stream.
fn frames(addr: SocketAddr, n: usize) -> Vec<Value> {
    let mut s = TcpStream::connect_timeout(&addr, Duration::from_secs(5)).expect("connect");
    s.set_read_timeout(Some(Duration::from_secs(10))).ok();
    s.write_all(format!("GET /api/events HTTP/1.1\r\nHost: {addr}\r\n\r\n").as_bytes())
        .expect("send");
    let mut out = Vec::new();
    let mut is_frame = false;
    for line in BufReader::new(s).lines().map_while(Result::ok) {
        if line == "event: frame" {
            is_frame = true;
        } else if let Some(d) = line.strip_prefix("data: ") {
            if is_frame {
                out.push(serde_json::from_str(d).expect("frame json"));
                if out.len() == n {
                    break;
                }
            }
            is_frame = false;
        }
    }
    out
}

/// Waits until the GUI has bound its layout without errors; returns the layout.
fn bound_layout(gui: &GuiProc) -> Value {
    let mut layout = Value::Null;
    wait_until("the layout to bind", Duration::from_secs(40), || {
        let (status, body) = http(gui.addr, "GET", "/api/layout", &[], "");
        layout = serde_json::from_str(&body).unwrap_or(Value::Null);
        status == 200
            && layout["version"].as_u64() > Some(0)
            && layout["bound"]
                .as_array()
                .is_some_and(|b| b.iter().all(|w| w["error"].is_null()))
    });
    layout
}

/// node, Chromium and playwright-core, or why not. Installs the npm package when npm is there.
fn browser() -> Result<PathBuf, String> {
    let dir = root().join("tests/browser");
    let has = |cmd: &str| {
        Command::new(cmd)
            .arg("--version")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    };
    if !has("node") {
        return Err("node is not installed".into());
    }
    let chromium = std::env::var("CHROMIUM").unwrap_or_else(|_| "/usr/bin/chromium".into());
    if !PathBuf::from(&chromium).exists() {
        return Err(format!(
            "{chromium} is not installed (apt-get install chromium)"
        ));
    }
    if !dir.join("node_modules/playwright-core").exists() {
        let ok = Command::new("npm")
            .args(["ci", "--no-audit", "--no-fund", "--silent"])
            .current_dir(&dir)
            .status()
            .is_ok_and(|s| s.success());
        if !ok {
            return Err("playwright-core is not installed (cd tests/browser && npm ci)".into());
        }
    }
    Ok(dir.join("gui.mjs"))
}

/// Runs the browser script; returns what it saw.
fn drive(script: &PathBuf, url: &str, args: &[&str]) -> Value {
    let o = Command::new("node")
        .arg(script)
        .arg(url)
        .args(args)
        .output()
        .expect("node runs");
    let text = String::from_utf8_lossy(&o.stdout);
    let v: Value = serde_json::from_str(text.trim()).unwrap_or_else(|e| {
        panic!(
            "browser script output is not JSON ({e}): {text}\n{}",
            String::from_utf8_lossy(&o.stderr)
        )
    });
    assert!(
        o.status.success() && v["errors"] == serde_json::json!([]),
        "{}",
        v["errors"]
    );
    v
}

/// Where a screenshot goes: `MCA_GUI_SCREENSHOTS=docs/img` refreshes the docs' images; else a
/// temp dir the test removes (returned second).
fn screenshot(name: &str) -> (String, Option<PathBuf>) {
    match std::env::var("MCA_GUI_SCREENSHOTS") {
        Ok(d) if !d.is_empty() => (root().join(d).join(name).display().to_string(), None),
        _ => {
            let dir = tempdir(&format!("shot-{name}"));
            (dir.join(name).display().to_string(), Some(dir))
        }
    }
}

fn widget<'a>(v: &'a Value, kind: &str, title_part: &str) -> &'a Value {
    v["widgets"]
        .as_array()
        .and_then(|ws| {
            ws.iter().find(|w| {
                w["kind"] == kind && w["title"].as_str().is_some_and(|t| t.contains(title_part))
            })
        })
        .unwrap_or_else(|| panic!("no {kind} widget '{title_part}' in {v}"))
}

#[test]
fn proactive_layout_live_slider_and_stop() {
    let dir = tempdir("gui-proactive");
    let config = dir.join("proactive.toml");
    std::fs::write(&config, proactive_system()).expect("config written");
    let p = prefix("gui-pro");
    let run = Launch::start(&config.display().to_string(), &p, &["--duration", "150"]);
    // A proactive task is running (the planner took a PE suggestion).
    wait_until("a running task", Duration::from_secs(60), || {
        admin_value(&p, "planner.sensor_out.state") == Some(2.0)
    });
    // The shipped layout plus a button that commands a task through the dialog manager.
    let layout_file = dir.join("proactive-gui.toml");
    let shipped = std::fs::read_to_string(root().join("config/gui/proactive.toml"))
        .expect("shipped layout read");
    std::fs::write(
        &layout_file,
        format!(
            "{shipped}\n[[widget]]\nkind = \"button\"\ntitle = \"Fetch the cup\"\nmodule = \"dialog\"\ntext = \"get the cup\"\n"
        ),
    )
    .expect("layout written");
    let gui = GuiProc::start(&layout_file.display().to_string(), &p, &[]);
    let layout = bound_layout(&gui);
    let names: Vec<&str> = layout["signals"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|s| s["name"].as_str())
        .collect();
    for i in INTENTIONS {
        assert!(
            names.contains(&format!("intention.sensor_out.p_{i}").as_str()),
            "{names:?}"
        );
    }
    assert!(names.contains(&"proactive.sensor_out.tendency_serve_water"));

    // The event stream carries one value per signal; the PDFI sums to 1 and changes.
    let f = frames(gui.addr, 30);
    assert_eq!(f[0]["v"].as_array().map(Vec::len), Some(names.len()));
    let pdfi = |f: &Value| -> f64 { (0..6).map(|i| f["v"][i].as_f64().unwrap_or(f64::NAN)).sum() };
    assert!((pdfi(&f[29]) - 1.0).abs() < 1e-3, "{}", f[29]);
    assert!(f[29]["t"].as_f64() > f[0]["t"].as_f64());
    assert!(
        f.iter().any(|x| x["v"] != f[0]["v"]),
        "values never changed"
    );

    // Controls: only what the page sends (X-MCA-GUI), only the layout's widgets.
    let (status, body) = http(gui.addr, "POST", "/api/control", &[], r#"{"widget":12}"#);
    assert_eq!(status, 403, "{body}");
    let (status, body) = http(
        gui.addr,
        "POST",
        "/api/control",
        &["X-MCA-GUI: 1"],
        r#"{"widget":0}"#,
    );
    assert!(
        status == 502 && body.contains("is not a control"),
        "{status} {body}"
    );
    let (status, _) = http(gui.addr, "GET", "/nothing", &[], "");
    assert_eq!(status, 404);

    let script = match browser() {
        Ok(s) => s,
        Err(why) => {
            println!("note: browser part skipped: {why}");
            let _ = std::fs::remove_dir_all(&dir);
            return;
        }
    };
    // The stop must meet a running task whatever the machine's speed: proactive suggestions
    // (0.4-9 s tasks with gaps) are switched off, and the page itself commands a task that
    // runs for seconds, waits until it shows the task running and only then presses Stop.
    let set = mca()
        .args(["admin", "set", "proactive.enabled", "false", "--prefix", &p])
        .output()
        .expect("mca admin set runs");
    assert!(
        set.status.success(),
        "{}",
        String::from_utf8_lossy(&set.stderr)
    );
    // Idle, asking the user or calling the operator: a command then starts at once.
    wait_until(
        "the planner to be free for a command",
        Duration::from_secs(30),
        || {
            admin_value(&p, "planner.sensor_out.state")
                .is_some_and(|s| [0.0, 4.0, 5.0].contains(&s))
        },
    );
    let (shot, shot_dir) = screenshot("gui-proactive.png");
    let v = drive(
        &script,
        &gui.url,
        &[
            "--slider",
            "intention.rate=0.37",
            "--click",
            "Fetch the cup",
            "--await",
            "planner.sensor_out.state=2",
            "--click",
            "Stop",
            "--screenshot",
            &shot,
        ],
    );
    // The page loaded and its plots grew.
    assert!(
        v["second"]["frames"].as_u64() > v["first"]["frames"].as_u64(),
        "{v}"
    );
    let pdfi_plot = |s: &str| widget(&v[s], "plot", "PDFI")["count"].as_u64().unwrap_or(0);
    assert!(pdfi_plot("second") > pdfi_plot("first"), "{v}");
    assert_eq!(widget(&v["second"], "graph", "graph")["drawn"], true, "{v}");
    // The supervisor has written skill objects to the blackboard (a task ran): the page shows
    // the board's version and its 256 bytes.
    assert!(
        v["third"]["values"]["bb:skills.version"].as_f64() >= Some(1.0),
        "{}",
        v["third"]["values"]
    );
    assert_eq!(
        v["third"]["values"]["bb:skills.size"], 256,
        "{}",
        v["third"]["values"]
    );
    // The slider set the parameter; `mca admin show` reports it.
    assert_eq!(v["slider"]["reply"], "intention.rate = 0.37", "{v}");
    assert_eq!(admin_value(&p, "intention.rate"), Some(0.37));
    // The stop button reached the dialog manager, and the planner aborted the running task.
    assert!(
        v["click"]["reply"]
            .as_str()
            .is_some_and(|r| r.starts_with("Stopping.")),
        "{v}"
    );
    let started = run
        .wait_for("task fetch_cup started (instance ", Duration::from_secs(10))
        .unwrap_or_else(|| panic!("the page's command did not start:\n{}", run.text()));
    let instance: String = started
        .split("task fetch_cup started (instance ")
        .nth(1)
        .unwrap_or("")
        .chars()
        .take_while(char::is_ascii_digit)
        .collect();
    assert!(
        run.wait_for("stop from the dlg MMI", Duration::from_secs(10))
            .is_some(),
        "{}",
        run.text()
    );
    let aborted = format!("task fetch_cup aborted (instance {instance})");
    assert!(
        run.wait_for(&aborted, Duration::from_secs(10)).is_some(),
        "no '{aborted}':\n{}",
        run.text()
    );
    assert!(admin_value(&p, "planner.sensor_out.aborted") >= Some(1.0));
    assert!(PathBuf::from(&shot).exists());
    if let Some(d) = shot_dir {
        let _ = std::fs::remove_dir_all(d);
    }
    let _ = std::fs::remove_dir_all(dir);
}

/// A non-loopback address of this machine, if it has one (for the remote-control rules).
fn own_lan_address() -> Option<IpAddr> {
    let s = std::net::UdpSocket::bind("0.0.0.0:0").ok()?;
    // No packet is sent: connecting a UDP socket only picks the route and its source address.
    s.connect("192.0.2.1:9").ok()?;
    let ip = s.local_addr().ok()?.ip();
    (!ip.is_loopback() && !ip.is_unspecified()).then_some(ip)
}

#[test]
fn tactile_layout_heat_map_symbols_and_remote_rules() {
    let p = prefix("gui-tac");
    let _run = Launch::start(
        &root()
            .join("config/language-demo.toml")
            .display()
            .to_string(),
        &p,
        &["--duration", "120"],
    );
    let gui = GuiProc::start("tactile", &p, &[]);
    let layout = bound_layout(&gui);
    let heat = &layout["bound"][0];
    assert_eq!(heat["frame"].as_array().map(Vec::len), Some(192));
    assert_eq!(heat["contacts"].as_array().map(Vec::len), Some(5));
    // The DFA's four corner buttons come with the layout.
    assert_eq!(
        layout["extras"][0]["fields"].as_array().map(Vec::len),
        Some(4),
        "{}",
        layout["extras"]
    );

    // Beyond loopback: controls need the token; without one they are refused.
    if let Some(ip) = own_lan_address() {
        for (token, header, want) in [
            (None, None, 403),
            (Some("s3cret"), None, 403),
            (Some("s3cret"), Some("X-MCA-Token: wrong"), 403),
            (Some("s3cret"), Some("X-MCA-Token: s3cret"), 200),
        ] {
            let mut extra = vec!["--bind", "0.0.0.0"];
            if let Some(t) = token {
                extra.extend(["--token", t]);
            }
            let remote = GuiProc::start("tactile", &p, &extra);
            bound_layout(&remote);
            let addr = SocketAddr::new(ip, remote.addr.port());
            let mut headers = vec!["X-MCA-GUI: 1"];
            headers.extend(header);
            // Widget 9 is the contact threshold slider.
            let (status, body) = http(
                addr,
                "POST",
                "/api/control",
                &headers,
                r#"{"widget":9,"value":45}"#,
            );
            assert_eq!(status, want, "token {token:?} header {header:?}: {body}");
            if want == 403 {
                assert!(body.contains("refused") || body.contains("token"), "{body}");
            }
            // Watching is allowed from anywhere.
            assert_eq!(http(addr, "GET", "/api/layout", &[], "").0, 200);
        }
    } else {
        println!("note: no non-loopback address; remote-control rules checked in unit tests only");
    }

    let script = match browser() {
        Ok(s) => s,
        Err(why) => {
            println!("note: browser part skipped: {why}");
            return;
        }
    };
    let (shot, shot_dir) = screenshot("gui-tactile.png");
    let v = drive(
        &script,
        &gui.url,
        &[
            "--slider",
            "contacts.threshold=60",
            "--click",
            "Play prismatic2",
            "--after",
            "4000",
            "--screenshot",
            &shot,
        ],
    );
    let widgets = |s: &str| v[s]["widgets"].clone();
    // The button made the simulated pad play prismatic2; the recogniser's symbol reached the log.
    assert!(
        v["click"]["reply"].as_str().is_some_and(|r| !r.is_empty()),
        "{}",
        v["click"]
    );
    let log = |s: &str| {
        widget(&v[s], "log", "Recognised")["count"]
            .as_u64()
            .unwrap_or(0)
    };
    assert!(log("third") > log("first"), "{}", widgets("third"));
    assert!(
        widget(&v["third"], "heatmap", "pad")["lit"].as_u64() > Some(0),
        "{}",
        widgets("third")
    );
    assert_eq!(
        v["slider"]["reply"], "contacts.threshold = 60",
        "{}",
        v["slider"]
    );
    assert_eq!(admin_value(&p, "contacts.threshold"), Some(60.0));
    assert!(PathBuf::from(&shot).exists());
    if let Some(d) = shot_dir {
        let _ = std::fs::remove_dir_all(d);
    }
}
