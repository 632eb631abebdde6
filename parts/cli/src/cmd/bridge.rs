//! `mca bridge CONFIG --host NAME`: run the host's TCP bridge (what `mca launch --host` spawns
//! when edges cross hosts); `mca bridge certs --out DIR --hosts a,b`: make a CA and host
//! certificates for the bridges' mutual TLS.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use crate::system::{ConfigSpec, default_prefix, init_logging};

#[derive(clap::Args, Debug)]
#[command(args_conflicts_with_subcommands = true)]
pub struct Args {
    #[command(subcommand)]
    sub: Option<Sub>,
    /// The system config (a path, or embedded:NAME).
    config: Option<String>,
    /// The host this bridge runs for.
    #[arg(long)]
    host: Option<String>,
    /// iceoryx2 service prefix of this host's parts (default: $MCA_PREFIX or "mca").
    #[arg(long)]
    prefix: Option<String>,
    /// Stop after this many seconds.
    #[arg(long)]
    duration: Option<f64>,
}

#[derive(clap::Subcommand, Debug)]
enum Sub {
    /// Write ca.pem and HOST.pem / HOST.key for every host into DIR (keys mode 0600).
    Certs(CertsArgs),
}

#[derive(clap::Args, Debug)]
struct CertsArgs {
    /// Folder to write into (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// Host names, comma separated, as in the config's [hosts] tables.
    #[arg(long, value_delimiter = ',', required = true)]
    hosts: Vec<String>,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    if let Some(Sub::Certs(c)) = args.sub {
        let written = mca_bridge::tls::generate(&c.out, &c.hosts)?;
        for p in written {
            println!("wrote {}", p.display());
        }
        return Ok(ExitCode::SUCCESS);
    }
    init_logging();
    let Some(config) = args.config else {
        anyhow::bail!("give a CONFIG (or `mca bridge certs`)")
    };
    let Some(host) = args.host else {
        anyhow::bail!("give --host NAME: the host this bridge runs for")
    };
    let sys = ConfigSpec::parse(Some(&config)).load()?;
    let plan = mca_bridge::plan(&sys, &host)?;
    let prefix = args.prefix.unwrap_or_else(default_prefix);
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(sig, stop.clone())?;
    }
    let span = tracing::info_span!("bridge", host = %host);
    let _g = span.enter();
    // Edges by producer port, blackboards by name.
    let carried = |dir: &mca_bridge::plan::Direction| {
        let what: Vec<String> = dir
            .edges
            .iter()
            .map(|e| format!("{}.{}", e.module, e.kind))
            .chain(dir.boards.iter().map(|b| format!("blackboard {}", b.name)))
            .collect();
        if what.is_empty() {
            "admin calls and listings only".to_string()
        } else {
            what.join(", ")
        }
    };
    for (peer, dir) in &plan.outgoing {
        tracing::info!("to {} at {}: {}", peer.name, peer.address, carried(dir));
    }
    for (peer, dir) in &plan.incoming {
        tracing::info!("from {}: {}", peer.name, carried(dir));
    }
    if plan.outgoing.is_empty() && plan.incoming.is_empty() {
        tracing::info!("no other host of this system runs parts: host '{host}' has no links");
    }
    if let Some(d) = args.duration {
        let stop = stop.clone();
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_secs_f64(d));
            stop.store(true, Ordering::SeqCst);
        });
    }
    let tls = if plan.host.tls.is_some() {
        "mutual TLS"
    } else {
        "plain TCP (loopback)"
    };
    let listen = plan.host.listen.clone();
    let hot = mca_config::format_duration(plan.host.hot);
    let report = mca_bridge::run(&plan, &prefix, stop, || {
        tracing::info!(
            pid = std::process::id(),
            "bridge of host '{host}' running, listening on {listen}, {tls}, prefix '{prefix}', polling {hot} after a frame"
        );
    });
    // Run by hand, the bridge may be the last of its prefix (see `mca part`).
    if let Ok(t) = mca_runtime::Transport::new(&prefix) {
        t.remove_idle_leftovers();
    }
    let report = report?;
    for (peer, connects, samples, bytes) in &report.sent {
        tracing::info!("to {peer}: {connects} connect(s), {samples} sample(s), {bytes} bytes");
    }
    for (peer, samples) in &report.received {
        tracing::info!("from {peer}: {samples} sample(s)");
    }
    Ok(ExitCode::SUCCESS)
}
