//! `mca bench edge`: one-way latency (round trip / 2) of raw iceoryx2 ping-pong between two
//! processes against the same ping-pong through `bench.ping` and `bench.echo` modules in two
//! parts, both spinning. Targets: `ratio_p50` <= 1.10, `ratio_p99` <= 1.20.

use std::process::ExitCode;
use std::time::Duration;

use mca_runtime::stats::percentile;
use mca_runtime::{Transport, rawbench};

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
    #[arg(long, default_value_t = 40_000)]
    rounds: usize,
    /// Blocks per case: baseline and framework take turns this many times, each block with
    /// fresh peer processes, so a change in machine load between blocks hits both alike. Many
    /// short blocks rather than a few long ones: a block's speed level is set when it starts,
    /// and one slow block among 40 moved a side's pooled p99 by up to a third.
    #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(u16).range(1..))]
    blocks: u16,
    /// Milliseconds after the first answer of every block whose round trips are discarded
    /// (startup of the peers), before the warmup.
    #[arg(long, default_value_t = 100)]
    settle_ms: u64,
    /// Round trips discarded at the start of every block, after the settle time.
    #[arg(long, default_value_t = 500)]
    warmup: usize,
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

/// Runs the raw echo until SIGTERM.
pub fn raw_echo(a: PeerArgs) -> anyhow::Result<ExitCode> {
    let stop = rawbench::stop_flag();
    signal_hook::flag::register(signal_hook::consts::SIGTERM, stop.clone())?;
    if let Some(c) = a.cpu {
        mca_runtime::clock::pin_to_cpu(c).map_err(|e| anyhow::anyhow!("pin to cpu {c}: {e}"))?;
    }
    let t = Transport::new(&a.prefix)?;
    rawbench::raw_echo(&t, a.width, &stop)?;
    Ok(ExitCode::SUCCESS)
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

fn raw_case(
    width: usize,
    a: &Args,
    pin: Option<(usize, usize)>,
    rounds: usize,
    prefix: &str,
) -> anyhow::Result<Vec<u64>> {
    let w = width.to_string();
    let mut args = vec!["bench", "raw-echo", "--prefix", prefix, "--width", &w];
    let echo_cpu = pin.map(|(_, e)| e.to_string());
    if let Some(c) = &echo_cpu {
        args.extend(["--cpu", c]);
    }
    let _peer = spawn_peer(&args)?;
    let t = Transport::new(prefix)?;
    let _pinned = match pin {
        Some((p, _)) => Some(PinnedHere::to(p)?),
        None => None,
    };
    let rtts = rawbench::raw_ping(
        &t,
        width,
        Duration::from_millis(a.settle_ms),
        a.warmup,
        rounds,
        Duration::from_secs(120),
    )?;
    Ok(rtts)
}

/// This thread pinned to one CPU until dropped, when it gets its former CPUs back.
struct PinnedHere(Vec<usize>);

impl PinnedHere {
    fn to(cpu: usize) -> anyhow::Result<PinnedHere> {
        use mca_runtime::clock::{allowed_cpus, pin_to_cpu};
        let old = allowed_cpus().map_err(|e| anyhow::anyhow!("the allowed CPUs: {e}"))?;
        pin_to_cpu(cpu).map_err(|e| anyhow::anyhow!("pinning to cpu {cpu}: {e}"))?;
        Ok(PinnedHere(old))
    }
}

impl Drop for PinnedHere {
    fn drop(&mut self) {
        let _ = mca_runtime::clock::set_allowed_cpus(&self.0);
    }
}

fn framework_case(
    width: usize,
    a: &Args,
    pin: Option<(usize, usize)>,
    rounds: usize,
    prefix: &str,
) -> anyhow::Result<Vec<u64>> {
    let dir = std::env::temp_dir().join(format!("mca-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let path = dir.join(format!("edge-{width}.toml"));
    // No limit on the ping side: a lost first round must not leave the run one short.
    std::fs::write(&path, config(width, 0, pin))?;
    let registry = crate::registry::registry()?;
    let sys = mca_config::load(&path, &registry).map_err(|e| anyhow::anyhow!("{e}"))?;
    let path_s = path.display().to_string();
    let _peer = spawn_peer(&["part", &path_s, "echo", "--prefix", prefix])?;
    let rtts = ping_rounds(
        sys,
        registry,
        prefix,
        Duration::from_millis(a.settle_ms),
        rounds + a.warmup,
        Duration::from_secs(120),
        "framework",
    );
    let _ = std::fs::remove_dir_all(&dir);
    // The last poll of `ping_rounds` brings more than asked; every block counts alike.
    let mut rtts = rtts?.split_off(a.warmup);
    rtts.truncate(rounds);
    Ok(rtts)
}

/// One block's one-way figures.
struct Block {
    p50: f64,
    p99: f64,
}

impl Block {
    fn of(rtts: &[u64]) -> Block {
        Block {
            p50: percentile(rtts, 0.5) as f64 / 2.0,
            p99: percentile(rtts, 0.99) as f64 / 2.0,
        }
    }
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let mut all_met = true;
    let pin = a.pin.resolve()?;
    for &bytes in &a.bytes {
        let (case, width) = (case_name(bytes), bytes / 8);
        let prefix = unique_prefix(&format!("edge{width}"));
        // Alternate baseline and framework block by block, each block with fresh processes
        // and shared memory. On this project's 2-vCPU guests a block's level is set when it
        // starts (medians of one block stay within ~10 %, those of two blocks differ up to
        // 2x, for the raw baseline as much as for the framework), so only many blocks per
        // side give both sides the same mix.
        let mut raw = Vec::new();
        let mut ours = Vec::new();
        let (mut raw_blocks, mut our_blocks) = (Vec::new(), Vec::new());
        let blocks = usize::from(a.blocks);
        let per_block = a.rounds.div_ceil(blocks).max(1);
        for i in 0..blocks {
            // Pairs alternate which side runs first (ABBA), so a drift of the guest within a
            // pair, or whatever the side that runs second inherits from the first, falls on
            // both sides alike.
            let (mut r_raw, mut r_ours) = (Vec::new(), Vec::new());
            for raw_side in [i % 2 == 0, i % 2 != 0] {
                let r = if raw_side {
                    raw_case(width, &a, pin, per_block, &prefix).map(|v| r_raw = v)
                } else {
                    framework_case(width, &a, pin, per_block, &prefix).map(|v| r_ours = v)
                };
                if r.is_err() {
                    clean_prefix(&prefix);
                }
                r?;
            }
            clean_prefix(&prefix);
            raw_blocks.push(Block::of(&r_raw));
            raw.extend(r_raw);
            our_blocks.push(Block::of(&r_ours));
            ours.extend(r_ours);
        }
        let half = |v: &[u64], q| percentile(v, q) as f64 / 2.0;
        let (p50, p99) = (half(&ours, 0.5), half(&ours, 0.99));
        let (b50, b99) = (half(&raw, 0.5), half(&raw, 0.99));
        // Beside the pooled figures (which the targets are about): `paired` per figure.
        let p50s = |v: &[Block]| v.iter().map(|b| b.p50).collect::<Vec<_>>();
        let p99s = |v: &[Block]| v.iter().map(|b| b.p99).collect::<Vec<_>>();
        let met = p50 / b50 <= 1.10 && p99 / b99 <= 1.20;
        all_met &= met;
        emit(
            a.json,
            &serde_json::json!({
                "case": case,
                "bytes": width * 8,
                "p50_ns": p50, "baseline_p50_ns": b50, "ratio_p50": p50 / b50,
                "p99_ns": p99, "baseline_p99_ns": b99, "ratio_p99": p99 / b99,
                "samples": ours.len(), "baseline_samples": raw.len(), "blocks": blocks,
                "pin": pin.map(|(p, e)| [p, e]), "settle_ms": a.settle_ms,
                "block_p50_ns": p50s(&our_blocks), "baseline_block_p50_ns": p50s(&raw_blocks),
                "block_p99_ns": p99s(&our_blocks), "baseline_block_p99_ns": p99s(&raw_blocks),
                "paired_ratio_p50": paired(&p50s(&our_blocks), &p50s(&raw_blocks)),
                "paired_ratio_p99": paired(&p99s(&our_blocks), &p99s(&raw_blocks)),
                "target_ratio_p50": 1.10, "target_ratio_p99": 1.20, "target_met": met,
            }),
        );
    }
    Ok(if all_met {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(2)
    })
}
