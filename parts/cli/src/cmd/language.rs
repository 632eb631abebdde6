//! `mca language`: check a DFA file of the tactile language, run words through it, print the
//! id tables of its module edges.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Subcommand;
use mca_language::word::{Describe, parse_word, run_word};
use mca_language::{CommandKind, Dfa, DfaError, Interpreter, Scales, SymbolId, symbol};

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(subcommand)]
    command: Sub,
}

#[derive(Subcommand, Debug)]
enum Sub {
    /// Check a DFA file: every error and warning as FILE:LINE: message.
    Check {
        /// The "DFA-File 1.0" file.
        file: PathBuf,
        /// Fail on warnings too.
        #[arg(long)]
        strict: bool,
    },
    /// Feed a word to a DFA; print each transition, command and mode change.
    Run {
        /// The "DFA-File 1.0" file.
        file: PathBuf,
        /// Tokens separated by spaces: NAME, NAME(p=..,v=..,len=..,dir=DEG,angle=DEG),
        /// tap(X,Y), line(X0,Y0,X1,Y1), arc(X0,Y0,XM,YM,X1,Y1), wait(S).
        #[arg(long, allow_hyphen_values = true)]
        word: String,
        /// Seconds between two inputs.
        #[arg(long, default_value_t = 0.5)]
        gap: f64,
        /// Metres of robot motion per sensor unit of stroke.
        #[arg(long, default_value_t = Scales::default().translate)]
        translate_scale: f64,
        /// Robot rotation per radian of arc.
        #[arg(long, default_value_t = Scales::default().rotate)]
        rotate_scale: f64,
        /// Grip force per unit of pressure.
        #[arg(long, default_value_t = Scales::default().pressure)]
        pressure_scale: f64,
        /// Robot speed per 1/s of symbol speed.
        #[arg(long, default_value_t = Scales::default().speed)]
        speed_scale: f64,
    },
    /// Print the symbol ids and command ids used on the module edges.
    Ids,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    match args.command {
        Sub::Check { file, strict } => check(&file, strict),
        Sub::Run {
            file,
            word,
            gap,
            translate_scale,
            rotate_scale,
            pressure_scale,
            speed_scale,
        } => {
            anyhow::ensure!(
                gap.is_finite() && gap >= 0.0,
                "--gap must be a non-negative number"
            );
            let scales = Scales {
                translate: translate_scale,
                rotate: rotate_scale,
                pressure: pressure_scale,
                speed: speed_scale,
            };
            run_file(&file, &word, gap, scales)
        }
        Sub::Ids => {
            ids();
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn origin(file: &std::path::Path) -> String {
    file.display().to_string()
}

fn check(file: &std::path::Path, strict: bool) -> anyhow::Result<ExitCode> {
    match Dfa::load(file) {
        Ok(loaded) => {
            for w in &loaded.warnings {
                println!("{}", w.render(&origin(file)));
            }
            println!("{}: {}", origin(file), loaded.dfa);
            let failed = strict && !loaded.warnings.is_empty();
            Ok(if failed {
                ExitCode::FAILURE
            } else {
                ExitCode::SUCCESS
            })
        }
        Err(DfaError::Invalid { origin, errors }) => {
            for e in &errors {
                println!("{}", e.render(&origin));
            }
            println!("{origin}: {} error(s)", errors.len());
            Ok(ExitCode::FAILURE)
        }
        Err(e) => Err(e.into()),
    }
}

fn run_file(
    file: &std::path::Path,
    word: &str,
    gap: f64,
    scales: Scales,
) -> anyhow::Result<ExitCode> {
    let loaded = Dfa::load(file).with_context(|| format!("loading {}", file.display()))?;
    for w in &loaded.warnings {
        eprintln!("{}", w.render(&origin(file)));
    }
    let tokens = parse_word(word).context("reading --word")?;
    let dfa = loaded.dfa;
    let mut run = Interpreter::new(dfa.clone(), scales);
    println!(
        "start in state {}: {}",
        dfa.start(),
        dfa.description(dfa.start()).unwrap_or("-")
    );
    let steps = run_word(&mut run, &tokens, gap);
    let width = steps
        .iter()
        .map(|s| s.token.len())
        .max()
        .unwrap_or(0)
        .max(6);
    for step in steps {
        let mut first = true;
        for e in &step.events {
            let head = if first {
                format!("t={:<5.2} {:<width$} ", step.at, step.token)
            } else {
                " ".repeat(width + 9)
            };
            println!("{head}{}", Describe(e, &dfa));
            first = false;
        }
        if first {
            println!("t={:<5.2} {:<width$} (nothing)", step.at, step.token);
        }
    }
    let s = run.state();
    println!("end in state {s}: {}", dfa.description(s).unwrap_or("-"));
    Ok(ExitCode::SUCCESS)
}

fn ids() {
    println!("commands (language.dfa control_out 'command'):");
    for k in CommandKind::all() {
        println!("  {:>4}  {}", k.id(), k.name());
    }
    println!("grasp types (argument a0 of grasp):");
    for (i, g) in mca_language::command::GRASP_TYPES.iter().enumerate() {
        println!("  {i:>4}  {g}");
    }
    println!(
        "custom symbols (language.dfa sensor_in 'symbol'; characters are their Latin-1 code):"
    );
    for (i, name) in symbol::CUSTOM.iter().enumerate() {
        let id = SymbolId(symbol::CUSTOM_BASE + i as u32);
        println!("  {:>4}  {name}", id.0);
    }
}
