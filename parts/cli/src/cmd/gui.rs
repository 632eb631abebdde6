//! `mca gui LAYOUT`: the web GUI (MCA2's mcagui) on a running system.

use std::io::Write;
use std::net::IpAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use anyhow::Context;
use mca_gui::{Gui, Layout, Options};

use crate::system::default_prefix;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Layout file, or the name of one in config/gui/ (proactive, tactile).
    #[arg(default_value = "proactive")]
    layout: String,
    /// TCP port; 0 picks a free one (the URL is printed).
    #[arg(long, default_value_t = 8470)]
    port: u16,
    /// Address to listen on. Other than loopback, sliders and buttons need --token.
    #[arg(long, default_value = "127.0.0.1")]
    bind: IpAddr,
    /// Credential for controls from other hosts (default: $MCA_GUI_TOKEN); open the page as
    /// http://HOST:PORT/?token=TOKEN.
    #[arg(long)]
    token: Option<String>,
    /// iceoryx2 service prefix of the system (default: $MCA_PREFIX or "mca").
    #[arg(long)]
    prefix: Option<String>,
    /// Stop after this many seconds (for scripted use).
    #[arg(long)]
    seconds: Option<f64>,
}

/// The shipped layouts, so `mca gui proactive` works from any directory.
const EMBEDDED: &[(&str, &str)] = &[
    (
        "proactive",
        include_str!("../../../../config/gui/proactive.toml"),
    ),
    (
        "tactile",
        include_str!("../../../../config/gui/tactile.toml"),
    ),
];

/// A layout file, `config/gui/NAME.toml` under the current directory, or the embedded one.
fn load_layout(name: &str) -> anyhow::Result<Layout> {
    let direct = PathBuf::from(name);
    if direct.exists() {
        return Ok(Layout::load(&direct)?);
    }
    let named = PathBuf::from("config/gui").join(format!("{name}.toml"));
    if named.exists() {
        return Ok(Layout::load(&named)?);
    }
    if let Some((n, text)) = EMBEDDED.iter().find(|(n, _)| *n == name) {
        return Ok(Layout::parse(
            text,
            &format!("config/gui/{n}.toml (built in)"),
        )?);
    }
    let mut known: Vec<String> = std::fs::read_dir("config/gui")
        .map(|d| {
            d.flatten()
                .filter_map(|e| {
                    e.file_name()
                        .to_string_lossy()
                        .strip_suffix(".toml")
                        .map(str::to_string)
                })
                .collect()
        })
        .unwrap_or_default();
    known.extend(EMBEDDED.iter().map(|(n, _)| n.to_string()));
    known.sort();
    known.dedup();
    anyhow::bail!(
        "no layout file '{name}' and no config/gui/{name}.toml{}",
        if known.is_empty() {
            String::new()
        } else {
            format!(" (known layouts: {})", known.join(", "))
        }
    )
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let layout = load_layout(&args.layout)?;
    let token = args
        .token
        .or_else(|| std::env::var("MCA_GUI_TOKEN").ok())
        .filter(|t| !t.is_empty());
    let prefix = args.prefix.unwrap_or_else(default_prefix);
    let opts = Options {
        bind: args.bind,
        port: args.port,
        token: token.clone(),
        prefix: prefix.clone(),
    };
    let layout_origin = layout.origin.clone();
    let gui = Gui::start(layout, opts).context("starting the GUI")?;
    let addr = gui.addr();
    let host = if addr.ip().is_unspecified() {
        "127.0.0.1".to_string()
    } else if addr.is_ipv6() {
        format!("[{}]", addr.ip())
    } else {
        addr.ip().to_string()
    };
    let query = token.map(|t| format!("?token={t}")).unwrap_or_default();
    println!(
        "mca gui: {} for prefix '{prefix}' at http://{host}:{}/{query}",
        layout_origin,
        addr.port()
    );
    if !addr.ip().is_loopback() && query.is_empty() {
        println!(
            "mca gui: listening beyond loopback without --token: other hosts can watch, not act"
        );
    }
    std::io::stdout().flush()?;
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(sig, stop.clone())?;
    }
    gui.run(&stop, args.seconds.map(Duration::from_secs_f64))?;
    Ok(ExitCode::SUCCESS)
}
