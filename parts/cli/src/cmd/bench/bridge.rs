//! `mca bench bridge`: ping-pong over raw TCP (TCP_NODELAY, loopback, two processes) against the
//! same ping-pong between two processes on two simulated hosts (own iceoryx2 prefixes) carried by
//! two bridges (plain TCP on loopback), for 64 B and 64 KiB samples. The two ends publish and
//! subscribe the very services parts `ping` and `echo` of that config would (`EdgePublisher`,
//! `EdgeSubscriber`), but without the part cycle loop: this measures what the bridge adds.
//!
//! Latency is one way (round trip / 2). Throughput is the ping-pong's payload rate: bytes carried
//! in both directions over the summed round-trip time. Targets: `ratio_p50` <= 1.10,
//! `ratio_throughput` >= 0.80.

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::process::ExitCode;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use anyhow::Context;
use mca_core::EdgeKind;
use mca_runtime::Transport;
use mca_runtime::clock::mono_ns;
use mca_runtime::stats::percentile;
use mca_runtime::wiring::service_name;

use super::{emit, ping_echo_toml, spawn_peer, unique_prefix};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Print one JSON object per case.
    #[arg(long)]
    json: bool,
    /// Measured round trips per case and side.
    #[arg(long, default_value_t = 5_000)]
    rounds: usize,
    /// Round trips discarded first.
    #[arg(long, default_value_t = 500)]
    warmup: usize,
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

