//! Where a system config comes from: a file, or the configs embedded in the binary, plus the
//! shared command-line options of the commands that run parts.

use std::path::{Path, PathBuf};

use anyhow::Context;
use mca_config::{MemLoader, System};

/// Config files compiled into the binary, so `mca launch` works from any directory.
const EMBEDDED: &[(&str, &str)] = &[
    ("default.toml", include_str!("../../../config/default.toml")),
    ("demo.toml", include_str!("../../../config/demo.toml")),
    (
        "robot-system.toml",
        include_str!("../../../config/robot-system.toml"),
    ),
    (
        "system/tactile.toml",
        include_str!("../../../config/system/tactile.toml"),
    ),
    (
        "system/robot.toml",
        include_str!("../../../config/system/robot.toml"),
    ),
    (
        "system/planning.toml",
        include_str!("../../../config/system/planning.toml"),
    ),
    (
        "system/dialog.toml",
        include_str!("../../../config/system/dialog.toml"),
    ),
];

/// A config named on the command line: a path, or `embedded:NAME`.
#[derive(Debug, Clone)]
pub enum ConfigSpec {
    File(PathBuf),
    Embedded(String),
}

impl ConfigSpec {
    pub fn parse(s: Option<&str>) -> ConfigSpec {
        match s {
            None => ConfigSpec::Embedded("default.toml".into()),
            Some(s) => match s.strip_prefix("embedded:") {
                Some(name) => ConfigSpec::Embedded(name.to_string()),
                None => ConfigSpec::File(PathBuf::from(s)),
            },
        }
    }

    /// How to name this config to a child process (absolute, so its working directory does not matter).
    pub fn to_arg(&self) -> String {
        match self {
            ConfigSpec::File(p) => std::path::absolute(p)
                .unwrap_or_else(|_| p.clone())
                .display()
                .to_string(),
            ConfigSpec::Embedded(n) => format!("embedded:{n}"),
        }
    }

    /// Loads and checks the system.
    pub fn load(&self) -> anyhow::Result<System> {
        let registry = crate::registry::registry()?;
        let result = match self {
            ConfigSpec::File(p) => mca_config::load(p, &registry),
            ConfigSpec::Embedded(name) => {
                let loader = MemLoader(
                    EMBEDDED
                        .iter()
                        .map(|(n, t)| (Path::new("embedded").join(n), t.to_string()))
                        .collect(),
                );
                mca_config::load_with(&loader, &Path::new("embedded").join(name), &registry)
            }
        };
        result
            .map_err(|e| anyhow::anyhow!("{e}"))
            .with_context(|| format!("invalid config {}", self.to_arg()))
    }
}

/// Applies `MODULE.PARAM=VALUE` overrides from the command line (`mca launch --set`, passed on
/// to every part), checked like config values. A value that would change the module's edges is
/// refused: the wiring was checked against the config's values.
pub fn apply_overrides(sys: &mut System, sets: &[String]) -> anyhow::Result<()> {
    if sets.is_empty() {
        return Ok(());
    }
    let registry = crate::registry::registry()?;
    for s in sets {
        let (path, value) = s
            .split_once('=')
            .with_context(|| format!("--set {s}: expected MODULE.PARAM=VALUE"))?;
        let (module, param) = path
            .split_once('.')
            .with_context(|| format!("--set {s}: expected MODULE.PARAM=VALUE"))?;
        let names: Vec<String> = sys.modules.iter().map(|m| m.name.clone()).collect();
        let m = sys
            .modules
            .iter_mut()
            .find(|m| m.name == module)
            .with_context(|| {
                format!(
                    "--set {s}: no module '{module}' in the system (modules: {})",
                    names.join(", ")
                )
            })?;
        let kind = m
            .params
            .specs()
            .iter()
            .find(|p| p.name == param)
            .map(|p| p.kind)
            .with_context(|| format!("--set {s}: module '{module}' has no parameter '{param}'"))?;
        let v = mca_core::ParamValue::parse(kind, value)
            .map_err(|e| anyhow::anyhow!("--set {s}: {e}"))?;
        m.params
            .set(param, v)
            .map_err(|e| anyhow::anyhow!("--set {s}: {e}"))?;
        let built = registry
            .build(&m.type_name, &m.params)
            .map_err(|e| anyhow::anyhow!("--set {s}: {e}"))?;
        if built.interface() != m.interface {
            anyhow::bail!(
                "--set {s}: this value changes the edges of '{module}'; set it in the config file"
            );
        }
    }
    Ok(())
}

/// The default iceoryx2 service prefix: `MCA_PREFIX` or `mca`.
pub fn default_prefix() -> String {
    std::env::var("MCA_PREFIX").unwrap_or_else(|_| "mca".into())
}

/// Installs the log subscriber: `MCA_LOG` (or `RUST_LOG`) filters, default `info`.
pub fn init_logging() {
    let filter = std::env::var("MCA_LOG")
        .or_else(|_| std::env::var("RUST_LOG"))
        .unwrap_or_else(|_| "info".into());
    let _ = tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::new(filter))
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_target(false)
        .with_timer(tracing_subscriber::fmt::time::uptime())
        .try_init();
}
