//! `mca bench bridge`: ping-pong over raw TCP (TCP_NODELAY, loopback, two processes) against the
//! same ping-pong between two parts on two simulated hosts (own iceoryx2 prefixes) carried by
//! two bridges (plain TCP on loopback), for 64 B and 64 KiB samples: `bench.ping` and
//! `bench.echo`, as in `mca bench edge`, in input-triggered threads that yield the core between
//! polls (`spin = "0us"`), since four pollers share two cores here.
//!
//! Latency is one way (round trip / 2). Throughput is the ping-pong's payload rate: bytes carried
//! in both directions over the summed round-trip time. Targets: `ratio_p50` <= 1.10,
//! `ratio_throughput` >= 0.80.

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context;
use mca_runtime::clock::mono_ns;
use mca_runtime::stats::percentile;

use super::{
    case_name, clean_prefix, emit, paired, parse_bytes, ping_echo_toml, ping_rounds, spawn_peer,
    unique_prefix,
};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Print one JSON object per case.
    #[arg(long)]
    json: bool,
    /// Measured round trips per case and side, in all blocks together.
    #[arg(long, default_value_t = 10_000)]
    rounds: usize,
    /// Blocks per case: raw TCP and the bridged path take turns this many times, each block
    /// with fresh processes, so a change of the guest's state between blocks hits both alike.
    #[arg(long, default_value_t = 6, value_parser = clap::value_parser!(u16).range(1..))]
    blocks: u16,
    /// Round trips discarded at the start of every block.
    #[arg(long, default_value_t = 500)]
    warmup: usize,
    /// The hosts' `hot` setting (how long a bridge polls after a frame before it naps), to
    /// see what a setting costs in latency; the config's default (2ms) when absent.
    #[arg(long)]
    hot: Option<String>,
    /// Payload sizes to measure, in bytes, comma-separated: each a multiple of 8 (whole f64
    /// elements), 8 B to 8 MiB. The throughput target applies to sizes from 64 KiB.
    #[arg(long, value_delimiter = ',', default_value = "64,65536", value_parser = parse_bytes)]
    bytes: Vec<usize>,
}

#[derive(clap::Args, Debug)]
pub struct EchoArgs {
    /// Where the benchmark listens.
    #[arg(long)]
    addr: String,
    /// Bytes per message.
    #[arg(long)]
    bytes: usize,
}

