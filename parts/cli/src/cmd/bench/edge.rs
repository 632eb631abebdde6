//! `mca bench edge`: one-way latency (round trip / 2) of raw iceoryx2 ping-pong between two
//! processes against the same ping-pong through `bench.ping` and `bench.echo` modules in two
//! parts, both spinning. Targets: `ratio_p50` <= 1.10, `ratio_p99` <= 1.20.

use std::process::ExitCode;
use std::time::Duration;

use mca_runtime::stats::percentile;
use mca_runtime::{Transport, rawbench};

use super::{clean_prefix, emit, paired, ping_echo_toml, ping_rounds, spawn_peer, unique_prefix};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Print one JSON object per case.
    #[arg(long)]
    json: bool,
    /// Measured round trips per case and side, in all blocks together.
    #[arg(long, default_value_t = 40_000)]
    rounds: usize,
    /// Blocks per case: baseline and framework take turns this many times, each block with
    /// fresh peer processes, so a change in machine load between blocks hits both alike.
    #[arg(long, default_value_t = 40, value_parser = clap::value_parser!(u16).range(1..))]
    blocks: u16,
    /// Round trips discarded at the start of every block.
    #[arg(long, default_value_t = 500)]
    warmup: usize,
}

#[derive(clap::Args, Debug)]
pub struct PeerArgs {
    #[arg(long)]
    prefix: String,
    #[arg(long)]
    width: usize,
}

/// Runs the raw echo until SIGTERM.
pub fn raw_echo(a: PeerArgs) -> anyhow::Result<ExitCode> {
    let stop = rawbench::stop_flag();
    signal_hook::flag::register(signal_hook::consts::SIGTERM, stop.clone())?;
    let t = Transport::new(&a.prefix)?;
    rawbench::raw_echo(&t, a.width, &stop)?;
    Ok(ExitCode::SUCCESS)
}

fn config(width: usize, rounds: usize) -> String {
    let parts = r#"[system]
name = "bench-edge"
[parts.ping.threads.main]
cycle = "input"
[parts.echo.threads.main]
cycle = "input"
"#;
    parts.to_string() + &ping_echo_toml(width, rounds)
}

fn raw_case(width: usize, a: &Args, rounds: usize, prefix: &str) -> anyhow::Result<Vec<u64>> {
    let w = width.to_string();
    let _peer = spawn_peer(&["bench", "raw-echo", "--prefix", prefix, "--width", &w])?;
    let t = Transport::new(prefix)?;
    let rtts = rawbench::raw_ping(&t, width, a.warmup, rounds, Duration::from_secs(120))?;
    Ok(rtts)
}

fn framework_case(width: usize, a: &Args, rounds: usize, prefix: &str) -> anyhow::Result<Vec<u64>> {
    let dir = std::env::temp_dir().join(format!("mca-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let path = dir.join(format!("edge-{width}.toml"));
    // No limit on the ping side: a lost first round must not leave the run one short.
    std::fs::write(&path, config(width, 0))?;
    let registry = crate::registry::registry()?;
    let sys = mca_config::load(&path, &registry).map_err(|e| anyhow::anyhow!("{e}"))?;
    let path_s = path.display().to_string();
    let _peer = spawn_peer(&["part", &path_s, "echo", "--prefix", prefix])?;
    let rtts = ping_rounds(
        sys,
        registry,
        prefix,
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
    for (case, width) in [("8B", 1usize), ("4KiB", 512usize)] {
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
                    raw_case(width, &a, per_block, &prefix).map(|v| r_raw = v)
                } else {
                    framework_case(width, &a, per_block, &prefix).map(|v| r_ours = v)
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
