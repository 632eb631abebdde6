//! The TCP bridge: two hosts simulated on one machine (own loopback ports, own iceoryx2 prefixes,
//! so they share nothing but TCP): values cross, a killed bridge is restarted and values resume,
//! a peer with a wrong certificate is refused, garbage on the port leaves the bridge running.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::Path;
use std::process::{Child, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::util::{Launch, bench_json, kill, mca, prefix, root, shm_files, tempdir};

/// A loopback port free right now.
fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

/// System `name` on hosts `a` and `b` (fresh loopback ports), followed by `rest`.
fn hosts_a_b(name: &str, rest: &str) -> String {
    let (pa, pb) = (free_port(), free_port());
    format!(
        "[system]\nname = \"{name}\"\n[hosts.a]\naddress = \"127.0.0.1:{pa}\"\n\
         [hosts.b]\naddress = \"127.0.0.1:{pb}\"\n{rest}"
    )
}

/// demo-two-hosts.toml with fresh ports, plus `extra` lines per host (TLS files).
fn two_hosts(dir: &Path, name: &str, robot_extra: &str, ops_extra: &str) -> (String, u16) {
    let text = std::fs::read_to_string(root().join("config/demo-two-hosts.toml"))
        .expect("two-host config");
    let (r, o) = (free_port(), free_port());
    let text = text
        .replace(
            "address = \"127.0.0.1:7701\"",
            &format!("address = \"127.0.0.1:{r}\"\n{robot_extra}"),
        )
        .replace(
            "address = \"127.0.0.1:7702\"",
            &format!("address = \"127.0.0.1:{o}\"\n{ops_extra}"),
        );
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write config");
    (p.display().to_string(), o)
}

fn tls_lines(dir: &Path, host: &str) -> String {
    format!(
        "ca = \"{d}/ca.pem\"\ncert = \"{d}/{host}.pem\"\nkey = \"{d}/{host}.key\"",
        d = dir.display()
    )
}

/// One `mca` process (a bridge or a part) whose output lines are collected.
struct Proc {
    child: Child,
    lines: Arc<Mutex<Vec<String>>>,
    prefix: Option<String>,
}

impl Proc {
    fn bridge(config: &str, host: &str, prefix: &str) -> Proc {
        Proc::start(&["bridge", config, "--host", host, "--prefix", prefix])
    }

    fn part(config: &str, part: &str, prefix: &str) -> Proc {
        Proc::start(&["part", config, part, "--prefix", prefix])
    }

    fn start(args: &[&str]) -> Proc {
        let mut child = mca()
            .args(args)
            .env("MCA_LOG", "info")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("mca starts");
        let lines = Arc::new(Mutex::new(Vec::new()));
        for s in [
            child
                .stdout
                .take()
                .map(|s| Box::new(s) as Box<dyn Read + Send>),
            child.stderr.take().map(|s| Box::new(s) as _),
        ]
        .into_iter()
        .flatten()
        {
            let lines = lines.clone();
            std::thread::spawn(move || {
                for l in BufReader::new(s).lines().map_while(Result::ok) {
                    lines.lock().unwrap().push(l);
                }
            });
        }
        let prefix = args
            .iter()
            .position(|a| *a == "--prefix")
            .and_then(|i| args.get(i + 1))
            .map(|p| p.to_string());
        Proc {
            child,
            lines,
            prefix,
        }
    }

    fn text(&self) -> String {
        self.lines.lock().unwrap().join("\n")
    }

    fn wait_for(&self, needle: &str, timeout: Duration) -> bool {
        let until = Instant::now() + timeout;
        while Instant::now() < until {
            if self
                .lines
                .lock()
                .unwrap()
                .iter()
                .any(|l| l.contains(needle))
            {
                return true;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        false
    }

    /// Waits (bounded) for `needle` in the output past its first `from` bytes.
    fn wait_after(&self, from: usize, needle: &str, timeout: Duration) -> bool {
        let until = Instant::now() + timeout;
        while Instant::now() < until {
            if self.text().get(from..).is_some_and(|t| t.contains(needle)) {
                return true;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        false
    }

    fn running(&mut self) -> bool {
        matches!(self.child.try_wait(), Ok(None))
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        kill(self.child.id() as i32, libc::SIGTERM);
        let until = Instant::now() + Duration::from_secs(5);
        while Instant::now() < until && self.running() {
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
        // Only removes anything once the last process of this prefix is gone, so the other
        // processes of a test keep theirs.
        if let Some(p) = &self.prefix
            && let Ok(t) = mca_runtime::Transport::new(p)
        {
            t.remove_idle_leftovers();
        }
    }
}

/// Supervisor reports "t=  Ns setpoint=... position=... error=E m" after `from` lines of output.
fn position_errors(out: &str) -> Vec<f64> {
    out.lines()
        .filter(|l| l.starts_with("[supervisor]") && l.contains("position="))
        .filter_map(|l| {
            // The number up to its unit; the trace report may follow.
            l.split("error=")
                .nth(1)?
                .split_whitespace()
                .next()?
                .parse()
                .ok()
        })
        .collect()
}

#[test]
fn values_cross_between_two_hosts_with_their_own_prefixes() {
    let tmp = tempdir("bridge-cross");
    let (cfg, _) = two_hosts(&tmp, "two.toml", "", "");
    // The default stale_after of a 1 kHz producer is 10 ms, which a loaded 2-core machine
    // exceeds now and then on any path; 200 ms still catches a link that stalls or drops.
    let text = std::fs::read_to_string(&cfg).expect("config").replace(
        "to = \"setpoints.sensor_in.position\"",
        "to = \"setpoints.sensor_in.position\"\nstale_after = \"200ms\"",
    );
    std::fs::write(&cfg, text).expect("write");
    let (pr, po) = (prefix("br-robot"), prefix("br-ops"));
    // Long enough for several reports even when a loaded machine takes seconds to start parts.
    let robot = Launch::start(&cfg, &pr, &["--host", "robot", "--duration", "12"]);
    let ops = Launch::start(&cfg, &po, &["--host", "ops", "--duration", "11"]);
    let (code, out) = ops.finish(Duration::from_secs(60));
    let (rcode, rout) = robot.finish(Duration::from_secs(60));
    assert_eq!(code, Some(0), "{out}");
    assert_eq!(rcode, Some(0), "{rout}");
    assert!(
        out.contains("started part bridge"),
        "ops launcher did not start a bridge:\n{out}"
    );
    // The supervisor on `ops` saw the plant on `robot` follow its setpoints: position crossed
    // robot -> ops and the setpoint ops -> robot.
    let errors = position_errors(&out);
    assert!(errors.len() >= 3, "{out}");
    let best = errors.iter().map(|e| e.abs()).fold(f64::INFINITY, f64::min);
    assert!(
        best < 0.1,
        "the plant never followed the remote setpoint:\n{out}\n---\n{rout}"
    );
    // From the first position that crossed until the launcher stops, none may be stale (the
    // two hosts start unsynchronised, so the first seconds may have none yet).
    let before_stop = out.split("[launch] stopping").next().unwrap_or("");
    let running = before_stop.split_once("m position=").map_or("", |(_, r)| r);
    assert!(
        !running.contains("stale"),
        "stale input while both hosts ran:\n{out}"
    );
    assert!(
        shm_files(&pr).is_empty() && shm_files(&po).is_empty(),
        "shared memory left behind"
    );
    let _ = std::fs::remove_dir_all(&tmp);
}

/// The `(version, age ms)` of every "trace vN M ms old" the supervisor logged.
fn trace_versions(out: &str) -> Vec<(u64, f64)> {
    out.lines()
        .filter_map(|l| {
            let rest = l.split("(trace v").nth(1)?;
            let mut it = rest.split_whitespace();
            let v = it.next()?.parse().ok()?;
            let age = it.next()?.parse().ok()?;
            Some((v, age))
        })
        .collect()
}

fn admin_ls(prefix: &str) -> Vec<serde_json::Value> {
    let out = mca()
        .args(["admin", "ls", "--json", "--prefix", prefix])
        .output()
        .expect("mca admin ls");
    serde_json::from_slice::<Vec<serde_json::Value>>(&out.stdout).unwrap_or_default()
}

/// Polls `mca admin ls` on one host until `want` (part, host, remote) are all listed.
fn wait_listed(
    prefix: &str,
    want: &[(&str, &str, bool)],
) -> Result<Vec<serde_json::Value>, String> {
    let until = Instant::now() + Duration::from_secs(30);
    let mut last = Vec::new();
    while Instant::now() < until {
        last = admin_ls(prefix);
        let has = |(name, host, remote): &(&str, &str, bool)| {
            last.iter().any(|p| {
                p["name"] == *name
                    && p["host"] == *host
                    && p["remote"] == *remote
                    && p["state"] == "running"
            })
        };
        if want.iter().all(has) {
            return Ok(last);
        }
        std::thread::sleep(Duration::from_millis(300));
    }
    Err(format!("{last:#?}"))
}

#[test]
fn blackboard_crosses_hosts_and_admin_lists_both_hosts() {
    let tmp = tempdir("bridge-bb");
    let (cfg, _) = two_hosts(&tmp, "two.toml", "", "");
    let (pr, po) = (prefix("brbb-robot"), prefix("brbb-ops"));
    let robot = Launch::start(&cfg, &pr, &["--host", "robot", "--duration", "24"]);
    let ops = Launch::start(&cfg, &po, &["--host", "ops", "--duration", "23"]);
    // Each host's admin tool lists its own parts and, through its bridge, the other host's.
    let on_ops = wait_listed(
        &po,
        &[
            ("supervisor", "ops", false),
            ("plant", "robot", true),
            ("controller", "robot", true),
        ],
    );
    let on_robot = wait_listed(
        &pr,
        &[
            ("plant", "robot", false),
            ("controller", "robot", false),
            ("supervisor", "ops", true),
        ],
    );
    let text = mca()
        .args(["admin", "ls", "--prefix", &po])
        .output()
        .expect("mca admin ls");
    let text = String::from_utf8_lossy(&text.stdout).to_string();
    // With edges both ways each bridge sends calls and answers over the link it dialled.
    let calls = check_admin_calls_both_ways(&pr, &po);
    let frozen = check_a_frozen_remote_part_holds_up_nothing(&pr, &po);
    let frozen_here = check_a_frozen_part_holds_up_only_calls_to_itself(&pr, &po);
    let (code, out) = ops.finish(Duration::from_secs(60));
    let (rcode, rout) = robot.finish(Duration::from_secs(60));
    assert!(on_ops.is_ok(), "ops lists: {on_ops:?}\n{out}\n---\n{rout}");
    assert!(
        on_robot.is_ok(),
        "robot lists: {on_robot:?}\n{out}\n---\n{rout}"
    );
    assert!(
        text.lines()
            .any(|l| l.starts_with("plant") && l.contains("robot")),
        "{text}"
    );
    assert!(calls.is_ok(), "admin calls: {calls:?}\n{out}\n---\n{rout}");
    assert!(
        frozen.is_ok(),
        "frozen part: {frozen:?}\n{out}\n---\n{rout}"
    );
    assert!(
        frozen_here.is_ok(),
        "frozen part on robot: {frozen_here:?}\n{out}\n---\n{rout}"
    );
    assert_eq!(code, Some(0), "{out}");
    assert_eq!(rcode, Some(0), "{rout}");
    // The supervisor on ops read the plant's trace blackboard written on robot: versions keep
    // coming, and they are fresh. The plant writes a version every 100 ms and the supervisor
    // reads every 100 ms at whatever phase the two processes started in, so a fresh version is
    // anywhere from 0 to 100 ms old plus the crossing; one left behind by a stalled link is two
    // writes (200 ms) or more old.
    let versions = trace_versions(&out);
    assert!(
        versions.len() >= 5,
        "too few trace reports:\n{out}\n---\n{rout}"
    );
    // Never backwards, and onwards over the run. The same version twice in a row is the
    // supervisor catching up its cycles after the frozen-part check stopped it (two reads
    // within one write period), not a stall: a stalled link shows in the ages below.
    assert!(
        versions.windows(2).all(|w| w[1].0 >= w[0].0)
            && versions.last().map(|v| v.0) > versions.first().map(|v| v.0),
        "trace versions did not advance: {versions:?}"
    );
    let fresh = versions.iter().filter(|(_, age)| *age < 200.0).count();
    assert!(
        fresh * 2 > versions.len(),
        "trace versions mostly old: {versions:?}"
    );
    let _ = std::fs::remove_dir_all(&tmp);
}

/// Runs `mca admin ARGS --json --prefix P` every 200 ms until `settled` takes its output
/// (10 s at most); then the last error output.
fn admin_until<T>(
    prefix: &str,
    args: &[&str],
    settled: impl Fn(&std::process::Output, &str) -> Option<Result<T, String>>,
) -> Result<T, String> {
    let t0 = Instant::now();
    loop {
        let out = mca()
            .args(["admin"])
            .args(args)
            .args(["--json", "--prefix", prefix])
            .output()
            .map_err(|e| e.to_string())?;
        let err = String::from_utf8_lossy(&out.stderr).to_string();
        if let Some(r) = settled(&out, &err) {
            return r;
        }
        if t0.elapsed() > Duration::from_secs(10) {
            return Err(err);
        }
        std::thread::sleep(Duration::from_millis(200));
    }
}

/// `mca admin ARGS --json --prefix P` until it succeeds (10 s at most): the JSON it printed, or
/// its last error output.
fn admin_json(prefix: &str, args: &[&str]) -> Result<serde_json::Value, String> {
    admin_until(prefix, args, |out, err| {
        out.status
            .success()
            .then(|| serde_json::from_slice(&out.stdout).map_err(|e| format!("{e}: {err}")))
    })
}

/// A parameter's value as `mca admin show MODULE.PARAM --json` gives it on one host.
fn param_value(prefix: &str, path: &str) -> Option<f64> {
    admin_json(prefix, &["show", path]).ok()?["value"].as_f64()
}

/// Admin calls from each host reach the other's parts through the bridges: `set` changes the
/// remote module's parameter (as its own host then shows), `show` gives the remote values and
/// `stats` the remote threads' timing. With one direction of edges only, calls go both ways
/// over the one connection: one host's bridge writes them on the link it dialled, the other's on
/// the link it accepted.
fn check_admin_calls_both_ways(pr: &str, po: &str) -> Result<(), String> {
    // ops -> robot: the controller's gain.
    let set = admin_json(po, &["set", "pid.kp", "55"])?;
    if set["value"].as_f64() != Some(55.0) {
        return Err(format!("set from ops answered {set}"));
    }
    let kp = param_value(pr, "pid.kp");
    if kp != Some(55.0) {
        return Err(format!(
            "robot shows pid.kp = {kp:?} after ops set it to 55"
        ));
    }
    let slide = admin_json(po, &["show", "slide"])?;
    let position = slide["edges"]["sensor_out"]
        .as_array()
        .and_then(|e| e.iter().find(|x| x["name"] == "position"))
        .and_then(|x| x["value"].as_f64());
    if position.is_none() {
        return Err(format!("ops shows no slide position: {slide}"));
    }
    // robot -> ops: the supervisor's second setpoint.
    admin_json(pr, &["set", "setpoints.high", "0.25"])?;
    let high = param_value(po, "setpoints.high");
    if high != Some(0.25) {
        return Err(format!(
            "ops shows setpoints.high = {high:?} after robot set it to 0.25"
        ));
    }
    let stats = admin_json(pr, &["stats"])?;
    let list = stats.as_array().cloned().unwrap_or_default();
    let supervisor = list.iter().find(|p| p["part"] == "supervisor");
    let cycles = supervisor
        .and_then(|p| p["threads"][0]["cycles"].as_u64())
        .unwrap_or(0);
    if supervisor.is_none_or(|p| p["remote"] != true || p["host"] != "ops") || cycles == 0 {
        return Err(format!("robot's stats of the supervisor: {supervisor:?}"));
    }
    // A module no host runs is still told apart from one whose host is elsewhere.
    admin_refusal(po, &["show", "nosuch"], "no module 'nosuch'")
}

/// Runs `mca admin ARGS` until it fails with `want` in its error, as it should; a call that
/// times out on a loaded machine is asked again (admin_json would also retry the expected
/// failure until its time is up, and report whatever the last try gave).
fn admin_refusal(prefix: &str, args: &[&str], want: &str) -> Result<(), String> {
    admin_until(prefix, args, |out, err| {
        if out.status.success() {
            Some(Err(format!(
                "{args:?} succeeded: {}",
                String::from_utf8_lossy(&out.stdout)
            )))
        } else {
            err.contains(want).then_some(Ok(()))
        }
    })
    .map_err(|err| format!("{args:?} on {prefix}: {err}"))
}

/// Two calls from robot to a part on ops that is stopped (SIGSTOP): ops's bridge gives up on
/// the first after its part timeout, robot's on the second after its call timeout (ops serves
/// its peers' calls to one part one after the other), and meanwhile robot's bridge answers `ls`
/// at once.
fn check_a_frozen_remote_part_holds_up_nothing(pr: &str, po: &str) -> Result<(), String> {
    let pid = admin_ls(po)
        .iter()
        .find(|p| p["name"] == "supervisor")
        .and_then(|p| p["pid"].as_i64())
        .ok_or("no supervisor pid on ops")?;
    let show = || {
        mca()
            .args(["admin", "show", "setpoints", "--json", "--prefix", pr])
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .map_err(|e| e.to_string())
    };
    kill(pid as i32, libc::SIGSTOP);
    let shows = [show(), show()];
    std::thread::sleep(Duration::from_millis(500));
    let listed = admin_ls(pr);
    let outs: Vec<_> = shows
        .into_iter()
        .map(|c| c.and_then(|c| c.wait_with_output().map_err(|e| e.to_string())))
        .collect();
    kill(pid as i32, libc::SIGCONT);
    let bridge = listed.iter().find(|p| p["name"] == "bridge");
    if bridge.is_none_or(|b| b["state"] != "running") {
        return Err(format!(
            "robot's bridge while two calls wait for ops: {bridge:?}"
        ));
    }
    if !listed
        .iter()
        .any(|p| p["name"] == "supervisor" && p["host"] == "ops")
    {
        return Err(format!("robot lists no supervisor of ops: {listed:?}"));
    }
    let mut errors = Vec::new();
    for out in outs {
        let out = out?;
        if out.status.success() {
            return Err("show answered by a stopped part".into());
        }
        errors.push(String::from_utf8_lossy(&out.stderr).to_string());
    }
    let said = |needle: &str| errors.iter().any(|e| e.contains(needle));
    if !(said("part 'supervisor' on host 'ops'")
        && said("no answer from part 'supervisor' on host 'ops' within"))
    {
        return Err(format!("the two refusals: {errors:?}"));
    }
    Ok(())
}

/// A call from ops to a stopped part on robot (the controller) does not hold up a call from ops
/// to another part on robot (the plant): robot's bridge asks each part from its own worker, so
/// the plant's answer comes back while the controller's call still waits out robot's part
/// timeout (1.5 s).
fn check_a_frozen_part_holds_up_only_calls_to_itself(pr: &str, po: &str) -> Result<(), String> {
    let pid = admin_ls(pr)
        .iter()
        .find(|p| p["name"] == "controller")
        .and_then(|p| p["pid"].as_i64())
        .ok_or("no controller pid on robot")?;
    // Both modules' parts are known on ops before the controller stops.
    admin_json(po, &["show", "pid"])?;
    admin_json(po, &["show", "slide"])?;
    kill(pid as i32, libc::SIGSTOP);
    let stuck = mca()
        .args(["admin", "show", "pid", "--json", "--prefix", po])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .map_err(|e| e.to_string());
    std::thread::sleep(Duration::from_millis(150));
    let slide = mca()
        .args(["admin", "show", "slide", "--json", "--prefix", po])
        .output()
        .map_err(|e| e.to_string());
    let mut stuck = match stuck {
        Ok(c) => c,
        Err(e) => {
            kill(pid as i32, libc::SIGCONT);
            return Err(e);
        }
    };
    let still_waiting = matches!(stuck.try_wait(), Ok(None));
    let stuck = stuck.wait_with_output().map_err(|e| e.to_string());
    kill(pid as i32, libc::SIGCONT);
    let slide = slide?;
    if !slide.status.success() {
        return Err(format!(
            "show slide while the controller is stopped: {}",
            String::from_utf8_lossy(&slide.stderr)
        ));
    }
    if !still_waiting {
        return Err("the plant answered only after the stopped controller's call ended".into());
    }
    let stuck = stuck?;
    let said = String::from_utf8_lossy(&stuck.stderr).to_string();
    if stuck.status.success() || !said.contains("part 'controller' on host 'robot'") {
        return Err(format!("the stopped controller's refusal: {said}"));
    }
    Ok(())
}

#[test]
fn a_host_that_only_sends_lists_and_reaches_the_parts_of_the_host_it_sends_to() {
    let tmp = tempdir("bridge-oneway");
    // robot's bridge naps between rounds at once (`hot = "0s"`): slower, but all still works.
    let (cfg, _) = two_hosts(&tmp, "two.toml", "hot = \"0s\"", "");
    // Without the setpoint edge everything crosses robot -> ops: robot's bridge dials and does
    // not listen, ops's listens and does not dial, so ops's listing can only come back over the
    // link robot dialled.
    let text = std::fs::read_to_string(&cfg).expect("config");
    let setpoint =
        "[[edges]]\nfrom = \"setpoints.control_out.setpoint\"\nto = \"axis.control_in.setpoint\"\n";
    assert!(
        text.contains(setpoint),
        "the setpoint edge moved in the demo config"
    );
    std::fs::write(&cfg, text.replace(setpoint, "")).expect("write config");
    let (pr, po) = (prefix("brow-robot"), prefix("brow-ops"));
    // Stopped by signal once checked: on a loaded machine the checks alone can take longer
    // than a short --duration, and a look after the stop finds no parts.
    let robot = Launch::start(&cfg, &pr, &["--host", "robot", "--duration", "120"]);
    let ops = Launch::start(&cfg, &po, &["--host", "ops", "--duration", "120"]);
    let on_robot = wait_listed(
        &pr,
        &[("plant", "robot", false), ("supervisor", "ops", true)],
    );
    let on_ops = wait_listed(
        &po,
        &[("supervisor", "ops", false), ("plant", "robot", true)],
    );
    let calls = check_admin_calls_both_ways(&pr, &po);
    // The position crosses from the napping bridge and is fresh on ops. One look can catch it
    // stale on a loaded machine (a 10 ms gap in the 1 kHz stream is enough), so a few looks
    // are allowed; a link that does not carry it keeps it stale.
    let fresh = |p: &Option<serde_json::Value>| {
        p.as_ref()
            .is_some_and(|p| p["stale"] == false && p["value"].is_f64())
    };
    let mut position = None;
    for _ in 0..10 {
        position = shown_edge(&po, "setpoints", "sensor_in")
            .and_then(|e| e.into_iter().find(|x| x["name"] == "position"));
        if fresh(&position) {
            break;
        }
        std::thread::sleep(Duration::from_millis(300));
    }
    kill(ops.child.id() as i32, libc::SIGTERM);
    let (code, out) = ops.finish(Duration::from_secs(60));
    kill(robot.child.id() as i32, libc::SIGTERM);
    let (rcode, rout) = robot.finish(Duration::from_secs(60));
    assert!(
        fresh(&position),
        "ops's supervisor input: {position:?}\n{out}"
    );
    assert!(
        on_robot.is_ok(),
        "robot lists: {on_robot:?}\n{out}\n---\n{rout}"
    );
    assert!(on_ops.is_ok(), "ops lists: {on_ops:?}\n{out}\n---\n{rout}");
    assert!(calls.is_ok(), "admin calls: {calls:?}\n{out}\n---\n{rout}");
    assert!(rout.contains("polling 0s after a frame"), "{rout}");
    assert!(out.contains("polling 2ms after a frame"), "{out}");
    assert_eq!(code, Some(0), "{out}");
    assert_eq!(rcode, Some(0), "{rout}");
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn a_host_nothing_crosses_to_is_listed_and_reached_through_its_own_admin_link() {
    let tmp = tempdir("bridge-third");
    let (cfg, _) = two_hosts(&tmp, "three.toml", "", "");
    // A third host, vision, with a plant of its own that exchanges nothing with robot or ops:
    // only the admin links (ops dials vision, robot dials vision: names sort first) join it.
    let text = std::fs::read_to_string(&cfg).expect("config");
    let vision = format!(
        "[hosts.vision]\naddress = \"127.0.0.1:{}\"\n\
         [parts.camera]\nhost = \"vision\"\n[parts.camera.threads.main]\ncycle = \"10ms\"\n\
         [modules.lens]\ntype = \"demo.plant\"\npart = \"camera\"\nparams = {{ noise = 0.0 }}\n",
        free_port()
    );
    std::fs::write(&cfg, format!("{text}\n{vision}")).expect("write config");
    let (pr, po, pv) = (prefix("br3-robot"), prefix("br3-ops"), prefix("br3-vision"));
    let robot = Launch::start(&cfg, &pr, &["--host", "robot", "--duration", "16"]);
    let ops = Launch::start(&cfg, &po, &["--host", "ops", "--duration", "15"]);
    let vis = Launch::start(&cfg, &pv, &["--host", "vision", "--duration", "14"]);
    let on_ops = wait_listed(
        &po,
        &[
            ("supervisor", "ops", false),
            ("plant", "robot", true),
            ("camera", "vision", true),
        ],
    );
    let on_vision = wait_listed(
        &pv,
        &[
            ("camera", "vision", false),
            ("plant", "robot", true),
            ("supervisor", "ops", true),
        ],
    );
    // Calls both ways over a link that carries nothing else: ops sets the lens's mass, vision
    // shows it; vision sets the supervisor's second setpoint, ops shows it.
    let calls = (|| {
        admin_json(&po, &["set", "lens.mass", "2.5"])?;
        let mass = param_value(&pv, "lens.mass");
        if mass != Some(2.5) {
            return Err(format!(
                "vision shows lens.mass = {mass:?} after ops set it to 2.5"
            ));
        }
        admin_json(&pv, &["set", "setpoints.high", "0.35"])?;
        let high = param_value(&po, "setpoints.high");
        if high != Some(0.35) {
            return Err(format!(
                "ops shows setpoints.high = {high:?} after vision set it"
            ));
        }
        Ok(())
    })();
    let (vcode, vout) = vis.finish(Duration::from_secs(60));
    let (code, out) = ops.finish(Duration::from_secs(60));
    let (rcode, rout) = robot.finish(Duration::from_secs(60));
    let all = format!("{vout}\n---\n{out}\n---\n{rout}");
    assert!(on_ops.is_ok(), "ops lists: {on_ops:?}\n{all}");
    assert!(on_vision.is_ok(), "vision lists: {on_vision:?}\n{all}");
    assert!(calls.is_ok(), "admin calls: {calls:?}\n{all}");
    // The bridges say what the third host's links are for.
    assert!(vout.contains("admin calls and listings only"), "{vout}");
    assert_eq!((vcode, code, rcode), (Some(0), Some(0), Some(0)), "{all}");
    let _ = std::fs::remove_dir_all(&tmp);
}

/// The elements (`name`, `value`, ...) of one edge of a module on one host, as
/// `mca admin show --json` gives them.
fn shown_edge(prefix: &str, module: &str, edge: &str) -> Option<Vec<serde_json::Value>> {
    let out = mca()
        .args(["admin", "show", module, "--json", "--prefix", prefix])
        .output()
        .ok()?;
    let mut v: serde_json::Value = serde_json::from_slice(&out.stdout).ok()?;
    match v["edges"][edge].take() {
        serde_json::Value::Array(elements) => Some(elements),
        _ => None,
    }
}

/// The pattern reader's sensor output (`version`, `torn`) on one host, once it has read.
fn pattern_seen(prefix: &str) -> Option<(f64, f64)> {
    let so = shown_edge(prefix, "pr", "sensor_out")?;
    let get = |n: &str| so.iter().find(|e| e["name"] == n)?["value"].as_f64();
    Some((get("version")?, get("torn")?))
}

#[test]
fn a_remote_blackboard_keeps_its_writers_version_numbers() {
    let tmp = tempdir("bridge-bbver");
    // The writer puts its version number into every word of each version; the reader on the
    // other host counts versions whose words disagree with their number as torn. With the
    // bridge renumbering versions, every one after the first dropped version would be torn.
    let cfg = tmp.join("bbver.toml");
    std::fs::write(
        &cfg,
        hosts_a_b(
            "bbver",
            r#"[parts.w]
host = "a"
[parts.w.threads.main]
cycle = "1ms"
[parts.r]
host = "b"
[parts.r.threads.main]
cycle = "10ms"
[modules.pw]
type = "blackboard.pattern_writer"
part = "w"
params = { size = 65536 }
[modules.pr]
type = "blackboard.pattern_reader"
part = "r"
[blackboards.pat]
writer = "pw.area"
readers = ["pr.area"]
"#,
        ),
    )
    .expect("write config");
    let cfg = cfg.display().to_string();
    let (pra, prb) = (prefix("brbv-a"), prefix("brbv-b"));
    let a = Launch::start(&cfg, &pra, &["--host", "a", "--duration", "12"]);
    let b = Launch::start(&cfg, &prb, &["--host", "b", "--duration", "11"]);
    // At 1 kHz and 64 KiB the reader at 100 Hz skips most versions.
    let until = Instant::now() + Duration::from_secs(10);
    let mut seen = None;
    while Instant::now() < until {
        seen = pattern_seen(&prb);
        if seen.is_some_and(|(v, _)| v > 2000.0) {
            break;
        }
        std::thread::sleep(Duration::from_millis(300));
    }
    let (code, out) = b.finish(Duration::from_secs(60));
    let (acode, aout) = a.finish(Duration::from_secs(60));
    let (version, torn) = seen.unwrap_or_else(|| panic!("no reading\n{out}\n---\n{aout}"));
    assert!(version > 2000.0, "version {version}\n{out}\n---\n{aout}");
    assert_eq!(torn, 0.0, "versions torn on the reader's host\n{out}");
    assert_eq!(code, Some(0), "{out}");
    assert_eq!(acode, Some(0), "{aout}");
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn killed_bridge_is_restarted_by_the_launcher_and_values_resume() {
    let tmp = tempdir("bridge-restart");
    let (cfg, _) = two_hosts(&tmp, "two.toml", "", "");
    let (pr, po) = (prefix("brk-robot"), prefix("brk-ops"));
    let robot = Launch::start(&cfg, &pr, &["--host", "robot", "--duration", "12"]);
    let ops = Launch::start(&cfg, &po, &["--host", "ops", "--duration", "11"]);
    // Any report of a remote position will do: on a loaded machine one second's report may
    // say "stale" (10 ms stale_after for a 1 kHz producer).
    assert!(
        ops.wait_for("m position=", Duration::from_secs(30))
            .is_some(),
        "{}",
        ops.text()
    );
    kill(robot.pid_of("bridge"), libc::SIGKILL);
    assert!(
        ops.wait_for("marked stale", Duration::from_secs(10))
            .is_some(),
        "{}",
        ops.text()
    );
    assert!(
        robot
            .wait_for("restarting bridge", Duration::from_secs(10))
            .is_some(),
        "{}",
        robot.text()
    );
    let (code, out) = ops.finish(Duration::from_secs(60));
    let (_, rout) = robot.finish(Duration::from_secs(60));
    assert_eq!(code, Some(0), "{out}");
    assert!(rout.matches("started part bridge").count() >= 2, "{rout}");
    // Positions reach the supervisor again over the new link, with no part restarted.
    let after = out.rsplit("link from robot").next().unwrap_or("");
    assert!(out.matches("link from robot").count() >= 2, "{out}");
    assert!(
        !position_errors(after).is_empty(),
        "positions did not resume:\n{out}\n---\n{rout}"
    );
    assert!(
        !out.contains("restarting supervisor") && !rout.contains("restarting plant"),
        "{out}\n{rout}"
    );
    let _ = std::fs::remove_dir_all(&tmp);
}

/// The two-host demo with a 30 s `stale_after` on the supervisor's position input, so that in a
/// test only a bridge's flag can make it stale: plant, controller, supervisor, the ops bridge and
/// the robot bridge, running until the supervisor has seen a position; with the config and the
/// robot host's prefix, to start a bridge again.
fn slow_stale_hosts(tmp: &Path, name: &str) -> (String, String, [Proc; 5]) {
    let (cfg, _) = two_hosts(tmp, "two.toml", "", "");
    let text = std::fs::read_to_string(&cfg).expect("config").replace(
        "to = \"setpoints.sensor_in.position\"",
        "to = \"setpoints.sensor_in.position\"\nstale_after = \"30s\"",
    );
    std::fs::write(&cfg, text).expect("write");
    let (pr, po) = (
        prefix(&format!("{name}-robot")),
        prefix(&format!("{name}-ops")),
    );
    let procs = [
        Proc::part(&cfg, "plant", &pr),
        Proc::part(&cfg, "controller", &pr),
        Proc::part(&cfg, "supervisor", &po),
        Proc::bridge(&cfg, "ops", &po),
        Proc::bridge(&cfg, "robot", &pr),
    ];
    let supervisor = &procs[2];
    assert!(
        supervisor.wait_for("m position=", Duration::from_secs(30)),
        "{}",
        supervisor.text()
    );
    (cfg, pr, procs)
}

#[test]
fn a_dropped_link_marks_remote_inputs_stale_at_once_and_values_resume() {
    let tmp = tempdir("bridge-stale");
    // Only the bridge's stale flag can make the input stale in this test.
    let (cfg, pr, [_plant, _controller, supervisor, _ops, robot]) = slow_stale_hosts(&tmp, "brs");
    assert!(
        supervisor.text().contains("position="),
        "{}",
        supervisor.text()
    );
    assert!(
        supervisor.text().contains("position="),
        "{}",
        supervisor.text()
    );
    let before = supervisor.text().len();
    drop(robot);
    assert!(
        supervisor.wait_after(before, "position input is stale", Duration::from_secs(20)),
        "{}",
        supervisor.text()
    );
    let stale_at = supervisor.text().len();
    let _robot = Proc::bridge(&cfg, "robot", &pr);
    assert!(
        supervisor.wait_after(stale_at, "position=", Duration::from_secs(30)),
        "values did not resume:\n{}",
        supervisor.text()
    );
    let _ = std::fs::remove_dir_all(&tmp);
}

/// A producer part killed on one host: its bridge sees the process gone (three producer cycles)
/// and tells the other host at once, so the remote consumer does not wait for its timeout.
#[test]
fn a_killed_remote_producer_is_stale_on_the_other_host_before_its_timeout() {
    let tmp = tempdir("bridge-gone");
    // Only the bridge's gone check can make the input stale here.
    let (_, _, [mut plant, _controller, supervisor, _ops, _robot]) = slow_stale_hosts(&tmp, "brg");
    let before = supervisor.text().len();
    let killed = Instant::now();
    kill(plant.child.id() as i32, libc::SIGKILL);
    let stale = supervisor.wait_after(before, "position input is stale", Duration::from_secs(20));
    let after = killed.elapsed();
    let _ = plant.child.wait();
    assert!(
        stale,
        "the remote consumer did not see the killed producer within 20 s (timeout 30 s):\n{}",
        supervisor.text()
    );
    // The supervisor logs once a second: this bounds the latency from above only.
    println!(
        "killed producer on host robot: its consumer on host ops logged stale after {:.0} ms (it logs once a second; timeout 30 s)",
        after.as_secs_f64() * 1e3
    );
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn a_peer_with_a_wrong_certificate_is_refused() {
    let tmp = tempdir("bridge-tls");
    let (good, rogue) = (tmp.join("good"), tmp.join("rogue"));
    for (dir, hosts) in [(&good, "robot,ops"), (&rogue, "robot")] {
        let out = mca()
            .args(["bridge", "certs", "--out"])
            .arg(dir)
            .args(["--hosts", hosts])
            .output()
            .expect("mca bridge certs");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let (cfg, _) = two_hosts(
        &tmp,
        "good.toml",
        &tls_lines(&good, "robot"),
        &tls_lines(&good, "ops"),
    );
    // Same ports, but robot's certificate comes from another CA.
    let text = std::fs::read_to_string(&cfg).expect("config");
    let rogue_cfg = tmp.join("rogue.toml");
    std::fs::write(
        &rogue_cfg,
        text.replace(&tls_lines(&good, "robot"), &tls_lines(&rogue, "robot")),
    )
    .expect("write");
    let p = prefix("brtls");
    let mut ops = Proc::bridge(&cfg, "ops", &format!("{p}-ops"));
    let bad = Proc::bridge(
        &rogue_cfg.display().to_string(),
        "robot",
        &format!("{p}-robot"),
    );
    assert!(
        ops.wait_for("refused connection from", Duration::from_secs(20)),
        "{}",
        ops.text()
    );
    assert!(
        bad.wait_for("cannot link to ops", Duration::from_secs(20)),
        "{}",
        bad.text()
    );
    assert!(
        !ops.text().contains("link from robot"),
        "a foreign certificate was accepted:\n{}",
        ops.text()
    );
    drop(bad);
    // The right certificate gets through the same bridge, which kept running.
    assert!(ops.running());
    let robot = Proc::bridge(&cfg, "robot", &format!("{p}-robot"));
    assert!(
        ops.wait_for("link from robot", Duration::from_secs(20)),
        "{}\n---\n{}",
        ops.text(),
        robot.text()
    );
    assert!(ops.text().contains("mutual TLS"), "{}", ops.text());
    let _ = std::fs::remove_dir_all(&tmp);
}

/// Sends `bytes` to the bridge and returns what it answers before closing.
fn poke(port: u16, bytes: &[u8]) -> Vec<u8> {
    let mut s = TcpStream::connect(("127.0.0.1", port)).expect("connect to the bridge");
    s.set_read_timeout(Some(Duration::from_secs(10)))
        .expect("timeout");
    let _ = s.write_all(bytes);
    let mut answer = Vec::new();
    let _ = s.read_to_end(&mut answer);
    answer
}

#[test]
fn garbage_and_bad_frames_on_the_port_leave_the_bridge_running() {
    let tmp = tempdir("bridge-garbage");
    let (cfg, ops_port) = two_hosts(&tmp, "two.toml", "", "");
    let p = prefix("brgarbage");
    let mut ops = Proc::bridge(&cfg, "ops", &format!("{p}-ops"));
    assert!(
        ops.wait_for("running, listening", Duration::from_secs(20)),
        "{}",
        ops.text()
    );

    poke(ops_port, b"GET / HTTP/1.1\r\nHost: x\r\n\r\n");
    assert!(
        ops.wait_for("not an mca bridge", Duration::from_secs(10)),
        "{}",
        ops.text()
    );
    let mut oversized = b"MCAB".to_vec();
    oversized.extend_from_slice(&mca_bridge::frame::PROTOCOL_VERSION.to_le_bytes());
    oversized.extend_from_slice(&u32::MAX.to_le_bytes());
    poke(ops_port, &oversized);
    assert!(
        ops.wait_for("exceeds the maximum", Duration::from_secs(10)),
        "{}",
        ops.text()
    );
    let mut truncated = b"MCAB".to_vec();
    truncated.extend_from_slice(&mca_bridge::frame::PROTOCOL_VERSION.to_le_bytes());
    truncated.extend_from_slice(&8u32.to_le_bytes());
    truncated.extend_from_slice(&[0xff; 8]);
    poke(ops_port, &truncated);
    assert!(
        ops.wait_for("malformed payload", Duration::from_secs(10)),
        "{}",
        ops.text()
    );
    // A bridge of another protocol version is told which version this one speaks.
    let mut v9 = b"MCAB".to_vec();
    v9.extend_from_slice(&9u16.to_le_bytes());
    v9.extend_from_slice(&4u32.to_le_bytes());
    v9.extend_from_slice(&[4, 0, 0, 0]);
    let answer = poke(ops_port, &v9);
    assert!(
        ops.wait_for(
            "peer speaks bridge protocol version 9",
            Duration::from_secs(10)
        ),
        "{}",
        ops.text()
    );
    let mut ours = b"MCAB".to_vec();
    ours.extend_from_slice(&mca_bridge::frame::PROTOCOL_VERSION.to_le_bytes());
    assert!(
        answer.starts_with(&ours),
        "no refusal in our version: {answer:?}"
    );
    assert!(
        String::from_utf8_lossy(&answer).contains("version 9"),
        "{answer:?}"
    );

    assert!(
        ops.running(),
        "the bridge died of bad input:\n{}",
        ops.text()
    );
    // And it still serves its real peer.
    let robot = Proc::bridge(&cfg, "robot", &format!("{p}-robot"));
    assert!(
        ops.wait_for("link from robot", Duration::from_secs(20)),
        "{}\n---\n{}",
        ops.text(),
        robot.text()
    );
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn bench_bridge_runs_both_cases_through_two_parts_and_two_bridges() {
    let (pid, lines) = bench_json(&[
        "bridge", "--json", "--rounds", "400", "--blocks", "2", "--warmup", "20",
    ]);
    let cases: Vec<&str> = lines.iter().filter_map(|l| l["case"].as_str()).collect();
    assert_eq!(cases, ["64B", "64KiB"]);
    for l in &lines {
        // Two blocks of 200 measured round trips each, on both sides.
        assert_eq!(
            (l["samples"].as_u64(), l["baseline_samples"].as_u64()),
            (Some(400), Some(400)),
            "{l}"
        );
        assert_eq!(l["blocks"].as_u64(), Some(2), "{l}");
        let blocks = |k: &str| -> Vec<f64> {
            l[k].as_array()
                .map(|a| a.iter().filter_map(|v| v.as_f64()).collect())
                .unwrap_or_default()
        };
        let (ours, raw) = (blocks("block_p50_ns"), blocks("baseline_block_p50_ns"));
        assert!(ours.len() == 2 && raw.len() == 2, "{l}");
        // With two pairs the median pair is the upper one (index len / 2).
        let mut pairs: Vec<f64> = ours.iter().zip(&raw).map(|(o, r)| o / r).collect();
        pairs.sort_by(f64::total_cmp);
        // Within a few ulps: serde_json's default float parser may miss the last digit.
        let (got, want) = (l["paired_ratio_p50"].as_f64(), pairs.get(1).copied());
        assert!(
            got.zip(want)
                .is_some_and(|(g, w)| (g - w).abs() <= 1e-12 * w.abs()),
            "paired_ratio_p50 {got:?}, recomputed {want:?}, in {l}"
        );
        for k in ["p50_ns", "baseline_p50_ns", "ratio_p50", "ratio_throughput"] {
            assert!(l[k].as_f64().is_some_and(|v| v > 0.0), "{k} in {l}");
        }
    }
    assert!(
        lines[0]["target_ratio_throughput"].is_null(),
        "64 B has no throughput target"
    );
    assert_eq!(lines[1]["target_ratio_throughput"].as_f64(), Some(0.8));
    for host in ["a", "b"] {
        let p = format!("bench-bridge64-{pid}-{host}");
        assert!(shm_files(&p).is_empty(), "{:?}", shm_files(&p));
    }
}

/// The values of one edge of a module on one host.
fn edge_values(prefix: &str, module: &str, edge: &str) -> Option<Vec<f64>> {
    shown_edge(prefix, module, edge)?
        .iter()
        .map(|e| e["value"].as_f64())
        .collect()
}

/// `bench.ping` writes its sequence number into element 0 and `i` into element `i`.
fn is_ping_pattern(v: &[f64], width: usize) -> bool {
    v.len() == width && v[0] >= 1.0 && v.iter().enumerate().skip(1).all(|(i, x)| *x == i as f64)
}

#[test]
fn a_wide_edge_crosses_hosts_element_for_element_both_ways() {
    let tmp = tempdir("bridge-wide");
    // 2048 elements (16 KiB): above the size the receiving bridge reads straight from its
    // socket into the shared-memory sample, in pieces as they arrive.
    let width = 2048;
    let cfg = tmp.join("wide.toml");
    std::fs::write(
        &cfg,
        hosts_a_b(
            "wide",
            &format!(
                r#"[parts.ping]
host = "a"
[parts.ping.threads.main]
cycle = "10ms"
[parts.echo]
host = "b"
[parts.echo.threads.main]
cycle = "10ms"
[modules.ping]
type = "bench.ping"
part = "ping"
params = {{ width = {width} }}
[modules.echo]
type = "bench.echo"
part = "echo"
params = {{ width = {width} }}
[[edges]]
from = "ping.control_out"
to = "echo.control_in"
[[edges]]
from = "echo.sensor_out"
to = "ping.sensor_in"
"#
            ),
        ),
    )
    .expect("write config");
    let cfg = cfg.display().to_string();
    let (pra, prb) = (prefix("brwide-a"), prefix("brwide-b"));
    // Generous bounds for a loaded machine; both launchers are stopped as soon as values
    // crossed both ways, so a fast one does not wait for them.
    let a = Launch::start(&cfg, &pra, &["--host", "a", "--duration", "90"]);
    let b = Launch::start(&cfg, &prb, &["--host", "b", "--duration", "90"]);
    let until = Instant::now() + Duration::from_secs(60);
    let (mut there, mut back) = (None, None);
    while Instant::now() < until && (there.is_none() || back.is_none()) {
        std::thread::sleep(Duration::from_millis(300));
        // Host b's echo reads what crossed a -> b; host a's ping what came back b -> a.
        there = there.or(edge_values(&prb, "echo", "control_in").filter(|v| v[0] >= 1.0));
        back = back.or(edge_values(&pra, "ping", "sensor_in").filter(|v| v[0] >= 1.0));
    }
    kill(b.child.id() as i32, libc::SIGTERM);
    kill(a.child.id() as i32, libc::SIGTERM);
    let (code, out) = b.finish(Duration::from_secs(60));
    let (acode, aout) = a.finish(Duration::from_secs(60));
    let there = there.unwrap_or_else(|| panic!("nothing crossed a -> b\n{out}\n---\n{aout}"));
    let back = back.unwrap_or_else(|| panic!("nothing came back b -> a\n{out}\n---\n{aout}"));
    assert!(is_ping_pattern(&there, width), "a -> b: {:?}", &there[..8]);
    assert!(is_ping_pattern(&back, width), "b -> a: {:?}", &back[..8]);
    assert_eq!(code, Some(0), "{out}");
    assert_eq!(acode, Some(0), "{aout}");
    let _ = std::fs::remove_dir_all(&tmp);
}
