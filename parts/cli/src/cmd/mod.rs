//! The subcommands. Each lives in its own file with a clap `Args` struct and a `run` function.

use std::process::ExitCode;

use clap::Subcommand;

// To add a command: `mod NAME;` here, a variant to `Command`, an arm to `run`.
mod admin;
mod bench;
mod bridge;
mod check;
mod graph;
mod gui;
mod language;
mod launch;
mod mission;
mod modules;
mod part;
mod proactive;
mod say;
mod strokes;
mod tactile;

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Proactive execution offline: replay a PDFI file, plot a run, simulate the serving scenario.
    Proactive(proactive::Args),
    /// The tactile language: check a DFA file, run words through it, print the edge id tables.
    Language(language::Args),
    /// Run a system: every part of this host as its own process (the embedded default without CONFIG).
    Launch(launch::Args),
    /// Run one part of a system in the foreground (what launch spawns).
    Part(part::Args),
    /// Validate a system config; errors name file and line.
    Check(check::Args),
    /// Draw the module graph of a config as text, dot, json or mermaid.
    Graph(graph::Args),
    /// The web GUI: widgets bound to a running system's edges, parameters and blackboards.
    Gui(gui::Args),
    /// Inspect a running system: parts, graph, values, parameters, timing.
    Admin(admin::Args),
    /// Say something to the running system's dialog manager and print its answer.
    Say(say::SayArgs),
    /// An interactive prompt to the dialog manager.
    Dialog(say::DialogArgs),
    /// Measure the framework against raw baselines (edge, cycle).
    Bench(bench::Args),
    /// Carry edges that cross hosts over TCP (what launch --host starts); make TLS certificates.
    Bridge(bridge::Args),
    /// List the module types this binary knows, with their parameters.
    Modules(modules::Args),
    /// Run a test mission of thesis 4.5.2 (bottle or cup) in the simulation.
    Mission(mission::Args),
    /// Handwriting and gesture templates: evaluate, classify, record, list.
    Strokes(strokes::Args),
    /// Tactile sensing: contacts of an image, simulated gestures, recording and replay.
    Tactile(tactile::Args),
}

impl Command {
    /// Commands that run or supervise parts must stop those in order, never die of SIGPIPE.
    pub fn supervises_processes(&self) -> bool {
        matches!(
            self,
            Command::Launch(_) | Command::Part(_) | Command::Bridge(_)
        )
    }
}

pub fn run(command: Command) -> anyhow::Result<ExitCode> {
    match command {
        Command::Proactive(a) => proactive::run(a),
        Command::Language(a) => language::run(a),
        Command::Launch(a) => launch::run(a),
        Command::Part(a) => part::run(a),
        Command::Check(a) => check::run(a),
        Command::Graph(a) => graph::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Bridge(a) => bridge::run(a),
        Command::Admin(a) => admin::run(a),
        Command::Gui(a) => gui::run(a),
        Command::Say(a) => say::say(a),
        Command::Dialog(a) => say::dialog(a),
        Command::Modules(a) => modules::run(a),
        Command::Mission(a) => mission::run(a),
        Command::Strokes(a) => strokes::run(a),
        Command::Tactile(a) => tactile::run(a),
    }
}
