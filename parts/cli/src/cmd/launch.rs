//! `mca launch [CONFIG]`: start every part of this host as its own process, prefix their logs,
//! restart them per policy, and on Ctrl-C, SIGTERM or `--duration` stop them in order and remove
//! what iceoryx2 left behind.
//!
//! Without a config it runs the default robot system and plays the scripted demonstration on it
//! ([`crate::demo`]): part logs then go to the run folder's `run.log` and the terminal shows the
//! demonstration's progress and summary.

use std::fs::File;
use std::io::{BufRead, BufReader, Read, Write};
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitCode, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

use anyhow::Context;

use mca_config::{Part, RestartPolicy};
use mca_runtime::Transport;

use crate::system::{ConfigSpec, default_prefix};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The system config (a path, or embedded:NAME); the embedded default when left out.
    config: Option<String>,
    /// Stop everything after this many seconds.
    #[arg(long)]
    duration: Option<f64>,
    /// iceoryx2 service prefix (default: $MCA_PREFIX or "mca").
    #[arg(long)]
    prefix: Option<String>,
    /// Start only the parts of this host (parts without a host run everywhere).
    #[arg(long)]
    host: Option<String>,
    /// Play this demonstration script (`embedded` = the built-in one, the default without a config).
    #[arg(long, value_name = "FILE")]
    script: Option<String>,
    /// Run the default system without its demonstration.
    #[arg(long, conflicts_with_all = ["script", "interactive"])]
    no_script: bool,
    /// Keep running and let the user talk to the dialog manager and draw on the simulated pad.
    #[arg(long, conflicts_with = "script")]
    interactive: bool,
    /// Run folder for the log, the summary and the plots (default: ./mca-run-YYYYMMDD-HHMMSS).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Override a module parameter: MODULE.PARAM=VALUE (repeatable; passed to every part).
    #[arg(long = "set", value_name = "MODULE.PARAM=VALUE")]
    sets: Vec<String>,
}

/// Where the launcher's and the parts' lines go: the terminal, and the run log when there is one.
struct Sink {
    log: Option<Mutex<File>>,
    /// A demonstration owns the terminal: routine lines go to the log only.
    quiet: bool,
}

static SINK: OnceLock<Sink> = OnceLock::new();

fn emit(line: &str, important: bool) {
    let sink = SINK.get();
    if let Some(Some(log)) = sink.map(|s| s.log.as_ref())
        && let Ok(mut f) = log.lock()
    {
        let _ = writeln!(f, "{line}");
    }
    if important || !sink.is_some_and(|s| s.quiet) {
        println!("{line}");
    }
}

/// Writes the demonstration's progress to the terminal and the run log.
struct Progress;

impl Write for Progress {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if let Some(Some(log)) = SINK.get().map(|s| s.log.as_ref())
            && let Ok(mut f) = log.lock()
        {
            f.write_all(buf)?;
        }
        std::io::stdout().write_all(buf)?;
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        std::io::stdout().flush()
    }
}

enum Driver {
    None,
    Script(crate::demo::script::Script),
    Interactive,
}

fn run_folder(out: Option<PathBuf>) -> anyhow::Result<PathBuf> {
    let dir = match out {
        Some(d) => d,
        None => {
            // Local time is not needed: a sortable UTC stamp names the folder.
            let secs = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs());
            let (d, t) = (secs / 86_400, secs % 86_400);
            let (y, m, day) = civil_from_days(d as i64);
            PathBuf::from(format!(
                "mca-run-{y:04}{m:02}{day:02}-{:02}{:02}{:02}",
                t / 3600,
                t / 60 % 60,
                t % 60
            ))
        }
    };
    std::fs::create_dir_all(&dir)
        .with_context(|| format!("cannot create run folder {}", dir.display()))?;
    Ok(std::path::absolute(&dir).unwrap_or(dir))
}

