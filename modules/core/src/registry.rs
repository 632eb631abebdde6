//! The registry of module types: one line per type, looked up by the name config files use.

use std::collections::BTreeMap;

use crate::module::Module;
use crate::param::{ParamError, ParamSet, ParamSpec};

/// Everything the framework knows about a module type.
#[derive(Clone)]
pub struct ModuleDescriptor {
    /// The name config files use in `type = "..."`, conventionally `crate.module`.
    pub type_name: &'static str,
    /// One line for `mca modules` and the admin tool.
    pub doc: &'static str,
    /// The parameters with defaults, in the order they are shown.
    pub params: Vec<ParamSpec>,
    /// Creates an instance from checked parameters. Must not touch hardware (that is `init`):
    /// `mca check` builds every instance to learn its interface.
    pub build: fn(&ParamSet) -> Result<Box<dyn Module>, BuildError>,
}

/// A module could not be constructed from its parameters.
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    /// A parameter was missing or had the wrong type.
    #[error(transparent)]
    Param(#[from] ParamError),
    /// The parameters are individually valid but do not make a module.
    #[error("{0}")]
    Invalid(String),
}

/// Registering or looking up a module type failed.
#[derive(Debug, thiserror::Error)]
pub enum RegistryError {
    /// Two types with one name.
    #[error("module type '{0}' is registered twice")]
    Duplicate(String),
    /// No type of that name.
    #[error("unknown module type '{name}'{}", did_you_mean(.near))]
    Unknown { name: String, near: Vec<String> },
    /// The constructor refused.
    #[error("module type '{name}': {source}")]
    Build {
        name: String,
        #[source]
        source: BuildError,
    },
}

fn did_you_mean(names: &[String]) -> String {
    if names.is_empty() {
        String::new()
    } else {
        format!(" (did you mean {}?)", names.join(" or "))
    }
}

/// Module types by name.
#[derive(Clone, Default)]
pub struct Registry {
    types: BTreeMap<&'static str, ModuleDescriptor>,
}

impl Registry {
    pub fn new() -> Registry {
        Registry::default()
    }

    /// Adds a module type.
    pub fn register(&mut self, d: ModuleDescriptor) -> Result<(), RegistryError> {
        if self.types.contains_key(d.type_name) {
            return Err(RegistryError::Duplicate(d.type_name.to_string()));
        }
        self.types.insert(d.type_name, d);
        Ok(())
    }

    /// Looks up a type, suggesting near names when it is unknown.
    pub fn get(&self, name: &str) -> Result<&ModuleDescriptor, RegistryError> {
        self.types.get(name).ok_or_else(|| RegistryError::Unknown {
            name: name.to_string(),
            near: near_names(name, self.types.keys().copied()),
        })
    }

    /// Builds an instance of a type.
    pub fn build(&self, name: &str, params: &ParamSet) -> Result<Box<dyn Module>, RegistryError> {
        let d = self.get(name)?;
        (d.build)(params).map_err(|source| RegistryError::Build {
            name: name.to_string(),
            source,
        })
    }

    /// Every type, sorted by name.
    pub fn iter(&self) -> impl Iterator<Item = &ModuleDescriptor> {
        self.types.values()
    }
}

/// Names within a small edit distance of `name`, closest first (for "did you mean").
pub fn near_names<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> Vec<String> {
    let limit = 2.max(name.chars().count() / 4);
    let mut scored: Vec<(usize, &str)> = candidates
        .into_iter()
        .map(|c| (edit_distance(name, c), c))
        .filter(|(d, c)| *d <= limit || (!name.is_empty() && c.contains(name)))
        .collect();
    scored.sort();
    // Only the closest few: a far second guess is noise next to a one-letter typo.
    let best = scored.first().map_or(0, |(d, _)| *d);
    scored
        .into_iter()
        .filter(|(d, _)| *d <= best + 1)
        .take(3)
        .map(|(_, c)| c.to_string())
        .collect()
}

fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.iter().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, cb) in b.iter().enumerate() {
            let cost = usize::from(ca != cb);
            cur[j + 1] = (prev[j] + cost).min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn near_names_finds_typos() {
        let n = near_names("demo.plnt", ["demo.plant", "demo.pid", "robot.arm"]);
        assert_eq!(n.first().map(String::as_str), Some("demo.plant"));
        assert!(!n.contains(&"robot.arm".to_string()));
    }

    #[test]
    fn edit_distance_counts_operations() {
        assert_eq!(edit_distance("kitten", "sitting"), 3);
        assert_eq!(edit_distance("", "ab"), 2);
    }
}
