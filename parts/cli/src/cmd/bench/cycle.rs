//! `mca bench cycle`: lateness and achieved rate of a 1 kHz framework thread against a bare
//! absolute-deadline loop (same sleep and spin) in the same run. Target: p50 and p99 lateness no
//! more than 10 % or 5 us above the bare loop, whichever is larger; rate within 0.1 %.

use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use mca_runtime::clock::{mono_ns, set_fifo_priority, set_low_timer_slack, sleep_until};
use mca_runtime::stats::percentile;
use mca_runtime::thread::MAX_CATCH_UP;
use mca_runtime::{RunOptions, run_part};

use super::{clean_prefix, emit, unique_prefix};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Print one JSON object per case.
    #[arg(long)]
    json: bool,
    /// Seconds per measurement.
    #[arg(long, default_value_t = 5.0)]
    seconds: f64,
    /// SCHED_FIFO priority for both loops (0: normal scheduling). Without the privilege both
    /// run normally, with a warning.
    #[arg(long, default_value_t = 80)]
    priority: i32,
}

const PERIOD_NS: u64 = 1_000_000;
/// Both loops spin the last 250 us before each deadline: on these VMs a timer wake-up is often
/// tens of microseconds late, and the spin absorbs it (the same setting for both loops).
const SPIN_NS: u64 = 250_000;

/// The bare loop: lateness of every wake-up, and the achieved rate.
fn bare(seconds: f64, priority: i32) -> (Vec<u64>, f64) {
    std::thread::spawn(move || {
        set_low_timer_slack();
        if priority > 0 {
            let _ = set_fifo_priority(priority);
        }
        let n = (seconds * 1e9 / PERIOD_NS as f64) as usize;
        let mut late = Vec::with_capacity(n);
        let mut deadline = mono_ns() + PERIOD_NS;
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

fn framework(seconds: f64, priority: i32) -> anyhow::Result<mca_runtime::StatsSummary> {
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
{prio}[modules.plant]
type = "demo.plant"
part = "rt"
"#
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
    report?
        .threads
        .into_iter()
        .next()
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
    let (late, base_rate) = bare(a.seconds, priority);
    let ours = framework(a.seconds, priority)?;
    let b50 = percentile(&late, 0.5) as f64 / 1e3;
    let b99 = percentile(&late, 0.99) as f64 / 1e3;
    let rate_error = (ours.rate_hz - 1000.0).abs() / 1000.0;
    let base_rate_error = (base_rate - 1000.0).abs() / 1000.0;
    let allowed = |b: f64| (b * 1.10).max(b + 5.0);
    let met = ours.lateness_p50_us <= allowed(b50)
        && ours.lateness_p99_us <= allowed(b99)
        && rate_error <= 0.001;
    emit(
        a.json,
        &serde_json::json!({
            "case": "1kHz",
            "p50_us": ours.lateness_p50_us, "baseline_p50_us": b50, "ratio_p50": ours.lateness_p50_us / b50.max(1e-3),
            "p99_us": ours.lateness_p99_us, "baseline_p99_us": b99, "ratio_p99": ours.lateness_p99_us / b99.max(1e-3),
            "rate_hz": ours.rate_hz, "baseline_rate_hz": base_rate,
            "rate_error": rate_error, "baseline_rate_error": base_rate_error,
            "overruns": ours.overruns, "cycles": ours.cycles, "baseline_cycles": late.len(),
            "mean_exec_us": ours.mean_exec_us,
            "priority": priority,
            "target_met": met,
        }),
    );
    Ok(if met {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(2)
    })
}