/// Days since 1970-01-01 to (year, month, day), proleptic Gregorian (H. Hinnant's algorithm).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (yoe + era * 400 + i64::from(m <= 2), m, d)
}

/// How long a part gets to stop after SIGTERM before it is killed. A part stops in well under
/// a second; on a machine overloaded beside real-time threads its normal-priority exit path
/// (threads waking, joining, reporting, ports dropped) took over 3 s, and a kill then counts as
/// a failure and may leave its shared memory to the dead-node cleanup.
const STOP_GRACE: Duration = Duration::from_secs(10);
/// Longest restart backoff.
const MAX_BACKOFF: Duration = Duration::from_secs(10);

struct Managed {
    part: Part,
    /// Set for the host's bridge process, which is managed like a part but runs `mca bridge`.
    bridge_host: Option<String>,
    child: Option<Child>,
    restarts: u32,
    failures: u32,
    next_start: Option<Instant>,
    backoff: Duration,
    gave_up: bool,
    /// When the running child was started: a part that ran healthy for a while gets its restart
    /// count and backoff back, so a long run does not use up `max_restarts` on rare failures.
    started_at: Option<Instant>,
}

/// A part that ran this long before it ended counts as healthy again.
const HEALTHY_RUN: Duration = Duration::from_secs(60);

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let spec = ConfigSpec::parse(args.config.as_deref());
    let mut sys = spec.load()?;
    let driver = if args.interactive {
        Driver::Interactive
    } else {
        match (&args.script, args.config.is_none() && !args.no_script) {
            (Some(s), _) if s == "embedded" => Driver::Script(
                crate::demo::script::parse(
                    crate::demo::script::EMBEDDED,
                    "embedded:demo/script.toml",
                )
                .map_err(anyhow::Error::msg)?,
            ),
            (Some(s), _) => {
                Driver::Script(crate::demo::script::load(Path::new(s)).map_err(anyhow::Error::msg)?)
            }
            (None, true) => Driver::Script(
                crate::demo::script::parse(
                    crate::demo::script::EMBEDDED,
                    "embedded:demo/script.toml",
                )
                .map_err(anyhow::Error::msg)?,
            ),
            (None, false) => Driver::None,
        }
    };
    let mut sets = args.sets.clone();
    let folder = match &driver {
        Driver::None => None,
        _ => Some(run_folder(args.out.clone())?),
    };
    let mut record_file = None;
    if let (Driver::Script(script), Some(folder)) = (&driver, &folder)
        && let Some(m) = &script.demo.record
    {
        let f = folder.join("proactive-run.csv");
        sets.push(format!("{m}.record={}", f.display()));
        record_file = Some(f);
    }
    crate::system::apply_overrides(&mut sys, &sets)?;
    let _ = SINK.set(Sink {
        log: match &folder {
            Some(f) => Some(Mutex::new(File::create(f.join("run.log")).with_context(
                || format!("cannot create {}", f.join("run.log").display()),
            )?)),
            None => None,
        },
        quiet: matches!(driver, Driver::Script(_) | Driver::Interactive),
    });
    let prefix = args.prefix.unwrap_or_else(default_prefix);
    let transport = Transport::new(&prefix)?;
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(sig, stop.clone())?;
    }
    let cleaned = transport.cleanup_dead();
    if cleaned > 0 {
        say(&format!(
            "removed resources of {cleaned} dead iceoryx2 node(s) left by an earlier run"
        ));
    }
    let config_arg = spec.to_arg();
    let mut parts: Vec<Managed> = sys
        .parts_on_host(args.host.as_deref())
        .map(|p| Managed {
            part: sys.parts[p].clone(),
            bridge_host: None,
            child: None,
            restarts: 0,
            failures: 0,
            next_start: Some(Instant::now()),
            backoff: sys.parts[p].backoff,
            gave_up: false,
            started_at: None,
        })
        .collect();
    if parts.is_empty() {
        anyhow::bail!("no parts to start on host {:?}", args.host);
    }
    // Parts on other hosts need this host's bridge (for what crosses, and for the admin tool to
    // reach them); it restarts always, like a part that must not be missing.
    if let Some(host) = &args.host
        && mca_bridge::needs_bridge(&sys)
    {
        let part = Part {
            name: "bridge".into(),
            description: format!("TCP bridge of host {host}"),
            host: Some(host.clone()),
            restart: RestartPolicy::Always,
            max_restarts: u32::MAX,
            backoff: Duration::from_millis(200),
            threads: Vec::new(),
            loc: parts[0].part.loc.clone(),
        };
        let backoff = part.backoff;
        parts.push(Managed {
            part,
            bridge_host: Some(host.clone()),
            child: None,
            restarts: 0,
            failures: 0,
            next_start: Some(Instant::now()),
            backoff,
            gave_up: false,
            started_at: None,
        });
    }
    say(&format!(
        "system '{}' ({}): {} part(s), prefix '{prefix}'{}",
        sys.name,
        sys.description,
        parts.len(),
        args.duration
            .map(|d| format!(", stopping after {d} s"))
            .unwrap_or_default()
    ));
    if let Some(f) = &folder {
        emit(&format!("[launch] run folder {}", f.display()), true);
    }
    let deadline = args
        .duration
        .map(|d| Instant::now() + Duration::from_secs_f64(d));
    let part_names: Vec<String> = parts
        .iter()
        .filter(|m| m.bridge_host.is_none())
        .map(|m| m.part.name.clone())
        .collect();
    let driver_done = Arc::new(AtomicBool::new(false));
    let driver_thread = spawn_driver(
        driver,
        &prefix,
        &part_names,
        stop.clone(),
        driver_done.clone(),
    );

    while !stop.load(Ordering::Relaxed)
        && !driver_done.load(Ordering::Relaxed)
        && deadline.is_none_or(|d| Instant::now() < d)
    {
        for m in &mut parts {
            supervise(m, &config_arg, &prefix, &sets, &transport);
        }
        if parts
            .iter()
            .all(|m| m.child.is_none() && m.next_start.is_none())
        {
            say("every part has ended");
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }

    // Why the run ends, for a demonstration it cuts short (checked before `stop` is set here).
    let cut_by = if stop.load(Ordering::Relaxed) {
        Some("stopped by Ctrl-C or SIGTERM".to_string())
    } else if let (Some(d), Some(secs)) = (deadline, args.duration)
        && Instant::now() >= d
    {
        Some(format!("--duration {secs} s ran out"))
    } else {
        None
    };
    // The demonstration gathers its figures while the parts still run: let it finish first.
    stop.store(true, Ordering::Relaxed);
    let mut outcome = driver_thread.and_then(|t| t.join().ok()).flatten();
    if let Some(o) = &mut outcome
        && let Some(i) = &mut o.interrupted
    {
        i.push_str(": ");
        i.push_str(cut_by.as_deref().unwrap_or("the launch ended"));
    }

    // Stop upper parts first (the reverse of the config order), so lower parts see their
    // commands go stale and reach their safe state while still running.
    say("stopping");
    for m in parts.iter_mut().rev() {
        stop_part(m);
    }
    let cleaned = transport.cleanup_dead();
    if cleaned > 0 {
        say(&format!(
            "removed resources of {cleaned} dead iceoryx2 node(s)"
        ));
    }
    transport.remove_idle_leftovers();
    let failures: u32 = parts.iter().map(|m| m.failures).sum();
    let mut part_lines = Vec::new();
    for m in &parts {
        let l = format!(
            "part {}: {} failure(s), {} restart(s){}",
            m.part.name,
            m.failures,
            m.restarts,
            if m.gave_up { ", gave up" } else { "" }
        );
        say(&l);
        part_lines.push(l);
    }
    let mut demo_failed = false;
    if let (Some(o), Some(folder)) = (&outcome, &folder) {
        demo_failed = o.failed();
        finish_demo(o, folder, record_file.as_deref(), &part_lines);
    }
    Ok(if failures > 0 || demo_failed {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    })
}

