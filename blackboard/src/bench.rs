//! The measuring loops of `mca bench blackboard` and their baseline: the same work done with
//! hand-written iceoryx2 calls (same service settings, same header, same fill), so the two
//! differ only by this crate's layer.
//!
//! "Write" is loan + fill + send, with `fill` writing the whole area. "Read" is obtaining the
//! latest version's payload slice, version and age after a new version arrived; the reader's
//! own use of the data is excluded (only the slice's pointer is touched).

use std::hint::black_box;
use std::time::{Duration, Instant};

use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use mca_core::BlackboardReader as _;

use crate::error::{BlackboardError, setup};
use crate::header::{BoardHeader, MAGIC, file_prefix, monotonic_ns};
use crate::set::Svc;
use crate::{BlackboardSet, pattern};

/// Which side of the comparison.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Impl {
    /// Hand-written iceoryx2.
    Raw,
    /// This crate's `Writer` and `Reader`.
    Ours,
}

impl Impl {
    fn board(self, size: usize) -> String {
        match self {
            Impl::Raw => format!("raw-{size}"),
            Impl::Ours => format!("ours-{size}"),
        }
    }
}

type RawPub = iceoryx2::port::publisher::Publisher<Svc, [u8], BoardHeader>;
type RawSub = iceoryx2::port::subscriber::Subscriber<Svc, [u8], BoardHeader>;

fn raw_service(prefix: &str, name: &str) -> Result<(Node<Svc>, crate::set::Factory), BlackboardError> {
    let mut config = Config::default();
    config.global.prefix = FileName::new(file_prefix(prefix).as_bytes()).map_err(|e| setup("file prefix", name, e))?;
    let node = NodeBuilder::new()
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Svc>()
        .map_err(|e| setup("node", name, e))?;
    let sn = ServiceName::new(&format!("{prefix}/blackboard/{name}")).map_err(|e| setup("service name", name, e))?;
    let service = node
        .service_builder(&sn)
        .publish_subscribe::<[u8]>()
        .user_header::<BoardHeader>()
        .enable_safe_overflow(true)
        .subscriber_max_buffer_size(1)
        .history_size(1)
        .subscriber_max_borrowed_samples(1)
        .max_publishers(1)
        .max_subscribers(crate::Options::default().max_readers + 1)
        .open_or_create()
        .map_err(|e| setup("service", name, e))?;
    Ok((node, service))
}

#[inline]
fn raw_write(publisher: &RawPub, size: usize, version: u64) -> Result<(), BlackboardError> {
    let fail = |e: &dyn core::fmt::Debug| BlackboardError::Send { name: "raw".into(), version, detail: format!("{e:?}") };
    let mut sample = publisher.loan_slice_uninit(size).map_err(|e| fail(&e))?;
    let payload = sample.payload_mut();
    // SAFETY: as in `Writer::send`: a zeroed segment only ever written with whole bytes.
    let area = unsafe { std::slice::from_raw_parts_mut(payload.as_mut_ptr().cast::<u8>(), payload.len()) };
    pattern::fill(area, version);
    *sample.user_header_mut() = BoardHeader { magic: MAGIC, version, stamp_ns: monotonic_ns(), size: size as u64 };
    // SAFETY: fully written above.
    unsafe { sample.assume_init() }.send().map_err(|e| fail(&e))?;
    Ok(())
}

/// What a read hands the caller, black-boxed so neither side can skip work.
#[inline]
fn consume(bytes: &[u8], version: u64, age: Duration) -> u64 {
    black_box(bytes.as_ptr());
    black_box(bytes.len());
    black_box(age);
    version
}

