//! The `mca` command: launcher, part runner, admin tool and the thesis tools.

fn main() -> std::process::ExitCode {
    mca_cli::main()
}
