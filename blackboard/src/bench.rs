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
enum Impl {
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

fn raw_service(
    prefix: &str,
    name: &str,
) -> Result<(Node<Svc>, crate::set::Factory), BlackboardError> {
    let mut config = Config::default();
    config.global.prefix =
        FileName::new(file_prefix(prefix).as_bytes()).map_err(|e| setup("file prefix", name, e))?;
    let node = NodeBuilder::new()
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Svc>()
        .map_err(|e| setup("node", name, e))?;
    let sn = ServiceName::new(&format!("{prefix}/blackboard/{name}"))
        .map_err(|e| setup("service name", name, e))?;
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
    let fail = |e: &dyn core::fmt::Debug| BlackboardError::Send {
        name: "raw".into(),
        version,
        detail: format!("{e:?}"),
    };
    let mut sample = publisher.loan_slice_uninit(size).map_err(|e| fail(&e))?;
    let payload = sample.payload_mut();
    // SAFETY: as in `Writer::send`: a zeroed segment only ever written with whole bytes.
    let area =
        unsafe { std::slice::from_raw_parts_mut(payload.as_mut_ptr().cast::<u8>(), payload.len()) };
    pattern::fill(area, version);
    *sample.user_header_mut() = BoardHeader {
        magic: MAGIC,
        version,
        stamp_ns: monotonic_ns(),
        size: size as u64,
    };
    // SAFETY: fully written above.
    unsafe { sample.assume_init() }
        .send()
        .map_err(|e| fail(&e))?;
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

/// Latencies in ns of both sides, measured in one interleaved run.
#[derive(Debug, Default)]
pub struct Pair {
    pub raw: Vec<u64>,
    pub ours: Vec<u64>,
}

fn ack_name(size: usize) -> String {
    format!("ack-{size}")
}

/// The acknowledged versions `[raw, ours]`, from the reader's 16-byte ack blackboard.
fn acked(ack: &mut crate::Reader) -> [u64; 2] {
    use mca_core::BlackboardReader as _;
    let word = |b: &[u8], i: usize| {
        b.get(i * 8..i * 8 + 8)
            .and_then(|w| w.try_into().ok())
            .map_or(0, u64::from_ne_bytes)
    };
    ack.latest()
        .map_or([0, 0], |a| [word(a.bytes, 0), word(a.bytes, 1)])
}

/// Writes `writes` versions of `size` bytes to both a raw and an our blackboard, alternating
/// which goes first, and returns each write's latency. Lockstep: every write waits until the
/// reader acknowledged the previous one and `pause` passed, so reads never overlap a fill (a
/// 4 MiB fill saturates the memory bus, which would measure the machine, not the code), and
/// interleaving makes drift in the machine's load hit both sides alike.
pub fn writer(
    prefix: &str,
    size: usize,
    writes: u64,
    pause: Duration,
    mut reader_ready: impl FnMut() -> bool,
) -> Result<Pair, BlackboardError> {
    let set = BlackboardSet::new(prefix)?;
    let mut ours = set.writer(&Impl::Ours.board(size), size)?;
    let raw_name = Impl::Raw.board(size);
    let (_node, service) = raw_service(prefix, &raw_name)?;
    let raw = service
        .publisher_builder()
        .initial_max_slice_len(size)
        .max_loaned_samples(1)
        .create()
        .map_err(|e| setup("publisher", &raw_name, e))?;
    let mut ack = set.reader(&ack_name(size))?;
    wait_ready(&mut reader_ready, &|| {
        set.refresh();
        let _ = raw.update_connections();
    })?;
    let mut lat = Pair {
        raw: Vec::with_capacity(writes as usize),
        ours: Vec::with_capacity(writes as usize),
    };
    let mut wait = |side: usize, v: u64| {
        let t = Instant::now();
        while acked(&mut ack)[side] < v && t.elapsed() < Duration::from_millis(50) {
            std::hint::spin_loop();
        }
        let t = Instant::now();
        while t.elapsed() < pause {
            std::hint::spin_loop();
        }
    };
    for v in 1..=writes {
        for first in [v % 2 == 0, v % 2 != 0] {
            if first {
                let t0 = Instant::now();
                raw_write(&raw, size, v)?;
                lat.raw.push(t0.elapsed().as_nanos() as u64);
                wait(0, v);
            } else {
                let t0 = Instant::now();
                ours.publish(&mut |a| pattern::fill(a, v))?;
                lat.ours.push(t0.elapsed().as_nanos() as u64);
                wait(1, v);
            }
        }
    }
    Ok(lat)
}

fn wait_ready(ready: &mut impl FnMut() -> bool, refresh: &dyn Fn()) -> Result<(), BlackboardError> {
    let t = Instant::now();
    while !ready() {
        if t.elapsed() > Duration::from_secs(30) {
            return Err(BlackboardError::Receive {
                name: "bench".into(),
                detail: "the reader process did not get ready".into(),
            });
        }
        refresh();
        std::thread::sleep(Duration::from_millis(1));
    }
    Ok(())
}

/// Reads both blackboards of [`writer`] until version `last` arrived on both (or `timeout`),
/// returning the latency of every read that obtained a new version. `ready` is called once
/// both readers are connected.
pub fn reader(
    prefix: &str,
    size: usize,
    last: u64,
    timeout: Duration,
    ready: impl FnOnce(),
) -> Result<Pair, BlackboardError> {
    let set = BlackboardSet::new(prefix)?;
    let mut ours = set.reader(&Impl::Ours.board(size))?;
    let raw_name = Impl::Raw.board(size);
    let (_node, service) = raw_service(prefix, &raw_name)?;
    let raw: RawSub = service
        .subscriber_builder()
        .buffer_size(1)
        .create()
        .map_err(|e| setup("subscriber", &raw_name, e))?;
    let mut held = None;
    let mut ack = set.writer(&ack_name(size), 16)?;
    let mut seen = [0u64; 2];
    // Outside the timed part: tells the writer which versions were taken.
    let mut acknowledge = |seen: [u64; 2]| {
        ack.publish(&mut |a| {
            a[..8].copy_from_slice(&seen[0].to_ne_bytes());
            a[8..].copy_from_slice(&seen[1].to_ne_bytes());
        })
    };
    acknowledge(seen)?;
    ready();
    let mut lat = Pair {
        raw: Vec::with_capacity(last as usize),
        ours: Vec::with_capacity(last as usize),
    };
    let started = Instant::now();
    while (seen[0] < last || seen[1] < last) && started.elapsed() < timeout {
        let t0 = Instant::now();
        let fresh = raw_latest(&raw, &mut held)?;
        let v = match (&held, fresh) {
            (Some(s), true) => {
                let h: &BoardHeader = s.user_header();
                consume(
                    s.payload(),
                    h.version,
                    Duration::from_nanos(monotonic_ns().saturating_sub(h.stamp_ns)),
                )
            }
            _ => seen[0],
        };
        let ns = t0.elapsed().as_nanos() as u64;
        if v != seen[0] {
            lat.raw.push(ns);
            seen[0] = v;
            acknowledge(seen)?;
        }

        let t0 = Instant::now();
        let v = ours
            .latest()
            .map_or(seen[1], |v| consume(v.bytes, v.version, v.age));
        let ns = t0.elapsed().as_nanos() as u64;
        if v != seen[1] {
            lat.ours.push(ns);
            seen[1] = v;
            acknowledge(seen)?;
        }
    }
    if seen[0] < last || seen[1] < last {
        return Err(BlackboardError::Receive {
            name: raw_name,
            detail: format!("saw versions {seen:?} of {last} before the timeout"),
        });
    }
    Ok(lat)
}

/// The hand-written latest-value receive for a one-borrow subscriber.
#[inline]
fn raw_latest(
    sub: &RawSub,
    held: &mut Option<iceoryx2::sample::Sample<Svc, [u8], BoardHeader>>,
) -> Result<bool, BlackboardError> {
    let fail = |e: &dyn core::fmt::Debug| BlackboardError::Receive {
        name: "raw".into(),
        detail: format!("{e:?}"),
    };
    if held.is_some() {
        if !sub.has_samples().map_err(|e| fail(&e))? {
            return Ok(false);
        }
        *held = None;
    }
    *held = sub.receive().map_err(|e| fail(&e))?;
    Ok(held.is_some())
}