/// Writes `writes` versions of `size` bytes, pausing `pause` between them so the reader sees
/// each one, and returns each write's latency in ns. `reader_ready` is polled first.
pub fn writer(prefix: &str, which: Impl, size: usize, writes: u64, pause: Duration, mut reader_ready: impl FnMut() -> bool) -> Result<Vec<u64>, BlackboardError> {
    let name = which.board(size);
    let mut lat = Vec::with_capacity(writes as usize);
    let wait = |refresh: &dyn Fn()| {
        let t = Instant::now();
        while t.elapsed() < pause {
            std::hint::spin_loop();
        }
        refresh();
    };
    match which {
        Impl::Ours => {
            let set = BlackboardSet::new(prefix)?;
            let mut w = set.writer(&name, size)?;
            wait_ready(&mut reader_ready, &|| set.refresh())?;
            for v in 1..=writes {
                let t0 = Instant::now();
                w.publish(&mut |a| pattern::fill(a, v))?;
                lat.push(t0.elapsed().as_nanos() as u64);
                wait(&|| ());
            }
        }
        Impl::Raw => {
            let (_node, service) = raw_service(prefix, &name)?;
            let publisher = service.publisher_builder().initial_max_slice_len(size).max_loaned_samples(1).create().map_err(|e| setup("publisher", &name, e))?;
            wait_ready(&mut reader_ready, &|| {
                let _ = publisher.update_connections();
            })?;
            for v in 1..=writes {
                let t0 = Instant::now();
                raw_write(&publisher, size, v)?;
                lat.push(t0.elapsed().as_nanos() as u64);
                wait(&|| ());
            }
        }
    }
    Ok(lat)
}

fn wait_ready(ready: &mut impl FnMut() -> bool, refresh: &dyn Fn()) -> Result<(), BlackboardError> {
    let t = Instant::now();
    while !ready() {
        if t.elapsed() > Duration::from_secs(30) {
            return Err(BlackboardError::Receive { name: "bench".into(), detail: "the reader process did not get ready".into() });
        }
        refresh();
        std::thread::sleep(Duration::from_millis(1));
    }
    Ok(())
}

/// Reads until version `last` arrived (or `timeout`), returning the latency in ns of every
/// read that obtained a new version. `ready` is called once the reader is connected.
pub fn reader(prefix: &str, which: Impl, size: usize, last: u64, timeout: Duration, ready: impl FnOnce()) -> Result<Vec<u64>, BlackboardError> {
    let name = which.board(size);
    let mut lat = Vec::with_capacity(last as usize);
    let started = Instant::now();
    let mut seen = 0u64;
    match which {
        Impl::Ours => {
            let set = BlackboardSet::new(prefix)?;
            let mut r = set.reader(&name)?;
            ready();
            while seen < last && started.elapsed() < timeout {
                let t0 = Instant::now();
                let v = r.latest().map_or(seen, |v| consume(v.bytes, v.version, v.age));
                let ns = t0.elapsed().as_nanos() as u64;
                if v != seen {
                    lat.push(ns);
                    seen = v;
                }
            }
        }
        Impl::Raw => {
            let (_node, service) = raw_service(prefix, &name)?;
            let sub: RawSub = service.subscriber_builder().buffer_size(1).create().map_err(|e| setup("subscriber", &name, e))?;
            let mut held = None;
            ready();
            while seen < last && started.elapsed() < timeout {
                let t0 = Instant::now();
                let fresh = raw_latest(&sub, &mut held)?;
                let v = match (&held, fresh) {
                    (Some(s), true) => {
                        let h: &BoardHeader = s.user_header();
                        consume(s.payload(), h.version, Duration::from_nanos(monotonic_ns().saturating_sub(h.stamp_ns)))
                    }
                    _ => seen,
                };
                let ns = t0.elapsed().as_nanos() as u64;
                if v != seen {
                    lat.push(ns);
                    seen = v;
                }
            }
        }
    }
    if seen < last {
        return Err(BlackboardError::Receive { name, detail: format!("saw version {seen} of {last} before the timeout") });
    }
    Ok(lat)
}

/// The hand-written latest-value receive for a one-borrow subscriber.
#[inline]
fn raw_latest(sub: &RawSub, held: &mut Option<iceoryx2::sample::Sample<Svc, [u8], BoardHeader>>) -> Result<bool, BlackboardError> {
    let fail = |e: &dyn core::fmt::Debug| BlackboardError::Receive { name: "raw".into(), detail: format!("{e:?}") };
    if held.is_some() {
        if !sub.has_samples().map_err(|e| fail(&e))? {
            return Ok(false);
        }
        *held = None;
    }
    *held = sub.receive().map_err(|e| fail(&e))?;
    Ok(held.is_some())
}
