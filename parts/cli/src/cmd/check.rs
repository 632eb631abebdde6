//! `mca check CONFIG`: validate a system config; errors name file, line and column.

use std::process::ExitCode;

use crate::system::ConfigSpec;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The system config (a path, or embedded:NAME); the embedded default when left out.
    config: Option<String>,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let spec = ConfigSpec::parse(args.config.as_deref());
    let registry = crate::registry::registry()?;
    let result = match &spec {
        ConfigSpec::File(p) => mca_config::load(p, &registry),
        ConfigSpec::Embedded(_) => match spec.load() {
            Ok(s) => Ok(s),
            Err(e) => {
                eprintln!("{e:#}");
                return Ok(ExitCode::FAILURE);
            }
        },
    };
    match result {
        Ok(sys) => {
            let threads: usize = sys.parts.iter().map(|p| p.threads.len()).sum();
            println!(
                "{}: ok: system '{}', {} parts, {} threads, {} groups, {} modules, {} edges ({} between parts)",
                spec.to_arg(),
                sys.name,
                sys.parts.len(),
                threads,
                sys.groups.len(),
                sys.modules.len(),
                sys.connections.len(),
                sys.connections
                    .iter()
                    .filter(|c| sys.is_cross_part(c))
                    .count()
            );
            Ok(ExitCode::SUCCESS)
        }
        Err(errors) => {
            for e in &errors.0 {
                eprintln!("{e}");
            }
            eprintln!("{} error(s)", errors.0.len());
            Ok(ExitCode::FAILURE)
        }
    }
}
