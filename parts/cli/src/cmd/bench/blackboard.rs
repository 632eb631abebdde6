//! `mca bench blackboard`: write and read latency of 64 B, 64 KiB and 4 MiB blackboards through
//! mca-blackboard against hand-written iceoryx2 with the same settings, writer and reader in
//! two processes. Targets: `ratio_p50` <= 1.10 for every case, and on the 4 MiB read
//! `size_ratio` (our 4 MiB read p50 / our 64 B read p50) <= 1.20: zero copies.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

use anyhow::Context;
use mca_blackboard::BlackboardSet;
use mca_blackboard::bench::{self, Impl};
use mca_runtime::stats::percentile;

use super::{emit, unique_prefix};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Print one JSON object per case.
    #[arg(long)]
    json: bool,
    /// Versions written per run (0: 20000 for 64 B, 10000 for 64 KiB, 1000 for 4 MiB).
    #[arg(long, default_value_t = 0)]
    writes: u64,
    /// Runs per side, alternating baseline and ours.
    #[arg(long, default_value_t = 2)]
    runs: usize,
}

#[derive(clap::Args, Debug)]
pub struct PeerArgs {
    #[arg(long)]
    prefix: String,
    #[arg(long)]
    raw: bool,
    #[arg(long)]
    size: usize,
    #[arg(long)]
    last: u64,
    #[arg(long)]
    out: PathBuf,
}

/// The reader process: reads until the last version, then writes its latencies to `out`.
pub fn peer(a: PeerArgs) -> anyhow::Result<ExitCode> {
    let which = if a.raw { Impl::Raw } else { Impl::Ours };
    let ready = ready_path(&a.out);
    let lat = bench::reader(&a.prefix, which, a.size, a.last, Duration::from_secs(120), || {
        let _ = std::fs::write(&ready, b"");
    })?;
    let text: String = lat.iter().map(|n| format!("{n}\n")).collect();
    std::fs::write(&a.out, text).with_context(|| format!("writing {}", a.out.display()))?;
    Ok(ExitCode::SUCCESS)
}

fn ready_path(out: &Path) -> PathBuf {
    out.with_extension("ready")
}

struct Peer(Child);

impl Drop for Peer {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Latencies in ns of one run: (writes, reads), warm-up dropped.
fn run_once(which: Impl, size: usize, writes: u64, prefix: &str, dir: &Path) -> anyhow::Result<(Vec<u64>, Vec<u64>)> {
    let out = dir.join(format!("{which:?}-{size}.txt"));
    let _ = std::fs::remove_file(&out);
    let _ = std::fs::remove_file(ready_path(&out));
    let exe = std::env::current_exe()?;
    let mut args = vec!["bench".to_string(), "blackboard-peer".into(), "--prefix".into(), prefix.into()];
    args.extend(["--size".into(), size.to_string(), "--last".into(), writes.to_string(), "--out".into(), out.display().to_string()]);
    if which == Impl::Raw {
        args.push("--raw".into());
    }
    let mut peer = Peer(Command::new(exe).args(&args).stdin(Stdio::null()).stdout(Stdio::null()).spawn().context("starting the reader process")?);
    // Long enough for the reader to take each version before the next, short against a write.
    let pause = Duration::from_micros(if size > 1 << 20 { 200 } else { 30 });
    let ready = ready_path(&out);
    let w = bench::writer(prefix, which, size, writes, pause, || ready.exists())?;
    let started = Instant::now();
    loop {
        if let Some(status) = peer.0.try_wait()? {
            anyhow::ensure!(status.success(), "the reader process failed ({status})");
            break;
        }
        anyhow::ensure!(started.elapsed() < Duration::from_secs(120), "the reader process did not finish");
        std::thread::sleep(Duration::from_millis(5));
    }
    let text = std::fs::read_to_string(&out).with_context(|| format!("reading {}", out.display()))?;
    let mut r = Vec::new();
    for (i, line) in text.lines().enumerate() {
        r.push(line.parse::<u64>().with_context(|| format!("{}:{}: not a latency: {line:?}", out.display(), i + 1))?);
    }
    let drop_warmup = |mut v: Vec<u64>| v.split_off(v.len() / 20);
    Ok((drop_warmup(w), drop_warmup(r)))
}

#[derive(Default)]
struct Side {
    write: Vec<u64>,
    read: Vec<u64>,
}

fn label(size: usize) -> String {
    match size {
        s if s >= 1 << 20 => format!("{}MiB", s >> 20),
        s if s >= 1 << 10 => format!("{}KiB", s >> 10),
        s => format!("{s}B"),
    }
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let dir = std::env::temp_dir().join(format!("mca-bench-bb-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let prefix = unique_prefix("bb");
    let sizes = [64usize, 64 << 10, 4 << 20];
    let mut results = Vec::new();
    for size in sizes {
        let writes = if a.writes > 0 {
            a.writes
        } else {
            match size {
                64 => 20_000,
                s if s <= 64 << 10 => 10_000,
                _ => 1_000,
            }
        };
        let (mut raw, mut ours) = (Side::default(), Side::default());
        // Alternate so drift in machine load hits both alike.
        for _ in 0..a.runs.max(1) {
            for (which, side) in [(Impl::Raw, &mut raw), (Impl::Ours, &mut ours)] {
                let (w, r) = run_once(which, size, writes, &prefix, &dir)?;
                side.write.extend(w);
                side.read.extend(r);
            }
        }
        results.push((size, raw, ours));
    }
    let _ = std::fs::remove_dir_all(&dir);
    BlackboardSet::remove_idle_leftovers(&prefix);

    let p = |v: &[u64], q| percentile(v, q) as f64;
    let small_read = results.first().map(|(_, raw, ours)| (p(&ours.read, 0.5), p(&raw.read, 0.5)));
    let mut all_met = true;
    for (size, raw, ours) in &results {
        for (op, mine, base) in [("write", &ours.write, &raw.write), ("read", &ours.read, &raw.read)] {
            let (p50, p99, b50, b99) = (p(mine, 0.5), p(mine, 0.99), p(base, 0.5), p(base, 0.99));
            let mut obj = serde_json::json!({
                "case": format!("{op}-{}", label(*size)),
                "bytes": size,
                "p50_ns": p50, "baseline_p50_ns": b50, "ratio_p50": p50 / b50,
                "p99_ns": p99, "baseline_p99_ns": b99, "ratio_p99": p99 / b99,
                "samples": mine.len(), "baseline_samples": base.len(),
                "target_ratio_p50": 1.10,
            });
            let mut met = p50 / b50 <= 1.10;
            if op == "read"
                && let Some((ours64, raw64)) = small_read
            {
                let size_ratio = p50 / ours64;
                obj["size_ratio"] = size_ratio.into();
                obj["baseline_size_ratio"] = (b50 / raw64).into();
                if *size == 4 << 20 {
                    obj["target_size_ratio"] = 1.20.into();
                    met &= size_ratio <= 1.20;
                }
            }
            obj["target_met"] = met.into();
            all_met &= met;
            emit(a.json, &obj);
        }
    }
    Ok(if all_met { ExitCode::SUCCESS } else { ExitCode::from(2) })
}
