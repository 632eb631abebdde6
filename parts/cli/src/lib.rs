//! The `mca` command line. One file per command under `cmd/`; `main` prints the error chain.

use std::process::ExitCode;

use clap::Parser;

mod cmd;
mod registry;
mod system;

/// mca-rs: a modular controller architecture for robots.
#[derive(Parser, Debug)]
#[command(name = "mca", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    command: cmd::Command,
}

/// Entry point of the `mca` binary.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    match cmd::run(cli.command) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            for cause in e.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            ExitCode::FAILURE
        }
    }
}
