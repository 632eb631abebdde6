//! `mca bench cycle`: lateness and achieved rate of a 1 kHz framework thread against a bare
//! absolute-deadline loop (same sleep, spin and deadline grid) in the same run, the two taking
//! turns in blocks.
//! Target: p50 and p99 lateness no more than 10 % or 5 us above the bare loop, whichever is
//! larger; rate within 0.1 %.

use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use mca_runtime::clock::{
    first_deadline, mono_ns, set_fifo_priority, set_low_timer_slack, sleep_until,
};
use mca_runtime::stats::percentile;
use mca_runtime::thread::MAX_CATCH_UP;
use mca_runtime::{RunOptions, run_part};

use super::{clean_prefix, emit, unique_prefix};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Print one JSON object per case.
    #[arg(long)]
    json: bool,
    /// Seconds per loop, in all blocks together.
    #[arg(long, default_value_t = 5.0)]
    seconds: f64,
    /// Blocks: the bare loop and the framework thread take turns this many times, so a burst
    /// of lateness from the machine (these guests have them) falls on both alike.
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u16).range(1..))]
    blocks: u16,
    /// SCHED_FIFO priority for both loops (0: normal scheduling). Without the privilege both
    /// run normally, with a warning.
    #[arg(long, default_value_t = 80)]
    priority: i32,
    /// Where in each millisecond both loops put their deadlines (the thread's `phase`; default
    /// the framework's, off the kernel tick). `--phase 0us` puts them on the tick boundaries.
    #[arg(long, value_parser = mca_config::parse_duration)]
    phase: Option<Duration>,
}

const PERIOD_NS: u64 = 1_000_000;
/// Both loops spin the last 250 us before each deadline: on these VMs a timer wake-up is often
/// tens of microseconds late, and the spin absorbs it (the same setting for both loops).
const SPIN_NS: u64 = 250_000;

/// The bare loop: lateness of every wake-up, and the achieved rate.
fn bare(seconds: f64, priority: i32, phase: Duration) -> (Vec<u64>, f64) {
    std::thread::spawn(move || {
        set_low_timer_slack();
        if priority > 0 {
            let _ = set_fifo_priority(priority);
        }
        let n = (seconds * 1e9 / PERIOD_NS as f64).round() as usize;
        let mut late = Vec::with_capacity(n);
        let mut deadline = first_deadline(mono_ns(), PERIOD_NS, phase.as_nanos() as u64, SPIN_NS);
        let first = deadline;
        let mut last = deadline;
        for _ in 0..n {
            let t = sleep_until(deadline, SPIN_NS);
            late.push(t - deadline);
            last = t;
            deadline += PERIOD_NS;
            // The same catch-up rule as the framework's periodic threads.
            let now = mono_ns();
            if now > deadline {
                let behind = (now - deadline) / PERIOD_NS;
                if behind > MAX_CATCH_UP {
                    deadline += behind * PERIOD_NS;
                }
            }
        }
        let rate = (n - 1) as f64 / ((last - first) as f64 / 1e9);
        (late, rate)
    })
    .join()
    .unwrap_or_default()
}

