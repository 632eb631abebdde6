//! `mca say "TEXT"` and `mca dialog`: talk to the dialog manager of the running system.

use std::io::{BufRead, Write};
use std::process::ExitCode;

use mca_admin::Admin;

use crate::system::default_prefix;

/// The module type of the dialog manager MMI.
const DIALOG_TYPE: &str = "planner.dialog";

#[derive(clap::Args, Debug)]
pub struct SayArgs {
    /// What to say, e.g. "get the cup", "stop", "yes".
    text: String,
    /// The dialog module (default: the running system's planner.dialog module).
    #[arg(long)]
    module: Option<String>,
    #[arg(long)]
    prefix: Option<String>,
}

#[derive(clap::Args, Debug)]
pub struct DialogArgs {
    #[arg(long)]
    module: Option<String>,
    #[arg(long)]
    prefix: Option<String>,
}

fn dialog_module(admin: &Admin, module: Option<String>) -> anyhow::Result<String> {
    if let Some(m) = module {
        return Ok(m);
    }
    let found = admin.modules_of_type(DIALOG_TYPE)?;
    found
        .into_iter()
        .next()
        .ok_or_else(|| anyhow::anyhow!("the running system has no {DIALOG_TYPE} module"))
}

pub fn say(a: SayArgs) -> anyhow::Result<ExitCode> {
    let admin = Admin::new(&a.prefix.unwrap_or_else(default_prefix))?;
    let module = dialog_module(&admin, a.module)?;
    println!("{}", admin.request(&module, &a.text)?);
    Ok(ExitCode::SUCCESS)
}

pub fn dialog(a: DialogArgs) -> anyhow::Result<ExitCode> {
    let admin = Admin::new(&a.prefix.unwrap_or_else(default_prefix))?;
    let module = dialog_module(&admin, a.module)?;
    println!("talking to {module}; an empty line or Ctrl-D ends");
    let stdin = std::io::stdin();
    loop {
        print!("you> ");
        std::io::stdout().flush()?;
        let mut line = String::new();
        if stdin.lock().read_line(&mut line)? == 0 || line.trim().is_empty() {
            return Ok(ExitCode::SUCCESS);
        }
        match admin.request(&module, line.trim()) {
            Ok(answer) => println!("robot> {answer}"),
            Err(e) => println!("error: {e}"),
        }
    }
}
