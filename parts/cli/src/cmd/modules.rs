//! `mca modules`: the module types of this binary and their parameters.

use std::process::ExitCode;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let registry = crate::registry::registry()?;
    if args.json {
        let list: Vec<_> = registry
            .iter()
            .map(|d| serde_json::json!({"type": d.type_name, "doc": d.doc, "params": d.params}))
            .collect();
        println!("{}", serde_json::to_string_pretty(&list)?);
        return Ok(ExitCode::SUCCESS);
    }
    for d in registry.iter() {
        println!("{}  {}", d.type_name, d.doc);
        for p in &d.params {
            let range = match (p.min, p.max) {
                (Some(a), Some(b)) => format!(" [{a}, {b}]"),
                _ => String::new(),
            };
            println!(
                "    {} ({}, default {}{}): {}",
                p.name, p.kind, p.default, range, p.doc
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}
