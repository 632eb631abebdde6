//! Faults in the default robot system (config/robot-system.toml, run without its demonstration):
//! parts killed with SIGKILL are noticed and restarted per policy, their consumers see stale
//! inputs and fresh ones again after the restart, the robot part holds when the planning part is
//! gone, repeated kills leave no shared memory behind, a stop from the dialog reaches the guard
//! while the planning part is frozen, and out-of-range parameters are refused.
//!
//! Restarts of a killed config/demo.toml part and the stale report of its consumer are in
//! `launch.rs`; the bridge's link loss and restart in `bridge.rs`; a module that errors or panics
//! under each supervisor policy in `launch.rs` and the runtime's unit tests. These tests add the
//! default system's five parts. Latencies are printed (`--nocapture`) for docs/reliability.md,
//! never asserted as targets: CI machines are too loaded for time limits. The one bound checked
//! tells two mechanisms apart: a client that waits for a frozen part takes at least its admin
//! timeout (6 s in that test), one that does not answers in a fraction of that.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::util::{Launch, kill, mca, prefix, root, shm_files, tempdir};

/// The five parts and, for each, one input of another part fed only by it (the consumer whose
/// stale flags show the producer is gone), with the time after which a killed producer's input
/// is stale (mca-config's `gone_after`: three producer cycles, at most the edge's `stale_after`)
/// and the consumer's cycle, within which it notices.
const WATCH: [(&str, &str, &str, Duration, Duration); 5] = [
    // tactile (1 kHz) -> language (100 Hz).
    ("tactile", "recognizer.sensor_in", "", ms(3), ms(10)),
    // language (100 Hz) -> robot (1 kHz): the tactile stop channel straight to the guard.
    ("language", "guard.control_in", "tac_kind", ms(30), ms(1)),
    // robot (1 kHz) -> planning (10 Hz): the skills' signals to the execution supervisor.
    // (config/system/planning.toml gives both planning-robot edges `stale_after = "1s"`; a
    // producer that is gone is stale after three of its cycles all the same.)
    ("robot", "supervisor.sensor_in", "", ms(3), ms(100)),
    // planning (10 Hz) -> robot (1 kHz): the supervisor's requests to the skills.
    // (the request ring's first element: skills.control_in may also carry language's direct block)
    ("planning", "skills.control_in", "x0_seq", ms(300), ms(1)),
    // dialog (10 Hz) -> robot (1 kHz): the dialog stop channel straight to the guard.
    ("dialog", "guard.control_in", "dlg_kind", ms(300), ms(1)),
];

const fn ms(n: u64) -> Duration {
    Duration::from_millis(n)
}

/// A copy of the default system whose top file has `policy` in place of each part's restart
/// line (the included files are copied unchanged, so they are the current ones).
fn system_copy(name: &str, policy: &str) -> (PathBuf, PathBuf) {
    let dir = tempdir(name);
    std::fs::create_dir_all(dir.join("system")).expect("temp dir");
    let top = std::fs::read_to_string(root().join("config/robot-system.toml")).expect("config");
    assert!(
        top.contains("restart = \"on-failure\""),
        "restart lines moved:\n{top}"
    );
    let top = top.replace("restart = \"on-failure\"", policy);
    std::fs::write(dir.join("robot-system.toml"), top).expect("write");
    for e in std::fs::read_dir(root().join("config/system"))
        .expect("config/system")
        .flatten()
    {
        std::fs::copy(e.path(), dir.join("system").join(e.file_name())).expect("copy");
    }
    (dir.join("robot-system.toml"), dir)
}

/// The admin client (in this process, so polls take microseconds, not a process start).
fn admin(p: &str) -> mca_admin::Admin {
    mca_admin::Admin::new(p).expect("admin client")
}

/// Running parts and their pids.
fn running(a: &mca_admin::Admin) -> HashMap<String, u32> {
    a.parts()
        .into_iter()
        .filter(|p| p.state == "running")
        .map(|p| (p.name, p.pid))
        .collect()
}