/// The raw TCP echo peer: connects, then returns every message of `bytes` until the socket closes.
pub fn tcp_echo(a: EchoArgs) -> anyhow::Result<ExitCode> {
    let mut s = TcpStream::connect(&a.addr).with_context(|| format!("connecting to {}", a.addr))?;
    s.set_nodelay(true)?;
    let mut buf = vec![0u8; a.bytes];
    while s.read_exact(&mut buf).is_ok() {
        if s.write_all(&buf).is_err() {
            break;
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn raw_case(bytes: usize, a: &Args, rounds: usize) -> anyhow::Result<Vec<u64>> {
    let l = TcpListener::bind("127.0.0.1:0")?;
    let addr = l.local_addr()?.to_string();
    let _peer = spawn_peer(&[
        "bench",
        "tcp-echo",
        "--addr",
        &addr,
        "--bytes",
        &bytes.to_string(),
    ])?;
    let (mut s, _) = l.accept()?;
    s.set_nodelay(true)?;
    let out = vec![7u8; bytes];
    let mut back = vec![0u8; bytes];
    let mut rtts = Vec::with_capacity(rounds);
    for i in 0..rounds + a.warmup {
        let t = mono_ns();
        s.write_all(&out)?;
        s.read_exact(&mut back)?;
        if i >= a.warmup {
            rtts.push(mono_ns() - t);
        }
    }
    Ok(rtts)
}

fn free_port() -> anyhow::Result<u16> {
    Ok(TcpListener::bind("127.0.0.1:0")?.local_addr()?.port())
}

fn config(width: usize, rounds: usize, hot: Option<&str>) -> anyhow::Result<String> {
    let (pa, pb) = (free_port()?, free_port()?);
    // Through toml's own quoting, so any text reaches the config checker as one value.
    let hot = hot.map_or(String::new(), |h| {
        format!("hot = {}\n", toml::Value::String(h.to_string()))
    });
    Ok(format!(
        r#"[system]
name = "bench-bridge"
[hosts.a]
address = "127.0.0.1:{pa}"
{hot}[hosts.b]
address = "127.0.0.1:{pb}"
{hot}[parts.ping]
host = "a"
[parts.ping.threads.main]
cycle = "input"
spin = "0us"
[parts.echo]
host = "b"
[parts.echo.threads.main]
cycle = "input"
spin = "0us"
"#
    ) + &ping_echo_toml(width, rounds))
}

/// The bridged case: `bench.ping` in part `ping` on host a (in this process), `bench.echo` in
/// part `echo` on host b (its own process), one bridge per host.
fn bridge_case(bytes: usize, a: &Args, rounds: usize) -> anyhow::Result<Vec<u64>> {
    let width = bytes / 8;
    let dir = std::env::temp_dir().join(format!("mca-bench-bridge-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let path = dir.join(format!("bridge-{bytes}.toml"));
    // No limit on the ping side: a round lost while the links come up must not leave the run
    // one short.
    std::fs::write(&path, config(width, 0, a.hot.as_deref())?)?;
    let path_s = path.display().to_string();
    let registry = crate::registry::registry()?;
    let sys = mca_config::load(&path, &registry).map_err(|e| anyhow::anyhow!("{e}"))?;
    let base = unique_prefix(&format!("bridge{bytes}"));
    let (pa, pb) = (format!("{base}-a"), format!("{base}-b"));
    let result = bridged_rounds(sys, registry, &path_s, &pa, &pb, a, rounds);
    let _ = std::fs::remove_dir_all(&dir);
    clean_prefix(&pa);
    clean_prefix(&pb);
    result
}

/// Runs the parts and bridges of the bridged case; every process is stopped when it returns.
fn bridged_rounds(
    sys: mca_config::System,
    registry: mca_core::Registry,
    path_s: &str,
    pa: &str,
    pb: &str,
    a: &Args,
    rounds: usize,
) -> anyhow::Result<Vec<u64>> {
    let _echo = spawn_peer(&["part", path_s, "echo", "--prefix", pb])?;
    let _bridge_b = spawn_peer(&["bridge", path_s, "--host", "b", "--prefix", pb])?;
    let _bridge_a = spawn_peer(&["bridge", path_s, "--host", "a", "--prefix", pa])?;
    let want = rounds + a.warmup;
    let mut rtts = ping_rounds(
        sys,
        registry,
        pa,
        Duration::ZERO,
        want,
        Duration::from_secs(180),
        "bridged",
    )?;
    rtts.truncate(want);
    Ok(rtts.split_off(a.warmup))
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let mut all_met = true;
    for &bytes in &a.bytes {
        let case = case_name(bytes);
        // Alternate baseline and bridge block by block: raw TCP on this guest moves between
        // states (a same-core hand-off of ~2.5 us, ~11 us, an idle-core wake-up of ~35 us one
        // way) within minutes, and only many turns give both sides the same mix.
        let mut raw = Vec::new();
        let mut ours = Vec::new();
        let (mut raw_blocks, mut our_blocks) = (Vec::new(), Vec::new());
        let blocks = usize::from(a.blocks);
        let per_block = a.rounds.div_ceil(blocks).max(1);
        let half = |v: &[u64]| percentile(v, 0.5) as f64 / 2.0;
        for i in 0..blocks {
            // Pairs alternate which side runs first (ABBA), as in `bench edge`.
            let (mut r_raw, mut r_ours) = (Vec::new(), Vec::new());
            for raw_side in [i % 2 == 0, i % 2 != 0] {
                if raw_side {
                    r_raw = raw_case(bytes, &a, per_block)?;
                } else {
                    r_ours = bridge_case(bytes, &a, per_block)?;
                }
            }
            raw_blocks.push(half(&r_raw));
            raw.extend(r_raw);
            our_blocks.push(half(&r_ours));
            ours.extend(r_ours);
        }
        let paired = paired(&our_blocks, &raw_blocks);
        let rate = |v: &[u64]| {
            let secs = v.iter().sum::<u64>() as f64 / 1e9;
            (2 * bytes * v.len()) as f64 / secs / (1024.0 * 1024.0)
        };
        let (p50, b50) = (half(&ours), half(&raw));
        let (tp, btp) = (rate(&ours), rate(&raw));
        // The throughput target is the 64 KiB frames' (the 64 B rate is reported beside it).
        let tp_met = bytes < 65_536 || tp / btp >= 0.80;
        let met = p50 / b50 <= 1.10 && tp_met;
        all_met &= met;
        emit(
            a.json,
            &serde_json::json!({
                "case": case,
                "bytes": bytes,
                "p50_ns": p50, "baseline_p50_ns": b50, "ratio_p50": p50 / b50,
                "p99_ns": percentile(&ours, 0.99) as f64 / 2.0, "baseline_p99_ns": percentile(&raw, 0.99) as f64 / 2.0,
                "throughput_mib_s": tp, "baseline_throughput_mib_s": btp, "ratio_throughput": tp / btp,
                "samples": ours.len(), "baseline_samples": raw.len(), "blocks": blocks, "hot": a.hot,
                "block_p50_ns": our_blocks, "baseline_block_p50_ns": raw_blocks,
                "paired_ratio_p50": paired,
                "target_ratio_p50": 1.10, "target_ratio_throughput": (bytes >= 65_536).then_some(0.80), "target_met": met,
            }),
        );
    }
    Ok(if all_met {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(2)
    })
}
