//! Stage one: the raw serde shape of a config file. Unknown fields are rejected here, with the
//! line they are on; nothing is cross-checked yet (that is `check.rs`).

use std::collections::BTreeMap;

use serde::Deserialize;
use toml::Spanned;

/// One config file as written.
#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct RawFile {
    /// Other files to read, relative to this one.
    #[serde(default)]
    pub include: Vec<Spanned<String>>,
    pub system: Option<Spanned<RawSystem>>,
    #[serde(default)]
    pub hosts: BTreeMap<Spanned<String>, Spanned<RawHost>>,
    #[serde(default)]
    pub parts: BTreeMap<Spanned<String>, Spanned<RawPart>>,
    #[serde(default)]
    pub groups: BTreeMap<Spanned<String>, Spanned<RawGroup>>,
    #[serde(default)]
    pub modules: BTreeMap<Spanned<String>, Spanned<RawModule>>,
    #[serde(default)]
    pub edges: Vec<Spanned<RawEdge>>,
    #[serde(default)]
    pub blackboards: BTreeMap<Spanned<String>, Spanned<RawBlackboard>>,
}

/// A named shared-memory area, bound to a writer port and reader ports of modules.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawBlackboard {
    #[serde(default)]
    pub description: String,
    /// `MODULE.PORT` of the one writer (its declaration gives the size).
    pub writer: Spanned<String>,
    /// `MODULE.PORT` of every reader, in any part of the host.
    #[serde(default)]
    pub readers: Vec<Spanned<String>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSystem {
    pub name: Spanned<String>,
    #[serde(default)]
    pub description: String,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawHost {
    /// Address other hosts' bridges connect to, `ip:port` or `name:port`.
    pub address: Spanned<String>,
    /// Address this host's bridge binds, `ip:port`; `address` when absent.
    pub listen: Option<Spanned<String>>,
    /// PEM file of the CA that signs every host's certificate (mutual TLS), relative to this file.
    pub ca: Option<Spanned<String>>,
    /// PEM file of this host's certificate.
    pub cert: Option<Spanned<String>>,
    /// PEM file of this host's private key.
    pub key: Option<Spanned<String>>,
    /// How long the bridge keeps polling after a link's last frame before it naps; `2ms` when
    /// absent.
    pub hot: Option<Spanned<String>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPart {
    #[serde(default)]
    pub description: String,
    pub host: Option<Spanned<String>>,
    /// `never`, `on-failure`, `always`.
    pub restart: Option<Spanned<String>>,
    pub max_restarts: Option<u32>,
    /// First restart delay; doubles each time up to 10 s.
    pub backoff: Option<Spanned<String>>,
    /// Module failure policy for every module of the part: `ignore`, `skip-cycle`, `stop-part`.
    pub on_error: Option<Spanned<String>>,
    #[serde(default)]
    pub threads: BTreeMap<Spanned<String>, Spanned<RawThread>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawThread {
    /// `"1ms"`, `"100us"`, `"0.1s"`, or `"input"` for a thread that runs whenever an input arrives.
    pub cycle: Option<Spanned<String>>,
    /// SCHED_FIFO priority 1-99; absent for normal scheduling.
    pub priority: Option<Spanned<i64>>,
    /// CPU to pin the thread to.
    pub cpu: Option<Spanned<i64>>,
    /// How long before each deadline to stop sleeping and spin.
    pub spin: Option<Spanned<String>>,
    /// Where in each period the deadlines of a periodic thread fall, as an offset from the
    /// clock's multiples of the period.
    pub phase: Option<Spanned<String>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawGroup {
    #[serde(default)]
    pub description: String,
    pub parent: Option<Spanned<String>>,
    #[serde(default)]
    pub control_in: BTreeMap<String, Spanned<OneOrMany>>,
    #[serde(default)]
    pub control_out: BTreeMap<String, Spanned<OneOrMany>>,
    #[serde(default)]
    pub sensor_in: BTreeMap<String, Spanned<OneOrMany>>,
    #[serde(default)]
    pub sensor_out: BTreeMap<String, Spanned<OneOrMany>>,
}

impl RawGroup {
    /// The group's exposed elements of one edge kind, by name.
    pub fn exposed(&self, kind: mca_core::EdgeKind) -> &BTreeMap<String, Spanned<OneOrMany>> {
        use mca_core::EdgeKind;
        match kind {
            EdgeKind::ControlIn => &self.control_in,
            EdgeKind::ControlOut => &self.control_out,
            EdgeKind::SensorIn => &self.sensor_in,
            EdgeKind::SensorOut => &self.sensor_out,
        }
    }
}

/// A group's exposed input element may fan out to several children.
#[derive(Debug, Deserialize, Clone)]
#[serde(untagged)]
pub enum OneOrMany {
    One(String),
    Many(Vec<String>),
}

impl OneOrMany {
    pub fn items(&self) -> Vec<&str> {
        match self {
            OneOrMany::One(s) => vec![s.as_str()],
            OneOrMany::Many(v) => v.iter().map(String::as_str).collect(),
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawModule {
    #[serde(rename = "type")]
    pub type_name: Spanned<String>,
    pub part: Spanned<String>,
    pub thread: Option<Spanned<String>>,
    pub group: Option<Spanned<String>>,
    #[serde(default)]
    pub description: String,
    pub on_error: Option<Spanned<String>>,
    #[serde(default)]
    pub params: BTreeMap<Spanned<String>, Spanned<toml::Value>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawEdge {
    pub from: Spanned<String>,
    pub to: Spanned<String>,
    /// The consumer reads the value of the previous cycle: breaks a loop inside one thread.
    #[serde(default)]
    pub delay: bool,
    /// Age after which the consumer reports the input stale; default three producer cycles.
    pub stale_after: Option<Spanned<String>>,
    /// Whole edges: match the producer's elements to the consumer's elements of the same name,
    /// so an edge can feed part of a wider input (the consumer may have more elements).
    #[serde(default)]
    pub by_name: bool,
}
