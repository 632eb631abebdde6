//! The subcommands. Each lives in its own file with a clap `Args` struct and a `run` function.

use std::process::ExitCode;

use clap::Subcommand;

// To add a command: `mod NAME;` here, a variant to `Command`, an arm to `run`.
mod modules;

#[derive(Subcommand, Debug)]
pub enum Command {
    /// List the module types this binary knows, with their parameters.
    Modules(modules::Args),
}

pub fn run(command: Command) -> anyhow::Result<ExitCode> {
    match command {
        Command::Modules(a) => modules::run(a),
    }
}
