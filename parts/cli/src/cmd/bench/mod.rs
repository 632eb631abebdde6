//! `mca bench NAME [--json]`: the framework measured against a baseline in the same run.
//! With `--json` every case is one JSON line: `case`, each figure beside its `baseline_` twin,
//! and `ratio_<figure>` = ours / baseline.

use std::process::ExitCode;

mod blackboard;
mod bridge;
mod cycle;
mod edge;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(subcommand)]
    which: Which,
}

#[derive(clap::Subcommand, Debug)]
enum Which {
    /// Ping-pong between two parts through framework modules vs raw iceoryx2 (8 B and 4 KiB, or `--bytes`).
    Edge(edge::Args),
    /// Lateness and rate of a 1 kHz framework thread vs a bare absolute-deadline loop.
    Cycle(cycle::Args),
    /// Write and read latency of 64 B, 64 KiB and 4 MiB blackboards vs raw iceoryx2.
    Blackboard(blackboard::Args),
    /// The reader process of `bench blackboard` (started by it).
    #[command(hide = true)]
    BlackboardPeer(blackboard::PeerArgs),
    /// Ping-pong through two bridges on two simulated hosts vs raw TCP (64 B and 64 KiB, or `--bytes`).
    Bridge(bridge::Args),
    /// The raw TCP echo peer of `bench bridge` (started by it).
    #[command(hide = true)]
    TcpEcho(bridge::EchoArgs),
    /// The raw iceoryx2 echo peer process of `bench edge` (started by it).
    #[command(hide = true)]
    RawEcho(edge::PeerArgs),
    /// The raw iceoryx2 ping peer process of `bench edge` (started by it).
    #[command(hide = true)]
    RawPing(edge::PingArgs),
    /// The framework's ping part of `bench edge` (started by it).
    #[command(hide = true)]
    FrameworkPing(edge::PingArgs),
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    match args.which {
        Which::Edge(a) => edge::run(a),
        Which::Cycle(a) => cycle::run(a),
        Which::RawEcho(a) => edge::raw_echo(a),
        Which::RawPing(a) => edge::raw_ping(a),
        Which::FrameworkPing(a) => edge::framework_ping(a),
        Which::Bridge(a) => bridge::run(a),
        Which::TcpEcho(a) => bridge::tcp_echo(a),
        Which::Blackboard(a) => blackboard::run(a),
        Which::BlackboardPeer(a) => blackboard::peer(a),
    }
}

/// Largest payload of a case: `bench.echo` and `bench.ping` take up to 2^20 elements.
pub(crate) const MAX_BYTES: usize = 8 << 20;

pub(crate) fn parse_bytes(s: &str) -> Result<usize, String> {
    let n: usize = s.trim().parse().map_err(|e| format!("{s:?}: {e}"))?;
    if n == 0 || !n.is_multiple_of(8) || n > MAX_BYTES {
        return Err(format!(
            "{n} bytes: a payload is whole f64 elements, a multiple of 8 from 8 to {MAX_BYTES}"
        ));
    }
    Ok(n)
}

/// A case's name: `8B`, `4KiB`, `64KiB`.
pub(crate) fn case_name(bytes: usize) -> String {
    if bytes >= 1024 && bytes.is_multiple_of(1024) {
        format!("{}KiB", bytes / 1024)
    } else {
        format!("{bytes}B")
    }
}

/// Prints one result line: JSON, or an aligned text row.
pub(crate) fn emit(json: bool, obj: &serde_json::Value) {
    if json {
        println!("{obj}");
    } else if let Some(map) = obj.as_object() {
        let fields: Vec<String> = map
            .iter()
            .map(|(k, v)| match v.as_f64() {
                Some(f) if v.is_f64() => format!("{k}={f:.3}"),
                _ => format!("{k}={v}"),
            })
            .collect();
        println!("{}", fields.join("  "));
    }
}

/// A peer process of a benchmark (this binary with other arguments), stopped with SIGTERM and
/// reaped when dropped.
pub(crate) struct Peer(std::process::Child);

impl Peer {
    fn signal(&self, sig: libc::c_int) {
        // SAFETY: kill(2) on our own child; a child already reaped is not signalled (see
        // `terminate`, which leaves it to `Drop` only after it was waited for).
        unsafe {
            libc::kill(self.0.id() as libc::pid_t, sig);
        }
    }

    /// Stops the peer (SIGSTOP) and returns once it is stopped; an error if it has exited.
    pub(crate) fn pause(&mut self) -> anyhow::Result<()> {
        self.signal(libc::SIGSTOP);
        let mut status = 0;
        // SAFETY: waitpid(2) on our own child; WUNTRACED reports a stop without reaping.
        let r = unsafe { libc::waitpid(self.0.id() as libc::pid_t, &mut status, libc::WUNTRACED) };
        anyhow::ensure!(
            r > 0 && libc::WIFSTOPPED(status),
            "benchmark peer {} ended while it ran (wait status {status:#x})",
            self.0.id()
        );
        Ok(())
    }

    /// Lets a paused peer go on (SIGCONT).
    pub(crate) fn resume(&self) {
        self.signal(libc::SIGCONT);
    }

