//! `mca bench edge`: one-way latency (round trip / 2) of raw iceoryx2 ping-pong between two
//! processes against the same ping-pong through `bench.ping` and `bench.echo` modules in two
//! parts, both spinning. Targets: `ratio_p50` <= 1.10, `ratio_p99` <= 1.20.
//!
//! Both pairs of processes live for the whole case and take turns in short windows: the pair
//! whose turn it is not is stopped (SIGSTOP), so it takes no CPU time, and resumed (SIGCONT)
//! for its next window. This project's guests change speed level every few seconds, by up to
//! 2x, whatever runs on them; windows of a few milliseconds put both sides at the same levels
//! in the same proportions, which blocks of fresh processes a third of a second apart did not.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::Context;
use mca_runtime::clock::mono_ns;
use mca_runtime::stats::percentile;
use mca_runtime::{Transport, rawbench};

use super::{
    Peer, case_name, clean_prefix, emit, paired, parse_bytes, ping_echo_toml, spawn_peer,
    unique_prefix,
};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Print one JSON object per case.
    #[arg(long)]
    json: bool,
    /// Windows per case and side. The two sides take turns, ABBA (raw, ours, ours, raw, ...),
    /// so whatever the side that runs second inherits from the first falls on both alike.
    #[arg(long, default_value_t = 300, value_parser = clap::value_parser!(u16).range(1..))]
    windows: u16,
    /// Milliseconds each window lasts.
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u64).range(1..=10_000))]
    window_ms: u64,
    /// Microseconds at the start of every window whose round trips are dropped: the side's
    /// processes are back on their CPUs and its data back in their caches by then.
    #[arg(long, default_value_t = 1000)]
    guard_us: u64,
    /// Milliseconds each side runs alone after it started (peers connecting, first samples,
    /// page faults), measured by neither side.
    #[arg(long, default_value_t = 200)]
    settle_ms: u64,
    /// CPUs of the ping and the echo thread, both sides alike: `PING,ECHO`, `auto` (the first
    /// two CPUs this process may use, unpinned if fewer) or `none`.
    #[arg(long, default_value = "auto", value_parser = parse_pin)]
    pin: Pin,
    /// Payload sizes to measure, in bytes, comma-separated: each a multiple of 8 (whole f64
    /// elements), 8 B to 8 MiB.
    #[arg(long, value_delimiter = ',', default_value = "8,4096", value_parser = parse_bytes)]
    bytes: Vec<usize>,
}

#[derive(Clone, Copy, Debug)]
enum Pin {
    Auto,
    None,
    Cpus(usize, usize),
}

fn parse_pin(s: &str) -> Result<Pin, String> {
    match s {
        "auto" => Ok(Pin::Auto),
        "none" => Ok(Pin::None),
        _ => {
            let (a, b) = s
                .split_once(',')
                .ok_or("expected PING,ECHO (two CPU numbers), auto or none")?;
            let n = |v: &str| v.trim().parse::<usize>().map_err(|e| format!("{v:?}: {e}"));
            Ok(Pin::Cpus(n(a)?, n(b)?))
        }
    }
}

impl Pin {
    fn resolve(self) -> anyhow::Result<Option<(usize, usize)>> {
        Ok(match self {
            Pin::None => None,
            Pin::Cpus(a, b) => Some((a, b)),
            Pin::Auto => {
                let cpus = mca_runtime::clock::allowed_cpus().map_err(|e| anyhow::anyhow!(e))?;
                match cpus[..] {
                    [a, b, ..] => Some((a, b)),
                    _ => None,
                }
            }
        })
    }
}

#[derive(clap::Args, Debug)]
pub struct PeerArgs {
    #[arg(long)]
    prefix: String,
    #[arg(long)]
    width: usize,
    #[arg(long)]
    cpu: Option<usize>,
}

/// The ping peers: each pings until SIGTERM, then writes its round trips to `out`.
#[derive(clap::Args, Debug)]
pub struct PingArgs {
    #[arg(long)]
    prefix: String,
    /// The raw ping: payload width in elements.
    #[arg(long)]
    width: Option<usize>,
    #[arg(long)]
    cpu: Option<usize>,
    /// The framework ping: the config whose part `ping` to run.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Round trips to make room for before the first ping (both pings alike).
    #[arg(long, default_value_t = 0)]
    capacity: usize,
    #[arg(long)]
    out: PathBuf,
}

