//! `mca graph CONFIG --format text|dot|json|mermaid`: draw the configured module graph.

use std::process::ExitCode;

use mca_config::render::{Format, render};

use crate::system::ConfigSpec;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The system config (a path, or embedded:NAME); the embedded default when left out.
    config: Option<String>,
    /// text, dot, json or mermaid.
    #[arg(long, default_value = "text")]
    format: String,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let format = Format::parse(&args.format).ok_or_else(|| {
        anyhow::anyhow!(
            "unknown format '{}' (text, dot, json, mermaid)",
            args.format
        )
    })?;
    let sys = ConfigSpec::parse(args.config.as_deref()).load()?;
    print!("{}", render(&sys, format));
    Ok(ExitCode::SUCCESS)
}