/// Writes the summary (terminal, `summary.txt`, `summary.json`) and the proactive plots.
fn finish_demo(
    o: &crate::demo::Outcome,
    folder: &Path,
    record: Option<&Path>,
    part_lines: &[String],
) {
    let mut files = vec!["run.log".to_string()];
    if let Some(run) = record {
        match crate::demo::plot_proactive(run, folder) {
            Ok(written) => {
                files.push("proactive-run.csv".into());
                files.extend(
                    written
                        .iter()
                        .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned())),
                );
            }
            Err(e) => emit(&format!("[launch] no proactive plots: {e:#}"), true),
        }
    }
    let text = crate::demo::summary_text(o, folder, part_lines);
    let mut json = crate::demo::summary_json(o, folder);
    files.extend(["summary.txt".to_string(), "summary.json".to_string()]);
    json["files"] = serde_json::json!(files);
    let _ = std::fs::write(folder.join("summary.txt"), &text);
    let _ = std::fs::write(
        folder.join("summary.json"),
        serde_json::to_string_pretty(&json).unwrap_or_default(),
    );
    for l in text.lines() {
        emit(l, true);
    }
    emit(&format!("  files: {}", files.join(", ")), true);
}

/// Starts the demonstration or the interactive console on its own thread. It returns the
/// outcome (scripts only) and sets `done` when it ends, which ends the launch.
fn spawn_driver(
    driver: Driver,
    prefix: &str,
    parts: &[String],
    stop: Arc<AtomicBool>,
    done: Arc<AtomicBool>,
) -> Option<std::thread::JoinHandle<Option<crate::demo::Outcome>>> {
    let prefix = prefix.to_string();
    let parts = parts.to_vec();
    match driver {
        Driver::None => None,
        Driver::Script(script) => Some(std::thread::spawn(move || {
            let result = (|| -> anyhow::Result<crate::demo::Outcome> {
                let mut d =
                    crate::demo::Director::new(&prefix, &script, &stop, Box::new(Progress))?;
                d.wait_ready(&parts, Duration::from_secs(30))?;
                Ok(d.play())
            })();
            done.store(true, Ordering::Relaxed);
            match result {
                Ok(o) => Some(o),
                // Stopped while it waited for the parts: cut short before the first step.
                Err(_) if stop.load(Ordering::Relaxed) => Some(crate::demo::Outcome {
                    title: script.demo.title.clone(),
                    steps_total: script.steps.len(),
                    interrupted: Some("before the first step".into()),
                    ..Default::default()
                }),
                Err(e) => {
                    emit(&format!("[launch] demonstration failed: {e:#}"), true);
                    Some(crate::demo::Outcome {
                        failed_step: Some(format!("{e:#}")),
                        ..Default::default()
                    })
                }
            }
        })),
        Driver::Interactive => {
            // Not joined: it may sit in a blocking read of the terminal when the run ends.
            std::thread::spawn(move || {
                if let Err(e) = crate::demo::interactive::run(&prefix, &parts, &stop) {
                    emit(&format!("[launch] {e:#}"), true);
                }
                done.store(true, Ordering::Relaxed);
            });
            None
        }
    }
}