/// What every peer process does first: a stop flag that SIGTERM sets, and this thread on `cpu`
/// (the framework ping's CPUs are in its config: `None`).
fn peer_start(cpu: Option<usize>) -> anyhow::Result<Arc<AtomicBool>> {
    let stop = rawbench::stop_flag();
    signal_hook::flag::register(signal_hook::consts::SIGTERM, stop.clone())?;
    if let Some(c) = cpu {
        mca_runtime::clock::pin_to_cpu(c).map_err(|e| anyhow::anyhow!("pin to cpu {c}: {e}"))?;
    }
    Ok(stop)
}

/// Runs the raw echo until SIGTERM.
pub fn raw_echo(a: PeerArgs) -> anyhow::Result<ExitCode> {
    let stop = peer_start(a.cpu)?;
    let t = Transport::new(&a.prefix)?;
    rawbench::raw_echo(&t, a.width, &stop)?;
    Ok(ExitCode::SUCCESS)
}

/// Runs the raw ping until SIGTERM, then writes its round trips.
pub fn raw_ping(a: PingArgs) -> anyhow::Result<ExitCode> {
    let width = a.width.context("--width")?;
    let stop = peer_start(a.cpu)?;
    let t = Transport::new(&a.prefix)?;
    let anchor = Anchor::now();
    let r = rawbench::raw_ping(&t, width, a.capacity, &stop)?;
    write_rounds(&a.out, &anchor, &r.rtt_ns, &r.end)?;
    Ok(ExitCode::SUCCESS)
}

/// Runs part `ping` of the config (its `bench.ping` module) until SIGTERM, then writes the
/// module's round trips. Nothing collects them while it runs: the raw ping has no such thread.
pub fn framework_ping(a: PingArgs) -> anyhow::Result<ExitCode> {
    let stop = peer_start(None)?;
    let config = a.config.context("--config")?;
    let registry = crate::registry::registry()?;
    let sys = mca_config::load(&config, &registry).map_err(|e| anyhow::anyhow!("{e}"))?;
    let opts = mca_runtime::RunOptions {
        prefix: a.prefix.clone(),
        stop,
        duration: None,
    };
    mca_demo_modules::reserve_ping_stats(a.capacity);
    let anchor = Anchor::now();
    mca_runtime::run_part(&sys, "ping", &registry, &opts, |_| {})?;
    // The part has stopped and dropped its modules: every round trip is handed over.
    let s = mca_demo_modules::ping_stats();
    write_rounds(&a.out, &anchor, &s.rtt_ns, &s.end)?;
    Ok(ExitCode::SUCCESS)
}

/// An `Instant` and the monotonic clock in ns read together: `Instant` is CLOCK_MONOTONIC on
/// Linux, so ends recorded as `Instant`s in one process become times every process agrees on.
struct Anchor {
    at: Instant,
    ns: u64,
}

impl Anchor {
    fn now() -> Anchor {
        Anchor {
            at: Instant::now(),
            ns: mono_ns(),
        }
    }

    fn ns(&self, t: Instant) -> u64 {
        self.ns + t.saturating_duration_since(self.at).as_nanos() as u64
    }
}

/// Round trips as little-endian pairs of u64: end (monotonic ns), duration (ns).
fn write_rounds(out: &Path, anchor: &Anchor, rtt: &[u64], end: &[Instant]) -> anyhow::Result<()> {
    let mut bytes = Vec::with_capacity(rtt.len() * 16);
    for (r, e) in rtt.iter().zip(end) {
        bytes.extend_from_slice(&anchor.ns(*e).to_le_bytes());
        bytes.extend_from_slice(&r.to_le_bytes());
    }
    std::fs::write(out, bytes).with_context(|| format!("writing {}", out.display()))
}

