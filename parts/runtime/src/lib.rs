//! The part runtime: runs one part of a checked [`System`](mca_config::System) as this process.
//!
//! [`run_part`] builds the part's module instances from a [`Registry`], plans every thread
//! ([`wiring`]: inputs resolved to index runs over plain memory inside a thread, shared slots
//! between threads of the part, iceoryx2 publish-subscribe between parts), then runs each thread's
//! cycle loop ([`thread`]) until the stop flag is set: take inputs, sense pass (lower modules
//! first), control pass (upper modules first), publish. Periodic threads run on absolute
//! deadlines at a fixed phase of each period of CLOCK_MONOTONIC ([`clock::first_deadline`]), so
//! where a thread runs in its period does not depend on when its part started; overruns and
//! lateness are counted in [`ThreadStats`]. Module errors and panics go to the module's supervisor policy.
//!
//! Edges between parts are zero-copy where the wiring allows (`bufs`): a module reads an input
//! fed whole by one remote producer in the received sample, and writes an output that only
//! other parts read into a loaned sample ([`transport::Loan`]) that is sent as it is.
//!
//! Only [`transport`] names iceoryx2 types.

pub mod admin;
pub mod admin_transport;
mod bufs;
pub mod clock;
pub mod rawbench;
pub mod stats;
pub mod thread;
pub mod transport;
pub mod wiring;

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Sender};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use mca_config::{PartId, System};
use mca_core::Registry;

pub use stats::{StatsSummary, ThreadStats};
pub use thread::{ThreadCommand, ThreadShared};
pub use transport::{Transport, TransportError};

/// Why a part could not run.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    /// No part of that name in the system.
    #[error("no part '{0}' in this system")]
    UnknownPart(String),
    /// A module could not be built.
    #[error("module '{module}': {detail}")]
    Build { module: String, detail: String },
    /// A module's `init` failed.
    #[error("module '{module}' failed to initialise: {detail}")]
    Init { module: String, detail: String },
    /// iceoryx2 could not be set up.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// A thread could not be started.
    #[error("cannot start thread '{thread}': {detail}")]
    Thread { thread: String, detail: String },
}

/// How to run a part.
#[derive(Clone)]
pub struct RunOptions {
    /// iceoryx2 service prefix; parts see each other only under the same prefix.
    pub prefix: String,
    /// Set to stop the part in order.
    pub stop: Arc<AtomicBool>,
    /// Stop by itself after this long.
    pub duration: Option<Duration>,
}

/// A running part as the admin tool sees it.
pub struct PartHandle {
    pub name: String,
    pub threads: Vec<Arc<ThreadShared>>,
    pub commands: Vec<Sender<ThreadCommand>>,
    /// Thread index of every module of the part, by name.
    pub module_thread: BTreeMap<String, usize>,
}

/// What a part did, once it stopped.
#[derive(Debug)]
pub struct PartReport {
    pub threads: Vec<StatsSummary>,
    /// Per thread (as `threads`), the lateness samples of its recent window in ns.
    pub lateness_ns: Vec<Vec<u32>>,
    /// A module asked to stop the part (on_error = stop-part) or a thread died.
    pub failed: bool,
}

