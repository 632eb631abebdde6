//! `mca bench blackboard`: write and read latency of 64 B, 64 KiB and 4 MiB blackboards through
//! mca-blackboard against hand-written iceoryx2 with the same settings, writer and reader in
//! two processes. Targets: `ratio_p50` <= 1.10 for every case, and on the 4 MiB read
//! `size_ratio` (our 4 MiB read p50 / our 64 B read p50) <= 1.20: zero copies.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

use anyhow::Context;
use mca_blackboard::BlackboardSet;
use mca_blackboard::bench::{self, Pair};
use mca_runtime::stats::percentile;

use super::{emit, unique_prefix};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Print one JSON object per case.
    #[arg(long)]
    json: bool,
    /// Versions written per run and side (0: 10000 for 64 B, 5000 for 64 KiB, 1000 for 4 MiB).
    #[arg(long, default_value_t = 0)]
    writes: u64,
    /// Runs (reader processes) per size; each interleaves baseline and ours version by version.
    #[arg(long, default_value_t = 2)]
    runs: usize,
}

#[derive(clap::Args, Debug)]
pub struct PeerArgs {
    #[arg(long)]
    prefix: String,
    #[arg(long)]
    size: usize,
    #[arg(long)]
    last: u64,
    #[arg(long)]
    out: PathBuf,
}

/// The reader process: reads until the last version, then writes its latencies to `out`
/// (one line per read: `raw NS` or `ours NS`).
pub fn peer(a: PeerArgs) -> anyhow::Result<ExitCode> {
    let ready = ready_path(&a.out);
    let lat = bench::reader(&a.prefix, a.size, a.last, Duration::from_secs(120), || {
        let _ = std::fs::write(&ready, b"");
    })?;
    let mut text = String::new();
    for (side, v) in [("raw", &lat.raw), ("ours", &lat.ours)] {
        text.extend(v.iter().map(|n| format!("{side} {n}\n")));
    }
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

/// Latencies in ns of one run, (writes, reads), warm-up dropped.
fn run_once(size: usize, writes: u64, prefix: &str, dir: &Path) -> anyhow::Result<(Pair, Pair)> {
    let out = dir.join(format!("reads-{size}.txt"));
    let _ = std::fs::remove_file(&out);
    let _ = std::fs::remove_file(ready_path(&out));
    let exe = std::env::current_exe()?;
    let args = [
        "bench".to_string(),
        "blackboard-peer".into(),
        "--prefix".into(),
        prefix.into(),
        "--size".into(),
        size.to_string(),
        "--last".into(),
        writes.to_string(),
        "--out".into(),
        out.display().to_string(),
    ];
    let mut cmd = Command::new(exe);
    cmd.args(&args).stdin(Stdio::null()).stdout(Stdio::null());
    let mut peer = Peer(
        crate::child::stop_with_parent(&mut cmd)
            .spawn()
            .context("starting the reader process")?,
    );
    // After the reader's acknowledgement of a version the writer waits this long, so the
    // reader is back to polling when the next version comes.
    let pause = Duration::from_micros(10);
    let ready = ready_path(&out);
    let w = bench::writer(prefix, size, writes, pause, || ready.exists())?;
    let started = Instant::now();
    loop {
        if let Some(status) = peer.0.try_wait()? {
            anyhow::ensure!(status.success(), "the reader process failed ({status})");
            break;
        }
        anyhow::ensure!(
            started.elapsed() < Duration::from_secs(120),
            "the reader process did not finish"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    let text =
        std::fs::read_to_string(&out).with_context(|| format!("reading {}", out.display()))?;
    let mut r = Pair::default();
    for (i, line) in text.lines().enumerate() {
        let bad = || format!("{}:{}: not a latency line: {line:?}", out.display(), i + 1);
        let (side, ns) = line.split_once(' ').with_context(bad)?;
        let ns: u64 = ns.parse().with_context(bad)?;
        match side {
            "raw" => r.raw.push(ns),
            "ours" => r.ours.push(ns),
            _ => anyhow::bail!(bad()),
        }
    }
    let drop_warmup = |mut v: Vec<u64>| v.split_off(v.len() / 20);
    let trim = |p: Pair| Pair {
        raw: drop_warmup(p.raw),
        ours: drop_warmup(p.ours),
    };
    Ok((trim(w), trim(r)))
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
                64 => 10_000,
                s if s <= 64 << 10 => 5_000,
                _ => 1_000,
            }
        };
        let (mut raw, mut ours) = (Side::default(), Side::default());
        for _ in 0..a.runs.max(1) {
            let (w, r) = run_once(size, writes, &prefix, &dir)?;
            raw.write.extend(w.raw);
            ours.write.extend(w.ours);
            raw.read.extend(r.raw);
            ours.read.extend(r.ours);
        }
        results.push((size, raw, ours));
    }
    let _ = std::fs::remove_dir_all(&dir);
    BlackboardSet::remove_idle_leftovers(&prefix);

    let p = |v: &[u64], q| percentile(v, q) as f64;
    let small_read = results
        .first()
        .map(|(_, raw, ours)| (p(&ours.read, 0.5), p(&raw.read, 0.5)));
    let mut all_met = true;
    for (size, raw, ours) in &results {
        for (op, mine, base) in [
            ("write", &ours.write, &raw.write),
            ("read", &ours.read, &raw.read),
        ] {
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
    Ok(if all_met {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(2)
    })
}