/// Reads what [`write_rounds`] wrote: (end, duration) pairs.
fn read_rounds(path: &Path) -> anyhow::Result<Vec<(u64, u64)>> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    anyhow::ensure!(
        bytes.len().is_multiple_of(16),
        "{}: {} bytes, not whole (end, duration) pairs",
        path.display(),
        bytes.len()
    );
    let word = |b: &[u8]| {
        let mut w = [0; 8];
        w.copy_from_slice(b);
        u64::from_le_bytes(w)
    };
    Ok(bytes
        .chunks_exact(16)
        .map(|c| (word(&c[..8]), word(&c[8..])))
        .collect())
}

fn config(width: usize, rounds: usize, pin: Option<(usize, usize)>) -> String {
    let (ping_cpu, echo_cpu) = match pin {
        Some((p, e)) => (format!("cpu = {p}\n"), format!("cpu = {e}\n")),
        None => (String::new(), String::new()),
    };
    format!(
        "[system]\nname = \"bench-edge\"\n[parts.ping.threads.main]\ncycle = \"input\"\n{ping_cpu}\
         [parts.echo.threads.main]\ncycle = \"input\"\n{echo_cpu}"
    ) + &ping_echo_toml(width, rounds)
}

/// One side of a case: its ping and echo processes, and the windows it ran in.
struct Side {
    ping: Peer,
    echo: Peer,
    out: PathBuf,
    windows: Vec<(u64, u64)>,
}

impl Side {
    /// A side whose echo and ping were just started: it runs alone for `settle`, then waits
    /// stopped for its first window.
    fn settled(echo: Peer, ping: Peer, out: PathBuf, settle: Duration) -> anyhow::Result<Side> {
        let mut side = Side {
            ping,
            echo,
            out,
            windows: Vec::new(),
        };
        std::thread::sleep(settle);
        side.pause()?;
        Ok(side)
    }

    /// Stops both processes and waits until they are stopped: the ping first, so that its
    /// last ping may still be answered, the echo then.
    fn pause(&mut self) -> anyhow::Result<()> {
        self.ping.pause()?;
        self.echo.pause()
    }

    fn resume(&mut self) {
        self.echo.resume();
        self.ping.resume();
    }

    /// One window: resumed, `len` later stopped again; the window is recorded.
    fn window(&mut self, len: Duration) -> anyhow::Result<()> {
        self.resume();
        let from = mono_ns();
        std::thread::sleep(len);
        let to = mono_ns();
        self.windows.push((from, to));
        self.pause()
    }

    /// Ends the ping, then the echo (when the side is dropped on return); the round trips of
    /// every window, as [`in_windows`] keeps them.
    fn finish(mut self, guard: u64) -> anyhow::Result<Windows> {
        self.resume();
        self.ping.terminate()?;
        Ok(in_windows(&read_rounds(&self.out)?, &self.windows, guard))
    }
}

/// The round trips of each window of a side, in ns.
type Windows = Vec<Vec<u64>>;

/// The round trips of every window, in ns: those wholly inside it that started at least
/// `guard` ns after it began. `rounds` are (end, duration) in the order they ended.
fn in_windows(rounds: &[(u64, u64)], windows: &[(u64, u64)], guard: u64) -> Windows {
    windows
        .iter()
        .map(|&(from, to)| {
            let first = rounds.partition_point(|&(end, _)| end <= from + guard);
            rounds[first..]
                .iter()
                .take_while(|&&(end, _)| end <= to)
                .filter(|&&(end, rtt)| end.saturating_sub(rtt) >= from + guard)
                .map(|&(_, rtt)| rtt)
                .collect()
        })
        .collect()
}

