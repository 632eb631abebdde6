//! [`BlackboardSet`]: the blackboards of one system prefix, the only place that opens iceoryx2
//! services for them.
//!
//! Each blackboard is one publish-subscribe service `PREFIX/blackboard/NAME` of `[u8]` with a
//! [`BoardHeader`]. Latest-value semantics come from the service settings: a one-sample
//! subscriber buffer with safe overflow (a newer version replaces an unread older one, the
//! writer never waits) and a history of one (a late reader gets the current version).

use std::sync::{Arc, Mutex, Weak};
use std::time::{Duration, Instant};

use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;

use crate::error::{BlackboardError, setup};
use crate::header::{BoardHeader, file_prefix};
use crate::reader::Reader;
use crate::writer::{Pub, Writer};

/// The iceoryx2 service type: the thread-safe variant, so writer and reader handles are `Send`
/// and the part runtime can create them on one thread and hand them to a module on another.
pub(crate) type Svc = ipc_threadsafe::Service;
pub(crate) type Factory =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<Svc, [u8], BoardHeader>;

/// Settings every process of a system must share (they are part of the service's identity:
/// opening with settings that do not fit the existing service fails).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Options {
    /// Readers per blackboard. Each costs two areas of shared memory in the writer's segment
    /// (one buffered, one borrowed), so a 4 MiB blackboard with 8 readers takes about 80 MiB.
    pub max_readers: usize,
}

impl Default for Options {
    fn default() -> Self {
        Options { max_readers: 8 }
    }
}

/// What [`BlackboardSet::peek`] learned about one blackboard.
#[derive(Debug, Clone, PartialEq)]
pub struct BoardInfo {
    /// The name without prefix.
    pub name: String,
    /// Size in bytes as the writer declared it (None without a writer).
    pub size: Option<usize>,
    /// The latest version (None when none was published or it did not arrive in time).
    pub version: Option<u64>,
    /// Age of the latest version.
    pub age: Option<Duration>,
    /// Live writers (0 or 1).
    pub writers: usize,
    /// Connected readers, the peeking one not counted.
    pub readers: usize,
}

/// The blackboards of one system prefix: creates writers and readers and lists what exists.
pub struct BlackboardSet {
    node: Node<Svc>,
    config: Config,
    prefix: String,
    options: Options,
    /// Writers handed out, for [`BlackboardSet::refresh`]; dead ones are pruned there.
    writers: Mutex<Vec<Weak<Pub>>>,
}

impl BlackboardSet {
    /// The blackboards of a system prefix (the same prefix the edges of the system use).
    pub fn new(prefix: &str) -> Result<BlackboardSet, BlackboardError> {
        BlackboardSet::with_options(prefix, Options::default())
    }

    /// As [`BlackboardSet::new`] with explicit settings.
    pub fn with_options(prefix: &str, options: Options) -> Result<BlackboardSet, BlackboardError> {
        // Quiet the "no config file" notice: the settings are made here, not read from a file.
        set_log_level(LogLevel::Error);
        let mut config = Config::default();
        let fp = file_prefix(prefix);
        config.global.prefix =
            FileName::new(fp.as_bytes()).map_err(|e| setup("file prefix", &fp, e))?;
        let node_name = format!("blackboards-{}", std::process::id());
        let node = NodeBuilder::new()
            .name(&NodeName::new(&node_name).map_err(|e| setup("node name", &node_name, e))?)
            .config(&config)
            // The part installs its own SIGINT/SIGTERM handling and stops in order.
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Svc>()
            .map_err(|e| setup("node", &node_name, e))?;
        Ok(BlackboardSet {
            node,
            config,
            prefix: prefix.to_string(),
            options,
            writers: Mutex::new(Vec::new()),
        })
    }

    /// The system prefix.
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// The iceoryx2 service name of a blackboard.
    pub fn service_name(&self, name: &str) -> String {
        format!("{}/blackboard/{name}", self.prefix)
    }

    fn open(&self, name: &str, create: bool) -> Result<Factory, BlackboardError> {
        let full = self.service_name(name);
        let sn = ServiceName::new(&full).map_err(|e| setup("service name", name, e))?;
        let builder = self
            .node
            .service_builder(&sn)
            .publish_subscribe::<[u8]>()
            .user_header::<BoardHeader>()
            .enable_safe_overflow(true)
            .subscriber_max_buffer_size(1)
            .history_size(1)
            // One borrowed version per reader: a reader releases its old version before it
            // takes the new one, which halves the shared memory a large blackboard needs.
            .subscriber_max_borrowed_samples(1)
            .max_publishers(1)
            // One more than the configured readers, so `mca admin bb show` can always look.
            .max_subscribers(self.options.max_readers + 1);
        if create {
            builder
                .open_or_create()
                .map_err(|e| setup("service", name, e))
        } else {
            builder.open().map_err(|e| setup("service", name, e))
        }
    }