    /// Ends the peer with SIGTERM and waits for it; an error unless it exits with success.
    pub(crate) fn terminate(&mut self) -> anyhow::Result<()> {
        self.signal(libc::SIGTERM);
        self.resume();
        let status = self.0.wait()?;
        anyhow::ensure!(status.success(), "benchmark peer {}: {status}", self.0.id());
        Ok(())
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            // A paused peer handles the SIGTERM once it goes on.
            self.signal(libc::SIGTERM);
            self.resume();
        }
        let _ = self.0.wait();
    }
}

/// Starts this binary with `args` as a benchmark peer. Its logs are kept to errors: links
/// coming up and going down at the start and end of every case are expected, not news.
pub(crate) fn spawn_peer(args: &[&str]) -> anyhow::Result<Peer> {
    use anyhow::Context;
    let exe = std::env::current_exe()?;
    let mut cmd = std::process::Command::new(exe);
    cmd.args(args)
        .env("MCA_LOG", "error")
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null());
    let child = crate::child::stop_with_parent(&mut cmd)
        .spawn()
        .context("starting a benchmark peer")?;
    Ok(Peer(child))
}

/// The two benchmark modules and their edges (`bench.ping` in part `ping`, `bench.echo` in part
/// `echo`), appended by each benchmark to its own system, parts and hosts.
pub(crate) fn ping_echo_toml(width: usize, rounds: usize) -> String {
    format!(
        r#"[modules.ping]
type = "bench.ping"
part = "ping"
params = {{ width = {width}, rounds = {rounds} }}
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
    )
}

/// Removes what a finished benchmark left in /dev/shm under `prefix` (iceoryx2 keeps a small
/// management segment per prefix; peers stopped mid-run may leave dead nodes), so that repeated
/// runs do not fill shared memory.
pub(crate) fn clean_prefix(prefix: &str) {
    if let Ok(t) = mca_runtime::transport::Transport::new(prefix) {
        t.remove_idle_leftovers();
    }
}

/// Runs part `ping` of `sys` in this process under `prefix` until its `bench.ping` has measured
/// `want` round trips after the first `settle` since its first answer, or `timeout` has passed,
/// then stops it. Returns the round trips in order (the last poll may bring a few more than `want`); fewer than `want` is an error naming `what`.
pub(crate) fn ping_rounds(
    sys: mca_config::System,
    registry: mca_core::Registry,
    prefix: &str,
    settle: std::time::Duration,
    want: usize,
    timeout: std::time::Duration,
    what: &str,
) -> anyhow::Result<Vec<u64>> {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};
    let stop = Arc::new(AtomicBool::new(false));
    let opts = mca_runtime::RunOptions {
        prefix: prefix.to_string(),
        stop: stop.clone(),
        duration: None,
    };
    // Round trips of an earlier case of this process are not this one's.
    let _ = mca_demo_modules::ping_stats();
    let runner =
        std::thread::spawn(move || mca_runtime::run_part(&sys, "ping", &registry, &opts, |_| {}));
    let started = std::time::Instant::now();
    let mut rtts = Vec::new();
    let mut settled_at: Option<std::time::Instant> = None;
    while rtts.len() < want && started.elapsed() < timeout {
        std::thread::sleep(std::time::Duration::from_millis(20));
        let got = mca_demo_modules::ping_stats().rtt_ns;
        // Round trips of the first `settle` after the first answer are discarded whole
        // batches at a time (the ping module hands them over every 20 ms).
        let at = match settled_at {
            Some(at) => at,
            None if got.is_empty() => continue,
            None => *settled_at.insert(std::time::Instant::now() + settle),
        };
        if settle.is_zero() || std::time::Instant::now() > at {
            rtts.extend(got);
        }
    }
    stop.store(true, Ordering::SeqCst);
    let _ = runner.join();
    if rtts.len() < want {
        anyhow::bail!("{what} ping-pong made only {} round trips", rtts.len());
    }
    Ok(rtts)
}

/// The median over block pairs of ours / baseline (`bench edge`, `bench bridge`). A pair ran
/// within a fraction of a second, mostly at one level of the guest, so this shows our own share
/// when the pooled figure falls between the levels of an uneven mix of blocks.
pub(crate) fn paired(ours: &[f64], baseline: &[f64]) -> Option<f64> {
    let mut r: Vec<f64> = ours.iter().zip(baseline).map(|(o, b)| o / b).collect();
    r.sort_by(f64::total_cmp);
    r.get(r.len() / 2).copied()
}

/// A unique prefix per benchmark run so concurrent runs never meet.
pub(crate) fn unique_prefix(what: &str) -> String {
    format!("bench-{what}-{}", std::process::id())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn payload_sizes_are_whole_elements_within_the_modules_limit() {
        assert_eq!(parse_bytes("8"), Ok(8));
        assert_eq!(parse_bytes(" 4096"), Ok(4096));
        assert_eq!(parse_bytes("8388608"), Ok(MAX_BYTES));
        for bad in ["0", "12", "8388616", "-8", "4k", ""] {
            assert!(parse_bytes(bad).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn cases_are_named_in_bytes_or_whole_kibibytes() {
        assert_eq!(case_name(8), "8B");
        assert_eq!(case_name(4096), "4KiB");
        assert_eq!(case_name(1000), "1000B");
        assert_eq!(case_name(1032), "1032B");
        assert_eq!(case_name(8 << 20), "8192KiB");
        assert_eq!(case_name(65_536), "64KiB");
    }
}
