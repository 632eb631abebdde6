//! The `mca` command line. One file per command under `cmd/`; `main` prints the error chain.

use std::process::ExitCode;

use clap::Parser;

mod child;
mod cmd;
mod demo;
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
    if !cli.command.supervises_processes() {
        // Like other Unix tools, end quietly when the reader of our output goes away
        // (`mca ... | head`) instead of failing on the next print.
        // SAFETY: resetting a signal disposition to its default before any thread exists.
        unsafe {
            libc::signal(libc::SIGPIPE, libc::SIG_DFL);
        }
    }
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
