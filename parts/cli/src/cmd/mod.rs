//! The subcommands. Each lives in its own file with a clap `Args` struct and a `run` function.

use std::process::ExitCode;

use clap::Subcommand;

// Helpers: add `mod NAME;` here, a variant to `Command` and an arm to `run`.

#[derive(Subcommand, Debug)]
pub enum Command {
}

pub fn run(command: Command) -> anyhow::Result<ExitCode> {
    match command {
    }
}