/// Runs one case; the round trips of every window, raw side first.
fn measure(
    width: usize,
    a: &Args,
    pin: Option<(usize, usize)>,
    prefix: &str,
    dir: &Path,
    stop: &AtomicBool,
) -> anyhow::Result<(Windows, Windows)> {
    let settle = Duration::from_millis(a.settle_ms);
    let w = width.to_string();
    let (ping_cpu, echo_cpu) = (pin.map(|p| p.0.to_string()), pin.map(|p| p.1.to_string()));
    let peer = |args: &[&str], cpu: &Option<String>| {
        let mut args = args.to_vec();
        if let Some(c) = cpu {
            args.extend(["--cpu", c]);
        }
        spawn_peer(&args)
    };

    // Room for every round trip at up to 3 per microsecond (one way ~170 ns, faster than any
    // level seen), so that neither ping grows its vectors while it is measured.
    let capacity = ((u64::from(a.windows) * a.window_ms + a.settle_ms) * 3_000).to_string();
    // Each side starts and settles alone, then waits stopped for its first window.
    let raw_out = dir.join(format!("raw-{width}.rtt"));
    let raw_out_s = raw_out.display().to_string();
    let echo = peer(
        &["bench", "raw-echo", "--prefix", prefix, "--width", &w],
        &echo_cpu,
    )?;
    let ping = peer(
        &[
            "bench",
            "raw-ping",
            "--prefix",
            prefix,
            "--width",
            &w,
            "--out",
            &raw_out_s,
            "--capacity",
            &capacity,
        ],
        &ping_cpu,
    )?;
    let mut raw = Side::settled(echo, ping, raw_out, settle)?;

    let path = dir.join(format!("edge-{width}.toml"));
    std::fs::write(&path, config(width, 0, pin))?;
    let path_s = path.display().to_string();
    let ours_out = dir.join(format!("ours-{width}.rtt"));
    let ours_out_s = ours_out.display().to_string();
    // The framework's CPUs are in its config.
    let echo = peer(&["part", &path_s, "echo", "--prefix", prefix], &None)?;
    let ping = peer(
        &[
            "bench",
            "framework-ping",
            "--config",
            &path_s,
            "--prefix",
            prefix,
            "--out",
            &ours_out_s,
            "--capacity",
            &capacity,
        ],
        &None,
    )?;
    let mut ours = Side::settled(echo, ping, ours_out, settle)?;

    let len = Duration::from_millis(a.window_ms);
    for i in 0..a.windows {
        // Stopped peers would not act on a signal to the group until resumed: end them here
        // (dropping a side resumes and ends its processes).
        anyhow::ensure!(!stop.load(Ordering::Relaxed), "interrupted");
        if i % 2 == 0 {
            raw.window(len)?;
            ours.window(len)?;
        } else {
            ours.window(len)?;
            raw.window(len)?;
        }
    }
    // The raw side ends first, so its echo no longer spins when the framework's ping ends and
    // writes.
    let guard = a.guard_us * 1000;
    Ok((raw.finish(guard)?, ours.finish(guard)?))
}

/// One-way figure `q` of a window's round trips (0 for a window without any).
fn one_way(rtts: &[u64], q: f64) -> f64 {
    if rtts.is_empty() {
        return 0.0;
    }
    percentile(rtts, q) as f64 / 2.0
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        a.guard_us < a.window_ms * 1000,
        "--guard-us {} leaves nothing of a {} ms window",
        a.guard_us,
        a.window_ms
    );
    let mut all_met = true;
    let pin = a.pin.resolve()?;
    let dir = std::env::temp_dir().join(format!("mca-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    // Ctrl-C or SIGTERM ends the run between two windows, so no peer is left stopped.
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, stop.clone())?;
    }
    let r = cases(&a, pin, &dir, &stop, &mut all_met);
    let _ = std::fs::remove_dir_all(&dir);
    r?;
    Ok(if all_met {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(2)
    })
}