fn say(msg: &str) {
    emit(&format!("[launch] {msg}"), false);
}

/// Lines a demonstration's user must see too: a part failed or restarts.
fn alert(msg: &str) {
    emit(&format!("[launch] {msg}"), true);
}

/// Starts a due part, reaps an ended one and schedules its restart per policy.
fn supervise(m: &mut Managed, config: &str, prefix: &str, sets: &[String], transport: &Transport) {
    if let Some(child) = &mut m.child {
        match child.try_wait() {
            Ok(None) => return,
            Ok(Some(status)) => {
                let failed = !status.success();
                let how = match (status.code(), status.signal()) {
                    (Some(c), _) => format!("exit code {c}"),
                    (None, Some(s)) => format!("signal {s}"),
                    _ => "unknown status".into(),
                };
                if failed {
                    alert(&format!("part {} ended ({how})", m.part.name));
                } else {
                    say(&format!("part {} ended ({how})", m.part.name));
                }
                m.child = None;
                if failed {
                    m.failures += 1;
                }
                if m.started_at
                    .take()
                    .is_some_and(|t| t.elapsed() >= HEALTHY_RUN)
                {
                    m.restarts = 0;
                    m.backoff = m.part.backoff;
                }
                // A killed part cannot clean up its shared memory: do it before anyone reuses it.
                transport.cleanup_dead();
                let restart = match m.part.restart {
                    RestartPolicy::Never => false,
                    RestartPolicy::OnFailure => failed,
                    RestartPolicy::Always => true,
                };
                if restart && m.restarts < m.part.max_restarts {
                    m.restarts += 1;
                    alert(&format!(
                        "restarting {} in {} ms (restart {} of {})",
                        m.part.name,
                        m.backoff.as_millis(),
                        m.restarts,
                        m.part.max_restarts
                    ));
                    m.next_start = Some(Instant::now() + m.backoff);
                    m.backoff = (m.backoff * 2).min(MAX_BACKOFF);
                } else {
                    if restart {
                        say(&format!(
                            "part {} reached max_restarts ({}); not restarting",
                            m.part.name, m.part.max_restarts
                        ));
                        m.gave_up = true;
                    }
                    m.next_start = None;
                }
            }
            Err(e) => say(&format!("cannot query part {}: {e}", m.part.name)),
        }
        return;
    }
    if m.next_start.is_some_and(|t| Instant::now() >= t) {
        let mut args: Vec<&str> = match &m.bridge_host {
            Some(h) => vec!["bridge", config, "--host", h, "--prefix", prefix],
            None => vec!["part", config, &m.part.name, "--prefix", prefix],
        };
        if m.bridge_host.is_none() {
            for s in sets {
                args.extend(["--set", s]);
            }
        }
        match spawn(&m.part.name, &args) {
            Ok(child) => {
                say(&format!(
                    "started part {} (pid {})",
                    m.part.name,
                    child.id()
                ));
                m.child = Some(child);
                m.next_start = None;
                m.started_at = Some(Instant::now());
            }
            Err(e) => {
                m.failures += 1;
                // A failed spawn (the binary being replaced, too many processes) is a failure
                // like any other: the restart policy decides whether to try again.
                let again = !matches!(m.part.restart, RestartPolicy::Never)
                    && m.restarts < m.part.max_restarts;
                if again {
                    m.restarts += 1;
                    alert(&format!(
                        "cannot start part {}: {e}; trying again in {} ms (restart {} of {})",
                        m.part.name,
                        m.backoff.as_millis(),
                        m.restarts,
                        m.part.max_restarts
                    ));
                    m.next_start = Some(Instant::now() + m.backoff);
                    m.backoff = (m.backoff * 2).min(MAX_BACKOFF);
                } else {
                    alert(&format!("cannot start part {}: {e}", m.part.name));
                    m.next_start = None;
                }
            }
        }
    }
}

