//! `mca part CONFIG PART`: run one part in the foreground (what `mca launch` spawns).

use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use mca_runtime::{RunOptions, run_part};

use crate::system::{ConfigSpec, default_prefix, init_logging};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The system config (a path, or embedded:NAME).
    config: String,
    /// The part to run.
    part: String,
    /// iceoryx2 service prefix (default: $MCA_PREFIX or "mca").
    #[arg(long)]
    prefix: Option<String>,
    /// Stop after this many seconds.
    #[arg(long)]
    duration: Option<f64>,
    /// Override a module parameter: MODULE.PARAM=VALUE (repeatable).
    #[arg(long = "set", value_name = "MODULE.PARAM=VALUE")]
    sets: Vec<String>,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    init_logging();
    let mut sys = ConfigSpec::parse(Some(&args.config)).load()?;
    crate::system::apply_overrides(&mut sys, &args.sets)?;
    let registry = crate::registry::registry()?;
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(sig, stop.clone())?;
    }
    let opts = RunOptions {
        prefix: args.prefix.unwrap_or_else(default_prefix),
        stop,
        duration: args.duration.map(Duration::from_secs_f64),
    };
    let span = tracing::info_span!("part", name = %args.part);
    let _g = span.enter();
    let report = run_part(&sys, &args.part, &registry, &opts, |h| {
        tracing::info!(
            pid = std::process::id(),
            "part '{}' running {} thread(s)",
            h.name,
            h.threads.len()
        );
    });
    // A part run by hand may be the last of its prefix: then nothing of it stays in /dev/shm
    // (under the launcher, whichever leaves last does this).
    if let Ok(t) = mca_runtime::Transport::new(&opts.prefix) {
        t.remove_idle_leftovers();
    }
    let report = report?;
    for t in &report.threads {
        tracing::info!(
            "thread {}: {} cycles at {:.1} Hz, {} overruns, exec mean {:.1} us max {:.1} us, lateness p50 {:.1} us p99 {:.1} us, {} module errors",
            t.thread,
            t.cycles,
            t.rate_hz,
            t.overruns,
            t.mean_exec_us,
            t.max_exec_us,
            t.lateness_p50_us,
            t.lateness_p99_us,
            t.module_errors
        );
    }
    Ok(if report.failed {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    })
}