/// Runs one part until `opts.stop` is set or `opts.duration` passes. `on_start` receives the
/// handle once every thread runs (the admin service hooks in there).
pub fn run_part(
    sys: &System,
    part_name: &str,
    registry: &Registry,
    opts: &RunOptions,
    on_start: impl FnOnce(&PartHandle),
) -> Result<PartReport, RuntimeError> {
    let part: PartId = sys
        .part_by_name(part_name)
        .ok_or_else(|| RuntimeError::UnknownPart(part_name.to_string()))?;
    let transport = Transport::new(&opts.prefix)?;
    // Resources of parts that died before (a crash, SIGKILL) would block our services.
    let cleaned = transport.cleanup_dead();
    if cleaned > 0 {
        tracing::info!("removed resources of {cleaned} dead iceoryx2 node(s)");
    }

    let mut instances = BTreeMap::new();
    for (id, m) in sys
        .modules
        .iter()
        .enumerate()
        .filter(|(_, m)| m.part == part)
    {
        let mut module =
            registry
                .build(&m.type_name, &m.params)
                .map_err(|e| RuntimeError::Build {
                    module: m.name.clone(),
                    detail: e.to_string(),
                })?;
        module.init().map_err(|e| RuntimeError::Init {
            module: m.name.clone(),
            detail: e.to_string(),
        })?;
        instances.insert(id, module);
    }
    let plans = wiring::plan_part(sys, part, &opts.prefix, instances);

    let failed = Arc::new(AtomicBool::new(false));
    let t0 = clock::mono_ns();
    let mut handles = Vec::new();
    let mut shared_all = Vec::new();
    let mut senders = Vec::new();
    let mut module_thread = BTreeMap::new();
    let (ready_tx, ready_rx) = mpsc::channel::<Result<(), String>>();
    for (ti, plan) in plans.into_iter().enumerate() {
        for m in &plan.modules {
            module_thread.insert(m.name.clone(), ti);
        }
        let cycle_ns = plan.trigger.period().map_or(0, |d| d.as_nanos() as u64);
        let shared = Arc::new(ThreadShared {
            stats: Mutex::new(ThreadStats::new(&plan.part, &plan.name, cycle_ns)),
            snapshot: Mutex::new(Vec::new()),
        });
        let (tx, rx) = mpsc::channel();
        senders.push(tx);
        shared_all.push(shared.clone());
        let (stop, failed, transport, ready) = (
            opts.stop.clone(),
            failed.clone(),
            transport.clone(),
            ready_tx.clone(),
        );
        let name = format!("{}/{}", plan.part, plan.name);
        let h = std::thread::Builder::new()
            .name(name.clone())
            .spawn(move || {
                let span = tracing::info_span!("thread", name = %plan.name);
                let _g = span.enter();
                match thread::ThreadRunner::new(
                    plan,
                    &transport,
                    shared,
                    stop.clone(),
                    failed.clone(),
                    rx,
                    t0,
                ) {
                    Ok((runner, _node)) => {
                        let _ = ready.send(Ok(()));
                        Some(runner.run())
                    }
                    Err(e) => {
                        let _ = ready.send(Err(e.to_string()));
                        failed.store(true, Ordering::SeqCst);
                        stop.store(true, Ordering::SeqCst);
                        None
                    }
                }
            })
            .map_err(|e| RuntimeError::Thread {
                thread: name,
                detail: e.to_string(),
            })?;
        handles.push(h);
    }
    drop(ready_tx);
    let mut setup_error = None;
    // One message per thread: ports made (or not). A thread that died first drops its sender.
    for _ in 0..handles.len() {
        match ready_rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => {
                setup_error.get_or_insert(e);
            }
            Err(_) => {
                setup_error.get_or_insert_with(|| "a thread ended before it was ready".to_string());
                break;
            }
        }
    }
    let handle = PartHandle {
        name: part_name.to_string(),
        threads: shared_all,
        commands: senders,
        module_thread,
    };
    let mut admin = None;
    if setup_error.is_none() {
        let view = admin::PartView {
            system: Arc::new(sys.clone()),
            part: part_name.to_string(),
            threads: handle.threads.clone(),
            commands: handle.commands.clone(),
            module_thread: handle.module_thread.clone(),
            started_ns: t0,
        };
        let (transport, stop) = (transport.clone(), opts.stop.clone());
        admin = std::thread::Builder::new()
            .name(format!("{part_name}/admin"))
            .spawn(move || admin::serve(view, transport, stop))
            .ok();
        on_start(&handle);
    }

    if let Some(d) = opts.duration {
        let until = clock::mono_ns() + d.as_nanos() as u64;
        while !opts.stop.load(Ordering::Relaxed) && clock::mono_ns() < until {
            std::thread::sleep(Duration::from_millis(10));
        }
        opts.stop.store(true, Ordering::SeqCst);
    }
    if let Some(a) = admin {
        let _ = a.join();
    }
    let mut threads = Vec::new();
    let mut lateness_ns = Vec::new();
    for h in handles {
        match h.join() {
            Ok(Some(stats)) => {
                threads.push(stats.summary());
                lateness_ns.push(stats.lateness_samples().to_vec());
            }
            Ok(None) => {}
            Err(_) => failed.store(true, Ordering::SeqCst),
        }
    }
    if let Some(e) = setup_error {
        return Err(RuntimeError::Transport(TransportError::Setup {
            what: "thread ports",
            service: part_name.to_string(),
            detail: e,
        }));
    }
    Ok(PartReport {
        threads,
        lateness_ns,
        failed: failed.load(Ordering::SeqCst),
    })
}