/// One framework block: the thread's summary and its lateness samples (ns).
fn framework(
    seconds: f64,
    priority: i32,
    phase: Duration,
) -> anyhow::Result<(mca_runtime::StatsSummary, Vec<u32>)> {
    let prio = if priority > 0 {
        format!("priority = {priority}\n")
    } else {
        String::new()
    };
    let text = format!(
        r#"[system]
name = "bench-cycle"
[parts.rt.threads.main]
cycle = "1ms"
spin = "250us"
phase = "{phase}ns"
{prio}[modules.plant]
type = "demo.plant"
part = "rt"
"#,
        phase = phase.as_nanos()
    );
    let text = text.as_str();
    let registry = crate::registry::registry()?;
    let sys = mca_config::load_str("bench-cycle.toml", text, &registry)
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let opts = RunOptions {
        prefix: unique_prefix("cycle"),
        stop: Arc::new(AtomicBool::new(false)),
        duration: Some(Duration::from_secs_f64(seconds)),
    };
    let report = run_part(&sys, "rt", &registry, &opts, |_| {});
    clean_prefix(&opts.prefix);
    let report = report?;
    let summary = report.threads.into_iter().next();
    let late = report.lateness_ns.into_iter().next();
    summary
        .zip(late)
        .ok_or_else(|| anyhow::anyhow!("the benchmark thread reported nothing"))
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let fifo = a.priority > 0
        && std::thread::spawn(move || set_fifo_priority(a.priority).is_ok())
            .join()
            .unwrap_or(false);
    if a.priority > 0 && !fifo {
        eprintln!("warning: SCHED_FIFO not permitted; both loops run with normal scheduling");
    }
    let priority = if fifo { a.priority } else { 0 };
    let period = Duration::from_nanos(PERIOD_NS);
    let phase = a.phase.unwrap_or(mca_config::default_phase(period));
    if phase >= period {
        anyhow::bail!("--phase must be shorter than the 1 ms cycle");
    }
    let block_s = a.seconds / f64::from(a.blocks);
    let (mut late, mut ours_late) = (Vec::new(), Vec::new());
    let (mut rate_error, mut base_rate_error) = (0.0f64, 0.0f64);
    let (mut rate_sum, mut base_rate_sum) = (0.0, 0.0);
    let (mut cycles, mut overruns, mut exec_us) = (0u64, 0u64, 0.0);
    let (mut p50s, mut b50s) = (Vec::new(), Vec::new());
    for _ in 0..a.blocks {
        let (l, base_rate) = bare(block_s, priority, phase);
        let (ours, ol) = framework(block_s, priority, phase)?;
        // The worst block's rate error counts; the rates reported are block means.
        base_rate_error = base_rate_error.max((base_rate - 1000.0).abs() / 1000.0);
        rate_error = rate_error.max((ours.rate_hz - 1000.0).abs() / 1000.0);
        base_rate_sum += base_rate;
        rate_sum += ours.rate_hz;
        cycles += ours.cycles;
        overruns += ours.overruns;
        exec_us += ours.mean_exec_us * ours.cycles as f64;
        b50s.push(percentile(&l, 0.5) as f64 / 1e3);
        p50s.push(ours.lateness_p50_us);
        late.extend(l);
        ours_late.extend(ol);
    }
    let n = f64::from(a.blocks);
    let (rate_hz, base_rate) = (rate_sum / n, base_rate_sum / n);
    let b50 = percentile(&late, 0.5) as f64 / 1e3;
    let b99 = percentile(&late, 0.99) as f64 / 1e3;
    let p50 = percentile(&ours_late, 0.5) as f64 / 1e3;
    let p99 = percentile(&ours_late, 0.99) as f64 / 1e3;
    let allowed = |b: f64| (b * 1.10).max(b + 5.0);
    let met = p50 <= allowed(b50) && p99 <= allowed(b99) && rate_error <= 0.001;
    emit(
        a.json,
        &serde_json::json!({
            "case": "1kHz",
            "p50_us": p50, "baseline_p50_us": b50, "ratio_p50": p50 / b50.max(1e-3),
            "p99_us": p99, "baseline_p99_us": b99, "ratio_p99": p99 / b99.max(1e-3),
            "rate_hz": rate_hz, "baseline_rate_hz": base_rate,
            "rate_error": rate_error, "baseline_rate_error": base_rate_error,
            "overruns": overruns, "cycles": cycles, "baseline_cycles": late.len(),
            "samples": ours_late.len(), "baseline_samples": late.len(),
            "mean_exec_us": exec_us / (cycles.max(1) as f64),
            "blocks": a.blocks, "block_p50_us": p50s, "baseline_block_p50_us": b50s,
            "priority": priority, "phase_us": phase.as_secs_f64() * 1e6,
            "target_met": met,
        }),
    );
    Ok(if met {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(2)
    })
}