fn raw_case(bytes: usize, a: &Args) -> anyhow::Result<Vec<u64>> {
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
    let mut rtts = Vec::with_capacity(a.rounds);
    for i in 0..a.rounds + a.warmup {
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

fn config(width: usize, rounds: usize) -> anyhow::Result<String> {
    let (pa, pb) = (free_port()?, free_port()?);
    Ok(format!(
        r#"[system]
name = "bench-bridge"
[hosts.a]
address = "127.0.0.1:{pa}"
[hosts.b]
address = "127.0.0.1:{pb}"
[parts.ping]
host = "a"
[parts.ping.threads.main]
cycle = "input"
[parts.echo]
host = "b"
[parts.echo.threads.main]
cycle = "input"
"#
    ) + &ping_echo_toml(width, rounds))
}

/// The echo end of the bridged case: answers each new sample on `ping.control_out` with a copy on
/// `echo.sensor_out`, under the service names a part would use.
pub fn edge_echo(a: EdgeEchoArgs) -> anyhow::Result<ExitCode> {
    let stop = mca_runtime::rawbench::stop_flag();
    signal_hook::flag::register(signal_hook::consts::SIGTERM, stop.clone())?;
    let t = Transport::new(&a.prefix)?;
    let node = t.node("bench-edge-echo")?;
    let mut sub = node.subscriber(&service_name(
        &a.prefix,
        SYSTEM,
        "ping",
        EdgeKind::ControlOut,
    ))?;
    let mut publ = node.publisher(
        &service_name(&a.prefix, SYSTEM, "echo", EdgeKind::SensorOut),
        a.width,
    )?;
    let mut last = 0;
    let mut refreshed = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        sub.poll()?;
        sub.release();
        if let (Some(h), Some(v)) = (sub.header(), sub.values())
            && h.seq != last
        {
            last = h.seq;
            publ.send(v, mono_ns())?;
        } else {
            std::thread::yield_now();
        }
        if refreshed.elapsed() > Duration::from_millis(100) {
            refreshed = Instant::now();
            sub.refresh();
            publ.refresh();
        }
    }
    Ok(ExitCode::SUCCESS)
}

#[derive(clap::Args, Debug)]
pub struct EdgeEchoArgs {
    #[arg(long)]
    prefix: String,
    #[arg(long)]
    width: usize,
}

const SYSTEM: &str = "bench-bridge";

fn bridge_case(bytes: usize, a: &Args) -> anyhow::Result<Vec<u64>> {
    let width = bytes / 8;
    let dir = std::env::temp_dir().join(format!("mca-bench-bridge-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let path = dir.join(format!("bridge-{bytes}.toml"));
    std::fs::write(&path, config(width, a.rounds + a.warmup)?)?;
    let path_s = path.display().to_string();
    // Two simulated hosts: their own prefixes, so only the bridges connect them.
    let base = unique_prefix(&format!("bridge{bytes}"));
    let (pa, pb) = (format!("{base}-a"), format!("{base}-b"));
    let w = width.to_string();
    let _echo = spawn_peer(&["bench", "edge-echo", "--prefix", &pb, "--width", &w])?;
    let _bridge_b = spawn_peer(&["bridge", &path_s, "--host", "b", "--prefix", &pb])?;
    let _bridge_a = spawn_peer(&["bridge", &path_s, "--host", "a", "--prefix", &pa])?;
    let t = Transport::new(&pa)?;
    let node = t.node("bench-edge-ping")?;
    let mut publ = node.publisher(
        &service_name(&pa, SYSTEM, "ping", EdgeKind::ControlOut),
        width,
    )?;
    let mut sub = node.subscriber(&service_name(&pa, SYSTEM, "echo", EdgeKind::SensorOut))?;
    let mut values: Vec<f64> = (0..width).map(|i| i as f64).collect();
    let started = Instant::now();
    let mut rtts = Vec::with_capacity(a.rounds);
    let mut seq = 0u64;
    while rtts.len() < a.rounds {
        if started.elapsed() > Duration::from_secs(180) {
            anyhow::bail!("bridged ping-pong made only {} round trips", rtts.len());
        }
        seq += 1;
        values[0] = seq as f64;
        let t0 = mono_ns();
        publ.send(&values, t0)?;
        loop {
            sub.poll()?;
            sub.release();
            if sub.values().and_then(|v| v.first()).copied() == Some(seq as f64) {
                if seq as usize > a.warmup {
                    rtts.push(mono_ns() - t0);
                }
                break;
            }
            // The links may not be up yet: send the next number after a while.
            if mono_ns() - t0 > 50_000_000 {
                publ.refresh();
                sub.refresh();
                break;
            }
            std::thread::yield_now();
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(rtts)
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let mut all_met = true;
    for (case, bytes) in [("64B", 64usize), ("64KiB", 65_536usize)] {
        // Alternate baseline and bridge twice so drift in machine load hits both alike.
        let mut raw = Vec::new();
        let mut ours = Vec::new();
        for _ in 0..2 {
            raw.extend(raw_case(bytes, &a)?);
            ours.extend(bridge_case(bytes, &a)?);
        }
        let half = |v: &[u64]| percentile(v, 0.5) as f64 / 2.0;
        let rate = |v: &[u64]| {
            let secs = v.iter().sum::<u64>() as f64 / 1e9;
            (2 * bytes * v.len()) as f64 / secs / (1024.0 * 1024.0)
        };
        let (p50, b50) = (half(&ours), half(&raw));
        let (tp, btp) = (rate(&ours), rate(&raw));
        let met = p50 / b50 <= 1.10 && tp / btp >= 0.80;
        all_met &= met;
        emit(
            a.json,
            &serde_json::json!({
                "case": case,
                "bytes": bytes,
                "p50_ns": p50, "baseline_p50_ns": b50, "ratio_p50": p50 / b50,
                "p99_ns": percentile(&ours, 0.99) as f64 / 2.0, "baseline_p99_ns": percentile(&raw, 0.99) as f64 / 2.0,
                "throughput_mib_s": tp, "baseline_throughput_mib_s": btp, "ratio_throughput": tp / btp,
                "samples": ours.len(), "baseline_samples": raw.len(),
                "target_ratio_p50": 1.10, "target_ratio_throughput": 0.80, "target_met": met,
            }),
        );
    }
    Ok(if all_met {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(2)
    })
}
