//! `mca launch [CONFIG]`: start every part of this host as its own process, prefix their logs,
//! restart them per policy, and on Ctrl-C, SIGTERM or `--duration` stop them in order and remove
//! what iceoryx2 left behind.

use std::io::{BufRead, BufReader, Read};
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::process::{Child, Command, ExitCode, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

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
}

/// How long a part gets to stop after SIGTERM before it is killed.
const STOP_GRACE: Duration = Duration::from_secs(3);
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
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let spec = ConfigSpec::parse(args.config.as_deref());
    let sys = spec.load()?;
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
        })
        .collect();
    if parts.is_empty() {
        anyhow::bail!("no parts to start on host {:?}", args.host);
    }
    // Edges crossing hosts need this host's bridge; it restarts always, like a part that must not be missing.
    if let Some(host) = &args.host
        && mca_bridge::has_crossings(&sys)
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
    let deadline = args
        .duration
        .map(|d| Instant::now() + Duration::from_secs_f64(d));

    while !stop.load(Ordering::Relaxed) && deadline.is_none_or(|d| Instant::now() < d) {
        for m in &mut parts {
            supervise(m, &config_arg, &prefix, &transport);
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
    for m in &parts {
        say(&format!(
            "part {}: {} failure(s), {} restart(s){}",
            m.part.name,
            m.failures,
            m.restarts,
            if m.gave_up { ", gave up" } else { "" }
        ));
    }
    Ok(if failures > 0 {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    })
}

fn say(msg: &str) {
    println!("[launch] {msg}");
}

/// Starts a due part, reaps an ended one and schedules its restart per policy.
fn supervise(m: &mut Managed, config: &str, prefix: &str, transport: &Transport) {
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
                say(&format!("part {} ended ({how})", m.part.name));
                m.child = None;
                if failed {
                    m.failures += 1;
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
                    say(&format!(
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
        let args: Vec<&str> = match &m.bridge_host {
            Some(h) => vec!["bridge", config, "--host", h, "--prefix", prefix],
            None => vec!["part", config, &m.part.name, "--prefix", prefix],
        };
        match spawn(&m.part.name, &args) {
            Ok(child) => {
                say(&format!(
                    "started part {} (pid {})",
                    m.part.name,
                    child.id()
                ));
                m.child = Some(child);
                m.next_start = None;
            }
            Err(e) => {
                say(&format!("cannot start part {}: {e}", m.part.name));
                m.failures += 1;
                m.next_start = None;
            }
        }
    }
}

fn spawn(part: &str, args: &[&str]) -> std::io::Result<Child> {
    let exe = std::env::current_exe()?;
    let mut child = Command::new(exe)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        // Own process group: a terminal's Ctrl-C reaches only the launcher, which then stops
        // the parts in order instead of all at once.
        .process_group(0)
        .spawn()?;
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
                Ok(l) => println!("{tag} {l}"),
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
                if !status.success() {
                    m.failures += 1;
                    say(&format!("part {} stopped with {status}", m.part.name));
                } else {
                    say(&format!("part {} stopped", m.part.name));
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