    /// The writer of a blackboard of `size` bytes. A blackboard has one writer.
    pub fn writer(&self, name: &str, size: usize) -> Result<Writer, BlackboardError> {
        if size == 0 {
            return Err(BlackboardError::ZeroSize {
                name: name.to_string(),
            });
        }
        let service = self.open(name, true)?;
        let publisher = service
            .publisher_builder()
            .initial_max_slice_len(size)
            // write() holds one loan at a time.
            .max_loaned_samples(1)
            .create()
            .map_err(|e| setup("publisher", name, e))?;
        let publisher = Arc::new(publisher);
        if let Ok(mut w) = self.writers.lock() {
            w.push(Arc::downgrade(&publisher));
        }
        Ok(Writer::new(publisher, name, size))
    }

    /// A reader of a blackboard; its size is the writer's.
    pub fn reader(&self, name: &str) -> Result<Reader, BlackboardError> {
        let service = self.open(name, true)?;
        let subscriber = service
            .subscriber_builder()
            .buffer_size(1)
            .create()
            .map_err(|e| setup("subscriber", name, e))?;
        Ok(Reader::new(subscriber, name))
    }

    /// Connects every writer of this set to readers that appeared since its last write, which
    /// is how a late reader of a writer that has gone quiet gets the current version. The part
    /// runtime calls this from its housekeeping (every 100 ms is plenty).
    pub fn refresh(&self) {
        let Ok(mut writers) = self.writers.lock() else {
            return;
        };
        writers.retain(|w| match w.upgrade() {
            Some(p) => {
                let _ = p.update_connections();
                true
            }
            None => false,
        });
    }

    /// When no node of `prefix` is alive any more, removes the small management file iceoryx2
    /// keeps per prefix, so a finished system (or test) leaves nothing in /dev/shm. Returns the
    /// number of files removed. The same cleanup as the runtime's, for users without it.
    pub fn remove_idle_leftovers(prefix: &str) -> usize {
        let mut config = Config::default();
        let fp = file_prefix(prefix);
        let Ok(name) = FileName::new(fp.as_bytes()) else {
            return 0;
        };
        config.global.prefix = name;
        let mut alive = false;
        let _ = Node::<Svc>::list(&config, |state| {
            match state {
                NodeState::Dead(view) => {
                    let _ = view.try_remove_stale_resources();
                }
                _ => alive = true,
            }
            CallbackProgression::Continue
        });
        if alive {
            return 0;
        }
        let Ok(dir) = std::fs::read_dir("/dev/shm") else {
            return 0;
        };
        dir.flatten()
            .filter(|e| {
                let n = e.file_name();
                let n = n.to_string_lossy();
                n.starts_with(&fp) && n.ends_with(".global_mgmt")
            })
            .filter(|e| std::fs::remove_file(e.path()).is_ok())
            .count()
    }

    /// The names of the blackboards that exist under this prefix, sorted.
    pub fn list(&self) -> Result<Vec<String>, BlackboardError> {
        let head = format!("{}/blackboard/", self.prefix);
        let mut names = Vec::new();
        Svc::list(&self.config, |s| {
            if let Some(n) = s.static_details.name().as_str().strip_prefix(&head) {
                names.push(n.to_string());
            }
            CallbackProgression::Continue
        })
        .map_err(|e| BlackboardError::List {
            prefix: self.prefix.clone(),
            detail: format!("{e:?}"),
        })?;
        names.sort();
        names.dedup();
        Ok(names)
    }

    /// Opens a blackboard briefly and reports its size, latest version and age, waiting up to
    /// `wait` for the current version to arrive (it comes when the writer next writes or
    /// refreshes). Creates nothing: an unknown name is an error with near names.
    pub fn peek(&self, name: &str, wait: Duration) -> Result<BoardInfo, BlackboardError> {
        let service = match self.open(name, false) {
            Ok(s) => s,
            Err(e) => {
                let names = self.list()?;
                if names.iter().any(|n| n == name) {
                    return Err(e);
                }
                return Err(BlackboardError::NotFound {
                    name: name.to_string(),
                    prefix: self.prefix.clone(),
                    near: mca_core::near_names(name, names.iter().map(String::as_str)),
                });
            }
        };
        let dynamic = service.dynamic_config();
        let mut size = None;
        dynamic.list_publishers(|p| {
            size = Some(p.max_slice_len);
            CallbackProgression::Continue
        });
        let writers = dynamic.number_of_publishers();
        let readers = dynamic.number_of_subscribers();
        let subscriber = service
            .subscriber_builder()
            .buffer_size(1)
            .create()
            .map_err(|e| setup("subscriber", name, e))?;
        let mut reader = Reader::new(subscriber, name);
        let started = Instant::now();
        let (version, age) = loop {
            use mca_core::BlackboardReader as _;
            if let Some(v) = reader.latest() {
                size = Some(v.bytes.len());
                break (Some(v.version), Some(v.age));
            }
            if writers == 0 || started.elapsed() >= wait {
                break (None, None);
            }
            std::thread::sleep(Duration::from_millis(2));
        };
        Ok(BoardInfo {
            name: name.to_string(),
            size,
            version,
            age,
            writers,
            readers,
        })
    }
}