fn wait_all_running(a: &mca_admin::Admin, run: &Launch) -> HashMap<String, u32> {
    let until = Instant::now() + Duration::from_secs(60);
    while Instant::now() < until {
        let r = running(a);
        if WATCH.iter().all(|w| r.contains_key(w.0)) {
            return r;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    panic!("the default system did not come up:\n{}", run.text());
}

/// Stale flags of an input edge (or of one element), `None` while its part does not answer.
fn stale(a: &mca_admin::Admin, edge: &str, element: &str) -> Option<bool> {
    let path = mca_admin::Path::parse(edge).ok()?;
    let v = a.values(&path).ok()?;
    let name = path.edge.clone().unwrap_or_default();
    let elems = v["edges"][&name].as_array()?.clone();
    let flags: Vec<bool> = elems
        .iter()
        .filter(|e| element.is_empty() || e["name"] == element)
        .filter_map(|e| e["stale"].as_bool())
        .collect();
    if flags.is_empty() {
        return None;
    }
    // "Stale" means every watched element is: a producer feeds all of them.
    Some(flags.iter().all(|s| *s))
}

/// Polls until `f` holds, returning how long it took (`None`: not within `limit`).
fn until(limit: Duration, mut f: impl FnMut() -> bool) -> Option<Duration> {
    let t0 = Instant::now();
    while t0.elapsed() < limit {
        if f() {
            return Some(t0.elapsed());
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    None
}

fn count_lines(run: &Launch, needle: &str) -> usize {
    run.text().lines().filter(|l| l.contains(needle)).count()
}

fn stop(run: Launch, dir: &Path) -> String {
    kill(run.child.id() as i32, libc::SIGTERM);
    let (_, out) = run.finish(Duration::from_secs(60));
    let _ = std::fs::remove_dir_all(dir);
    out
}

/// SIGKILL each part in turn: the launcher reports it at once and restarts it, the consumer's
/// input goes stale and fresh again with the new process, and the set of shared-memory files
/// is the same after all restarts as before (none left behind), and empty after the run.
/// `MCA_FAULT_CYCLES` sets the number of kills (10 in CI; docs/reliability.md has a 100 run),
/// `MCA_FAULT_BACKOFF` the first restart backoff (1500ms: longer than the slowest watched
/// input's 1 s stale timeout, so the stale window cannot close before the restart).
#[test]
fn killed_parts_are_restarted_their_consumers_see_stale_then_fresh_and_no_shm_is_left() {
    let _turn = crate::util::robot_system_shared();
    let cycles: usize = std::env::var("MCA_FAULT_CYCLES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10);
    let p = prefix("fault-kill");
    // Enough restarts for the run; the launcher doubles the backoff at every restart of the
    // same part, up to 10 s.
    let backoff = std::env::var("MCA_FAULT_BACKOFF").unwrap_or_else(|_| "1500ms".into());
    let short_backoff =
        mca_config::parse_duration(&backoff).is_ok_and(|d| d < Duration::from_millis(1200));
    let mut missed_windows = 0;
    let policy = format!(
        "restart = \"on-failure\"\nmax_restarts = {}\nbackoff = \"{backoff}\"",
        cycles + 5
    );
    let (cfg, dir) = system_copy("fault-kill", &policy);
    let run = Launch::start(&cfg.display().to_string(), &p, &["--duration", "3600"]);
    let a = admin(&p);
    let mut pids = wait_all_running(&a, &run);
    // Let every consumer see its producers once.
    for (part, edge, el, ..) in WATCH {
        let fresh = until(Duration::from_secs(20), || {
            stale(&a, edge, el) == Some(false)
        });
        assert!(
            fresh.is_some(),
            "{edge} ({part}) never fresh:\n{}",
            run.text()
        );
    }
    drop(a);
    let shm_before = shm_classes(&p);
    assert!(!shm_before.is_empty(), "no shared memory under prefix {p}?");
    let a = admin(&p);
    let mut timeline = Vec::new();
    for i in 0..cycles {
        let (part, edge, el, gone_after, consumer) = WATCH[i % WATCH.len()];
        let ended = count_lines(&run, &format!("part {part} ended (signal 9)"));
        let started = count_lines(&run, &format!("started part {part} (pid "));
        let running_line = format!("part '{part}' running ");
        let was_running = count_lines(&run, &running_line);
        let pid = pids[part];
        let t0 = Instant::now();
        kill(pid as i32, libc::SIGKILL);
        // The launcher notices (it logs the end before it schedules the restart).
        let seen = until(Duration::from_secs(10), || {
            count_lines(&run, &format!("part {part} ended (signal 9)")) > ended
        });
        assert!(
            seen.is_some(),
            "kill {i} of {part} unnoticed:\n{}",
            run.text()
        );
        let noticed = t0.elapsed();
        // The consumer's input is stale before the new process publishes, which it can only
        // once it runs (its start takes seconds on a loaded machine). With a backoff shorter
        // than an admin round trip the window can close unseen: then the restart counts as a
        // missed window, which only a short backoff may have.
        let st = until(Duration::from_secs(30), || {
            stale(&a, edge, el) == Some(true) || count_lines(&run, &running_line) > was_running
        });
        assert!(
            st.is_some(),
            "{edge} neither stale nor {part} running again:\n{}",
            run.text()
        );
        if stale(&a, edge, el) != Some(true) && count_lines(&run, &running_line) > was_running {
            missed_windows += 1;
            assert!(
                short_backoff,
                "{edge} not stale after killing {part}:\n{}",
                run.text()
            );
        }
        let stale_at = t0.elapsed();
        let restarted = until(Duration::from_secs(30), || {
            count_lines(&run, &format!("started part {part} (pid ")) > started
        });
        assert!(restarted.is_some(), "{part} not restarted:\n{}", run.text());
        let restarted = t0.elapsed();
        // Values resume: the consumer sees the restarted producer.
        let fresh = until(Duration::from_secs(30), || {
            stale(&a, edge, el) == Some(false)
        });
        assert!(
            fresh.is_some(),
            "{edge} stays stale after {part} restarted:\n{}",
            run.text()
        );
        // Its admin service answers again, from a new process (a loaded part may miss one call).
        let mut now = HashMap::new();
        let back = until(Duration::from_secs(20), || {
            now = running(&a);
            now.get(part).is_some_and(|n| *n != pid) && now.len() == WATCH.len()
        });
        assert!(back.is_some(), "{part}: pid {pid} -> {:?}", now.get(part));
        pids = now;
        timeline.push((
            part,
            noticed,
            stale_at,
            gone_after + consumer,
            restarted,
            t0.elapsed(),
        ));
    }
    drop(a);
    // No kind of shared-memory file is more numerous than before the kills (a leak grows with
    // every restart); connections come and go with the consumers, so compare after they settle.
    let grown = |now: &HashMap<String, usize>| {
        now.iter()
            .filter(|(k, n)| **n > shm_before.get(*k).copied().unwrap_or(0))
            .map(|(k, n)| format!("{k}: {n}"))
            .collect::<Vec<_>>()
    };
    // A reader that holds a sample of a writer that is gone keeps its connection: the robot's
    // skills reader keeps the last skill object of a killed planning part until the new one
    // writes (the supervisor writes one per started task; the planner's idle search starts one
    // a minute after the restart), and iceoryx2 keeps a connection while a sample of it is
    // borrowed. That is one file per reader port, not a leak; a leak grows with every restart.
    let mut held_n = 0;
    let settled = until(Duration::from_secs(10), || {
        let files = shm_files(&p);
        let held = held_from_dead_writers(&files);
        let mut readers: Vec<_> = held.iter().map(|(_, r)| *r).collect();
        readers.sort_unstable();
        readers.dedup();
        let rest: Vec<_> = files
            .into_iter()
            .filter(|f| !held.iter().any(|(h, _)| h == f))
            .collect();
        held_n = held.len();
        grown(&classes(&rest)).is_empty() && readers.len() == held.len()
    });
    let after = shm_classes(&p);
    let holders = settled.is_none().then(|| shm_holders(&p, ".connection"));
    let out = stop(run, &dir);
    let f = |d: &Duration| d.as_secs_f64() * 1e3;
    for (part, noticed, stale_at, bound, restarted, fresh) in &timeline {
        println!(
            "kill {part:<8}: noticed {:6.1} ms, consumer stale {:7.1} ms (gone_after + one consumer cycle = {:5.0} ms), restarted {:7.1} ms, fresh again {:7.1} ms",
            f(noticed),
            f(stale_at),
            f(bound),
            f(restarted),
            f(fresh)
        );
    }
    let worst = |v: Vec<Duration>| v.into_iter().max().map_or(0.0, |d| f(&d));
    println!(
        "{cycles} kills ({missed_windows} stale windows closed before a poll): noticed within {:.1} ms, stale within {:.1} ms, fresh again within {:.1} ms (max); shm files by kind before {shm_before:?} after {after:?}, of them held by readers of a killed writer: {held_n}",
        worst(timeline.iter().map(|t| t.1).collect()),
        worst(timeline.iter().map(|t| t.2).collect()),
        worst(timeline.iter().map(|t| t.5).collect())
    );
    assert!(
        settled.is_some(),
        "shared memory grew over {cycles} restarts: {:?}; connections and who maps them: {:#?}",
        grown(&after),
        holders
    );
    assert!(
        shm_files(&p).is_empty(),
        "left behind: {:?}\n{out}",
        shm_files(&p)
    );
    assert_eq!(
        out.lines()
            .filter(|l| l.contains("ended (signal 9)"))
            .count(),
        cycles,
        "{out}"
    );
}

/// The connection files whose writer's process is gone while its reader's runs, each with the
/// reader's port id. iceoryx2 0.10 names a connection `..._SENDER_RECEIVER.connection` after the
/// two port ids, whose bits 64..96 are the pid of the process that made the port.
fn held_from_dead_writers(files: &[String]) -> Vec<(String, u128)> {
    let alive = |id: u128| Path::new(&format!("/proc/{}", (id >> 64) as u32)).exists();
    files
        .iter()
        .filter_map(|f| {
            let mut ids = f.strip_suffix(".connection")?.rsplit('_');
            let receiver: u128 = ids.next()?.parse().ok()?;
            let sender: u128 = ids.next()?.parse().ok()?;
            (!alive(sender) && alive(receiver)).then(|| (f.clone(), receiver))
        })
        .collect()
}

/// Each shared-memory file of a prefix whose name ends in `kind`, with the command lines of
/// the processes that have it mapped (none: nobody will remove it).
fn shm_holders(p: &str, kind: &str) -> Vec<(String, Vec<String>)> {
    let procs: Vec<(String, String)> = std::fs::read_dir("/proc")
        .map(|d| {
            d.flatten()
                .filter_map(|e| {
                    let dir = e.path();
                    let maps = std::fs::read_to_string(dir.join("maps")).ok()?;
                    let cmd = std::fs::read(dir.join("cmdline")).ok()?;
                    let cmd = String::from_utf8_lossy(&cmd).replace('\0', " ");
                    Some((cmd, maps))
                })
                .collect()
        })
        .unwrap_or_default();
    shm_files(p)
        .into_iter()
        .filter(|f| f.ends_with(kind))
        .map(|f| {
            let who = procs
                .iter()
                .filter(|(_, maps)| maps.contains(&f))
                .map(|(cmd, _)| cmd.trim().to_string())
                .collect();
            (f, who)
        })
        .collect()
}

/// Shared-memory files of a prefix counted by kind (the file name's extension: data segments,
/// dynamic configs, connections, the global management file).
fn shm_classes(p: &str) -> HashMap<String, usize> {
    classes(&shm_files(p))
}

fn classes(files: &[String]) -> HashMap<String, usize> {
    let mut m = HashMap::new();
    for f in files {
        let kind = f.rsplit('.').next().unwrap_or_default().to_string();
        *m.entry(kind).or_insert(0) += 1;
    }
    m
}

/// With the planning part gone for good (restart = never), the robot part goes to its safe state:
/// the skills see the supervisor's requests go stale and hold the arm, the guard passes the hold
/// on, and the rest of the system keeps running.
#[test]
fn robot_holds_when_the_planning_part_is_gone() {
    let _turn = crate::util::robot_system_shared();
    let p = prefix("fault-hold");
    let (cfg, dir) = system_copy("fault-hold", "restart = \"never\"");
    let run = Launch::start(&cfg.display().to_string(), &p, &["--duration", "3600"]);
    let a = admin(&p);
    let pids = wait_all_running(&a, &run);
    let fresh = until(Duration::from_secs(20), || {
        stale(&a, "skills.control_in", "x0_seq") == Some(false)
    });
    assert!(
        fresh.is_some(),
        "skills never saw the supervisor:\n{}",
        run.text()
    );
    kill(pids["planning"] as i32, libc::SIGKILL);
    let held = until(Duration::from_secs(10), || {
        run.text().contains("supervisor requests went stale")
    });
    assert!(
        held.is_some(),
        "the skills did not abort into the safe state:\n{}",
        run.text()
    );
    // The arm command the driver gets is a hold (mode 0), the robot part keeps cycling.
    let mode = |edge: &str| {
        let v = a
            .values(&mca_admin::Path::parse(edge).expect("path"))
            .ok()?;
        v["edges"][edge.rsplit('.').next()?]
            .as_array()?
            .iter()
            .find(|e| e["name"] == "mode")?["value"]
            .as_f64()
    };
    assert_eq!(mode("sim.control_in"), Some(0.0), "{}", run.text());
    let r = running(&a);
    for part in ["tactile", "language", "robot", "dialog"] {
        assert!(
            r.contains_key(part),
            "{part} went down with planning:\n{}",
            run.text()
        );
    }
    drop(a);
    let out = stop(run, &dir);
    assert!(out.contains("part planning ended (signal 9)"), "{out}");
    assert!(
        !out.contains("restarting planning"),
        "restart = never:\n{out}"
    );
    assert!(shm_files(&p).is_empty(), "left behind: {:?}", shm_files(&p));
}

fn guard_out(a: &mca_admin::Admin) -> Option<HashMap<String, f64>> {
    let v = a
        .values(&mca_admin::Path::parse("guard.sensor_out").ok()?)
        .ok()?;
    Some(
        v["edges"]["sensor_out"]
            .as_array()?
            .iter()
            .filter_map(|e| Some((e["name"].as_str()?.to_string(), e["value"].as_f64()?)))
            .collect(),
    )
}

/// The largest joint speed the driver reports (rad/s).
fn arm_speed(a: &mca_admin::Admin) -> Option<f64> {
    let v = a
        .values(&mca_admin::Path::parse("sim.sensor_out").ok()?)
        .ok()?;
    v["edges"]["sensor_out"]
        .as_array()?
        .iter()
        .filter(|e| e["name"].as_str().is_some_and(|n| n.starts_with("dq")))
        .filter_map(|e| e["value"].as_f64())
        .map(f64::abs)
        .reduce(f64::max)
}

/// The admin timeout of the frozen-planning test.
const ADMIN_TIMEOUT: Duration = Duration::from_secs(6);

/// 'stop' said while the arm moves and the planning part is frozen (SIGSTOP: it neither cycles
/// nor answers) still stops the robot: the dialog part talks to the guard directly, which
/// latches the stop and holds the arm; the guard's own count of robot cycles from the stop to
/// the arm at rest (`halt_cycles`) is at most two. The utterance goes through the admin client's
/// request, the call `mca say` makes (without a process start); `mca say stop` itself follows.
#[test]
fn say_stop_halts_the_moving_robot_within_two_cycles_while_planning_is_frozen() {
    let _turn = crate::util::robot_system_shared();
    let p = prefix("fault-stop");
    let (cfg, dir) = system_copy("fault-stop", "restart = \"on-failure\"");
    // The skills hold the arm once the frozen supervisor's requests go stale (1 s): give that
    // edge 20 s here, so the guard's direct stop is all that can halt the arm in this test.
    let planning = dir.join("system/planning.toml");
    let text = std::fs::read_to_string(&planning).expect("planning.toml");
    let edge = "from = \"supervisor.control_out\"\nto = \"skills.control_in\"\n";
    assert!(
        text.contains(edge),
        "the supervisor -> skills edge moved:\n{text}"
    );
    // Drop the edge's own stale_after (if any) and put ours in its place.
    let text: String = text
        .split("[[edges]]")
        .map(|block| {
            if block.contains(edge) {
                let kept: Vec<&str> = block
                    .lines()
                    .filter(|l| !l.trim_start().starts_with("stale_after"))
                    .collect();
                format!("{}\nstale_after = \"20s\"\n\n", kept.join("\n").trim_end())
            } else {
                block.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("[[edges]]");
    std::fs::write(&planning, text).expect("write");
    let run = Launch::start(&cfg.display().to_string(), &p, &["--duration", "3600"]);
    // A client that waits for the frozen part waits out this timeout (from when its ports are
    // open), one that does not answers in a fraction of it: 56-139 ms on a quiet machine, up
    // to 1.45 s beside a CPU hog with four other systems (node listing starved of CPU). The
    // bound below sits between the two.
    let a = admin(&p).with_timeout(ADMIN_TIMEOUT);
    let pids = wait_all_running(&a, &run);
    let before = until(Duration::from_secs(20), || {
        guard_out(&a).is_some() && stale(&a, "guard.control_in", "dlg_kind") == Some(false)
    });
    assert!(
        before.is_some(),
        "guard never saw the dialog:\n{}",
        run.text()
    );
    say(&p, "bring me the plate");
    let moving = until(Duration::from_secs(30), || {
        arm_speed(&a).is_some_and(|v| v > 0.05)
    });
    assert!(moving.is_some(), "the arm never moved:\n{}", run.text());
    let stops0 = guard_out(&a).expect("guard")["stops"];
    let planning = pids["planning"] as i32;
    kill(planning, libc::SIGSTOP);
    let t0 = Instant::now();
    let answer = a.request("dialog", "stop");
    let answered = t0.elapsed();
    let latched = until(Duration::from_secs(10), || {
        guard_out(&a).is_some_and(|g| g["stopped"] == 1.0 && g["stops"] > stops0)
    });
    let stale_before = run.text().contains("supervisor requests went stale");
    let frozen_for = t0.elapsed();
    let at_rest = until(Duration::from_secs(5), || {
        guard_out(&a).is_some_and(|g| g["halt_cycles"] > 0.0)
    });
    let g = guard_out(&a);
    let speed = arm_speed(&a);
    kill(planning, libc::SIGCONT);
    assert!(answer.is_ok(), "dialog refused 'stop': {answer:?}");
    // The client has not asked where 'dialog' lives yet: it asks every part at once, so the
    // frozen one must not make it wait out its admin timeout.
    assert!(
        answered < ADMIN_TIMEOUT * 3 / 4,
        "'stop' waited {answered:?} for the frozen part (timeout {ADMIN_TIMEOUT:?})"
    );
    assert!(
        latched.is_some(),
        "the guard did not stop: {g:?}\n{}",
        run.text()
    );
    assert!(at_rest.is_some(), "the arm did not come to rest: {g:?}");
    let g = g.expect("guard");
    println!(
        "stop with planning frozen: dialog answered in {:.1} ms, guard latched {:.1} ms later (planning frozen {:.1} ms by then), halt_cycles {}, arm speed after {speed:?} rad/s",
        answered.as_secs_f64() * 1e3,
        latched.map_or(0.0, |d| d.as_secs_f64() * 1e3),
        frozen_for.as_secs_f64() * 1e3,
        g["halt_cycles"]
    );
    assert!(
        !stale_before,
        "the stop came after the skills' stale hold: the guard's part is not what stopped the arm"
    );
    assert!(g["halt_cycles"] <= 2.0, "{g:?}");
    // Planning resumes without a restart: it was frozen, not dead.
    let resumed = until(Duration::from_secs(20), || {
        stale(&a, "skills.control_in", "x0_seq") == Some(false)
    });
    assert!(
        resumed.is_some(),
        "planning did not resume:\n{}",
        run.text()
    );
    // The CLI's 'stop' reaches the guard too (a second stop while stopped counts again).
    let stops1 = guard_out(&a).expect("guard")["stops"];
    say(&p, "stop");
    let counted = until(Duration::from_secs(10), || {
        guard_out(&a).is_some_and(|g| g["stops"] > stops1)
    });
    assert!(counted.is_some(), "mca say stop did not reach the guard");
    drop(a);
    let out = stop(run, &dir);
    assert!(!out.contains("part planning ended"), "{out}");
    assert!(shm_files(&p).is_empty(), "left behind: {:?}", shm_files(&p));
}

/// Parameters set out of range, of the wrong type, non-finite, startup-only or unknown are
/// refused on every module of the default system, and the module keeps its value. The bulk goes
/// through the admin client (the call `mca admin set` makes); a few cases through the CLI itself.
#[test]
fn admin_set_refuses_out_of_range_parameters_of_the_default_system() {
    let _turn = crate::util::robot_system_shared();
    let p = prefix("fault-set");
    let (cfg, dir) = system_copy("fault-set", "restart = \"on-failure\"");
    let run = Launch::start(&cfg.display().to_string(), &p, &["--duration", "3600"]);
    let a = admin(&p);
    wait_all_running(&a, &run);
    let graph = a.graph().expect("graph").0;
    let modules: Vec<String> = graph["modules"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|m| m["name"].as_str().map(str::to_string))
        .collect();
    assert!(modules.len() >= 10, "{graph}");
    // A loaded part may miss one admin deadline: ask again rather than fail.
    let params = |m: &str| {
        (0..5)
            .find_map(|_| a.params(m).ok())
            .unwrap_or_else(|| panic!("{m}: no parameters"))
    };
    let (mut tried, mut cli_case) = (0, None);
    for m in &modules {
        for prm in params(m)["params"].as_array().cloned().unwrap_or_default() {
            let Some(name) = prm["name"].as_str() else {
                continue;
            };
            let value = prm["value"].clone();
            let mut bad: Vec<String> = Vec::new();
            if prm["runtime"] == false {
                // Startup-only: no value at all is taken while running.
                bad.push(value.to_string().trim_matches('"').to_string());
            } else if value.is_number() {
                bad.extend(["NaN", "inf", "-inf", "abc", ""].map(String::from));
                if value.is_i64() || value.is_u64() {
                    bad.push("1.5".into());
                }
                if let Some(lo) = prm["min"].as_f64() {
                    bad.push(format!("{}", lo - 1.0_f64.max(lo.abs())));
                }
                if let Some(hi) = prm["max"].as_f64() {
                    bad.push(format!("{}", hi + 1.0_f64.max(hi.abs())));
                }
            } else if value.is_boolean() {
                bad.extend(["maybe", "2", ""].map(String::from));
            }
            for v in &bad {
                tried += 1;
                match a.set(m, name, v) {
                    Ok(now) => panic!("{m}.{name} = '{v}' accepted ({prm}): now {now}"),
                    Err(e) => assert!(!e.to_string().is_empty(), "{m}.{name} = '{v}'"),
                }
                if cli_case.is_none() && prm["max"].is_number() && prm["runtime"] == true {
                    cli_case = Some((format!("{m}.{name}"), bad.clone()));
                }
            }
            let now = params(m);
            let same = now["params"]
                .as_array()
                .into_iter()
                .flatten()
                .find(|x| x["name"] == name)
                .map(|x| x["value"].clone());
            assert_eq!(same, Some(value), "{m}.{name} changed by refused sets");
        }
        tried += 1;
        assert!(
            a.set(m, "no_such_param", "1").is_err(),
            "{m}.no_such_param accepted"
        );
    }
    // The CLI says why, names the parameter and fails.
    let (path, values) = cli_case.expect("a runtime parameter with a range");
    for v in values {
        let o = mca()
            .args(["admin", "--prefix", &p, "set", "--", &path, &v])
            .output()
            .expect("mca admin set");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{path} = '{v}' accepted");
        let name = path.rsplit('.').next().unwrap_or_default();
        assert!(err.contains(name), "{path} = '{v}': unclear error '{err}'");
        println!("mca admin set {path} '{v}': {}", err.trim());
    }
    println!("{tried} bad sets refused over {} modules", modules.len());
    drop(a);
    stop(run, &dir);
}

/// Sets the instant its sensor input first turns stale after having been fresh.
struct StaleProbe;

static PROBE_FRESH: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
static PROBE_STALE_NS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

impl mca_core::Module for StaleProbe {
    fn interface(&self) -> mca_core::Interface {
        mca_core::Interface::new().sensor_in(mca_core::EdgeSpec::indexed("d", 1))
    }

    fn sense(
        &mut self,
        _c: &mca_core::Cycle,
        io: &mut mca_core::SenseIo<'_>,
    ) -> Result<(), mca_core::ModuleError> {
        use std::sync::atomic::Ordering::SeqCst;
        if !io.sensor_in.is_stale(0) {
            PROBE_FRESH.store(true, SeqCst);
        } else if PROBE_FRESH.load(SeqCst) && PROBE_STALE_NS.load(SeqCst) == 0 {
            PROBE_STALE_NS.store(mca_runtime::clock::mono_ns(), SeqCst);
        }
        Ok(())
    }
}

/// The issue's bound: a killed part's consumers report stale inputs within three of its cycles.
/// The edge's timeout is 10 s, so only the runtime's check of the producing process (after three
/// producer cycles without an update) can make the input stale before that; the test asserts
/// that mechanism and prints the latency.
#[test]
fn a_killed_producers_input_is_stale_within_three_of_its_cycles() {
    use std::sync::atomic::Ordering::SeqCst;
    let p = prefix("gone");
    let dir = tempdir("gone");
    let config = |consumer: &str| {
        format!(
            r#"[system]
name = "gone"
[parts.prod.threads.main]
cycle = "1ms"
[parts.cons.threads.main]
cycle = "1ms"
[modules.src]
type = "bench.echo"
part = "prod"
[modules.probe]
type = "{consumer}"
part = "cons"
[[edges]]
from = "src.sensor_out"
to = "probe.sensor_in"
stale_after = "10s"
"#
        )
    };
    // The producer's process loads the config with a consumer the mca binary knows; this test
    // runs the consumer in-process with its probe under the same module name and service.
    let path = dir.join("gone.toml");
    std::fs::write(&path, config("bench.ping")).expect("config written");
    let mut producer = mca()
        .arg("part")
        .arg(&path)
        .arg("prod")
        .args(["--prefix", &p])
        .env("MCA_LOG", "warn")
        .spawn()
        .expect("producer part starts");
    let mut reg = mca_core::Registry::new();
    mca_demo_modules::register(&mut reg).expect("demo modules");
    reg.register(mca_core::ModuleDescriptor {
        type_name: "test.stale_probe",
        doc: "records when its input turns stale",
        params: vec![],
        build: |_| Ok(Box::new(StaleProbe)),
    })
    .expect("probe registers");
    let sys = mca_config::load_str("gone.toml", &config("test.stale_probe"), &reg)
        .expect("consumer config");
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let opts = mca_runtime::RunOptions {
        prefix: p.clone(),
        stop: stop.clone(),
        duration: None,
    };
    let consumer = std::thread::spawn(move || {
        mca_runtime::run_part(&sys, "cons", &reg, &opts, |_| {}).map(|_| ())
    });
    let t0 = Instant::now();
    while !PROBE_FRESH.load(SeqCst) && t0.elapsed() < Duration::from_secs(30) {
        std::thread::sleep(Duration::from_millis(5));
    }
    let fresh = PROBE_FRESH.load(SeqCst);
    std::thread::sleep(Duration::from_millis(300));
    let killed_ns = mca_runtime::clock::mono_ns();
    kill(producer.id() as i32, libc::SIGKILL);
    let t1 = Instant::now();
    while PROBE_STALE_NS.load(SeqCst) == 0 && t1.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(1));
    }
    let stale_ns = PROBE_STALE_NS.load(SeqCst);
    // Reap only now: a zombie producer must already count as gone.
    let _ = producer.wait();
    stop.store(true, SeqCst);
    let ran = consumer.join().expect("consumer thread");
    let _ = std::fs::remove_dir_all(&dir);
    mca_runtime::Transport::new(&p)
        .expect("transport")
        .remove_idle_leftovers();
    assert!(fresh, "the consumer never saw the producer's values");
    assert!(ran.is_ok(), "consumer part failed: {:?}", ran.err());
    assert!(
        stale_ns != 0,
        "the input was not stale 5 s after the producer was killed (timeout 10 s): the gone check did not work"
    );
    println!(
        "killed 1 kHz producer: its consumer's input stale {:.2} ms after SIGKILL (three producer cycles = 3 ms, plus one consumer cycle)",
        (stale_ns - killed_ns) as f64 / 1e6
    );
}

/// `mca say TEXT` to the system of `prefix`; it must succeed.
fn say(prefix: &str, text: &str) {
    let said = mca()
        .args(["say", text, "--prefix", prefix])
        .output()
        .expect("mca say");
    assert!(
        said.status.success(),
        "{}",
        String::from_utf8_lossy(&said.stderr)
    );
}
