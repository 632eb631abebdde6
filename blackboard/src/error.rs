//! Why a blackboard operation failed, naming the blackboard it concerns.

/// A blackboard failure.
#[derive(Debug, thiserror::Error)]
pub enum BlackboardError {
    /// The node, service or port could not be created (wrong name, settings of an existing
    /// service that do not fit, a second writer, shared memory exhausted).
    #[error("blackboard '{name}': cannot create the iceoryx2 {what}: {detail}")]
    Setup {
        what: &'static str,
        name: String,
        detail: String,
    },
    /// A declared size of zero: an area must hold at least one byte.
    #[error("blackboard '{name}': size must be at least 1 byte")]
    ZeroSize { name: String },
    /// Loaning or sending a version failed.
    #[error("blackboard '{name}': publishing version {version} failed: {detail}")]
    Send {
        name: String,
        version: u64,
        detail: String,
    },
    /// Receiving failed.
    #[error("blackboard '{name}': receiving failed: {detail}")]
    Receive { name: String, detail: String },
    /// No blackboard of that name exists under the prefix.
    #[error("no blackboard '{name}' under prefix '{prefix}'{}", did_you_mean(.near))]
    NotFound {
        name: String,
        prefix: String,
        near: Vec<String>,
    },
    /// Listing the services of the prefix failed.
    #[error("listing the blackboards of prefix '{prefix}': {detail}")]
    List { prefix: String, detail: String },
}

fn did_you_mean(near: &[String]) -> String {
    if near.is_empty() {
        String::new()
    } else {
        format!(" (did you mean {}?)", near.join(" or "))
    }
}

impl From<BlackboardError> for mca_core::ModuleError {
    fn from(e: BlackboardError) -> Self {
        mca_core::ModuleError::failed(e.to_string())
    }
}

pub(crate) fn setup(what: &'static str, name: &str, e: impl core::fmt::Debug) -> BlackboardError {
    BlackboardError::Setup {
        what,
        name: name.to_string(),
        detail: format!("{e:?}"),
    }
}