fn cases(
    a: &Args,
    pin: Option<(usize, usize)>,
    dir: &Path,
    stop: &AtomicBool,
    all_met: &mut bool,
) -> anyhow::Result<()> {
    for &bytes in &a.bytes {
        let (case, width) = (case_name(bytes), bytes / 8);
        let prefix = unique_prefix(&format!("edge{width}"));
        let r = measure(width, a, pin, &prefix, dir, stop);
        clean_prefix(&prefix);
        let (raw_w, our_w) = r?;
        let (raw, ours) = (raw_w.concat(), our_w.concat());
        anyhow::ensure!(
            !raw.is_empty() && !ours.is_empty(),
            "{case}: no round trips measured (raw {}, framework {})",
            raw.len(),
            ours.len()
        );
        let (p50, p99) = (one_way(&ours, 0.5), one_way(&ours, 0.99));
        let (b50, b99) = (one_way(&raw, 0.5), one_way(&raw, 0.99));
        // Beside the pooled figures (which the targets are about): `paired` per figure, over
        // the window pairs in which both sides made round trips.
        let both: Vec<(&Vec<u64>, &Vec<u64>)> = our_w
            .iter()
            .zip(&raw_w)
            .filter(|(o, r)| !o.is_empty() && !r.is_empty())
            .collect();
        let pairs = |q: f64| {
            let ours: Vec<f64> = both.iter().map(|(o, _)| one_way(o, q)).collect();
            let raw: Vec<f64> = both.iter().map(|(_, r)| one_way(r, q)).collect();
            paired(&ours, &raw)
        };
        let per_window =
            |w: &[Vec<u64>], q: f64| w.iter().map(|v| one_way(v, q)).collect::<Vec<_>>();
        let counts = |w: &[Vec<u64>]| w.iter().map(Vec::len).collect::<Vec<_>>();
        let met = p50 / b50 <= 1.10 && p99 / b99 <= 1.20;
        *all_met &= met;
        emit(
            a.json,
            &serde_json::json!({
                "case": case,
                "bytes": width * 8,
                "p50_ns": p50, "baseline_p50_ns": b50, "ratio_p50": p50 / b50,
                "p99_ns": p99, "baseline_p99_ns": b99, "ratio_p99": p99 / b99,
                "samples": ours.len(), "baseline_samples": raw.len(),
                "windows": a.windows, "window_ms": a.window_ms, "guard_us": a.guard_us,
                "pin": pin.map(|(p, e)| [p, e]), "settle_ms": a.settle_ms,
                "window_samples": counts(&our_w), "baseline_window_samples": counts(&raw_w),
                "window_p50_ns": per_window(&our_w, 0.5),
                "baseline_window_p50_ns": per_window(&raw_w, 0.5),
                "window_p99_ns": per_window(&our_w, 0.99),
                "baseline_window_p99_ns": per_window(&raw_w, 0.99),
                "paired_ratio_p50": pairs(0.5), "paired_ratio_p99": pairs(0.99),
                "target_ratio_p50": 1.10, "target_ratio_p99": 1.20, "target_met": met,
            }),
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_window_keeps_the_round_trips_wholly_inside_it_after_its_guard() {
        // (end, duration): one spanning the pause before the window, one in the guard, two
        // inside, one ending after the window, one in the next window.
        let rounds = [
            (1_050, 100),
            (1_015, 10),
            (1_030, 10),
            (1_090, 20),
            (1_210, 30),
            (2_050, 20),
        ];
        let mut sorted = rounds.to_vec();
        sorted.sort_unstable();
        let windows = [(1_000, 1_200), (2_000, 2_100)];
        let got = in_windows(&sorted, &windows, 10);
        // The one ending at 1_015 started at 1_005, inside the guard; 1_030 started at 1_020,
        // after it; 1_050 started at 950, before the window; 1_210 ended after it.
        assert_eq!(got, vec![vec![10, 20], vec![20]]);
    }

    #[test]
    fn round_trips_survive_the_file_between_the_processes() {
        let dir = std::env::temp_dir().join(format!("mca-ut-rounds-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let path = dir.join("r.rtt");
        let anchor = Anchor::now();
        let ends = [
            anchor.at + Duration::from_nanos(5),
            anchor.at + Duration::from_micros(7),
        ];
        write_rounds(&path, &anchor, &[300, 400], &ends).expect("written");
        let got = read_rounds(&path).expect("read back");
        assert_eq!(got, vec![(anchor.ns + 5, 300), (anchor.ns + 7_000, 400)]);
        // A truncated file is an error naming it, not a panic or a short read.
        let bytes = std::fs::read(&path).expect("bytes");
        std::fs::write(&path, &bytes[..20]).expect("truncated");
        let e = read_rounds(&path).expect_err("truncated").to_string();
        assert!(e.contains("r.rtt") && e.contains("20 bytes"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