fn spawn(part: &str, args: &[&str]) -> std::io::Result<Child> {
    let exe = std::env::current_exe()?;
    let mut cmd = Command::new(exe);
    cmd.args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        // Own process group: a terminal's Ctrl-C reaches only the launcher, which then stops
        // the parts in order instead of all at once.
        .process_group(0);
    // A launcher killed outright takes its parts down with it (spawned from its main loop).
    let mut child = crate::child::stop_with_parent(&mut cmd).spawn()?;
    if let Some(out) = child.stdout.take() {
        forward(part, out);
    }
    if let Some(err) = child.stderr.take() {
        forward(part, err);
    }
    Ok(child)
}

/// Copies a child's output line by line with the part name in front.
fn forward(part: &str, stream: impl Read + Send + 'static) {
    let tag = format!("[{part}]");
    std::thread::spawn(move || {
        for line in BufReader::new(stream).lines() {
            match line {
                Ok(l) => emit(&format!("{tag} {l}"), false),
                Err(_) => break,
            }
        }
    });
}

fn stop_part(m: &mut Managed) {
    let Some(mut child) = m.child.take() else {
        return;
    };
    // SAFETY: kill(2) on the pid of a child we own and have not reaped.
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGTERM);
    }
    let until = Instant::now() + STOP_GRACE;
    loop {
        match child.try_wait() {
            Ok(Some(status)) => {
                use std::os::unix::process::ExitStatusExt;
                if status.success() {
                    say(&format!("part {} stopped", m.part.name));
                } else if status.signal() == Some(libc::SIGTERM) {
                    // Still starting, it had no handler yet: the SIGTERM sent here ended it, as
                    // asked. What it left in shared memory goes with the dead-node cleanup.
                    say(&format!(
                        "part {} stopped by SIGTERM before its start was done",
                        m.part.name
                    ));
                } else {
                    m.failures += 1;
                    say(&format!("part {} stopped with {status}", m.part.name));
                }
                return;
            }
            Ok(None) if Instant::now() < until => std::thread::sleep(Duration::from_millis(10)),
            _ => {
                say(&format!(
                    "part {} did not stop within {} s; killing it",
                    m.part.name,
                    STOP_GRACE.as_secs()
                ));
                let _ = child.kill();
                let _ = child.wait();
                m.failures += 1;
                return;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn managed(child: Child) -> Managed {
        Managed {
            part: Part {
                name: "p".into(),
                description: String::new(),
                host: None,
                restart: RestartPolicy::Never,
                max_restarts: 0,
                backoff: Duration::from_millis(100),
                threads: Vec::new(),
                loc: mca_config::Loc {
                    file: Arc::new(PathBuf::from("test.toml")),
                    line: 1,
                    column: 1,
                },
            },
            bridge_host: None,
            child: Some(child),
            restarts: 0,
            failures: 0,
            next_start: None,
            backoff: Duration::from_millis(100),
            gave_up: false,
            started_at: None,
        }
    }

    /// A shell that has its TERM trap in place (it says so on stdout) and then waits.
    fn trapping(exit_code: i32) -> Child {
        let mut child = Command::new("sh")
            .arg("-c")
            .arg(format!(
                "trap 'exit {exit_code}' TERM; echo ready; while :; do sleep 0.05; done"
            ))
            .stdout(Stdio::piped())
            .spawn()
            .expect("sh starts");
        let mut line = String::new();
        let out = child.stdout.take().expect("piped stdout");
        BufReader::new(out)
            .read_line(&mut line)
            .expect("ready line");
        assert_eq!(line.trim(), "ready");
        child
    }

    /// The three ways a part can end when the launcher stops it: cleanly, by the stop's own
    /// SIGTERM because it had no handler yet (still starting), or with an error.
    #[test]
    fn stop_counts_only_a_failed_exit_as_a_failure() {
        let mut clean = managed(trapping(0));
        stop_part(&mut clean);
        assert_eq!((clean.failures, clean.child.is_none()), (0, true));

        // Like a part killed before it installed its handler: SIGTERM's default action.
        let sleeper = Command::new("sleep")
            .arg("30")
            .spawn()
            .expect("sleep starts");
        let mut starting = managed(sleeper);
        stop_part(&mut starting);
        assert_eq!((starting.failures, starting.child.is_none()), (0, true));

        let mut failing = managed(trapping(3));
        stop_part(&mut failing);
        assert_eq!((failing.failures, failing.child.is_none()), (1, true));
    }
}
