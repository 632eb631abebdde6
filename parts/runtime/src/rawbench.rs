//! Raw iceoryx2 ping-pong, the baseline of `mca bench edge`: the same payloads as the framework
//! benchmark, sent by hand with no framework in between.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;

use crate::transport::{Transport, TransportError};

fn err(what: &'static str, e: impl core::fmt::Debug) -> TransportError {
    TransportError::Setup {
        what,
        service: "raw bench".into(),
        detail: format!("{e:?}"),
    }
}

type Pub = iceoryx2::port::publisher::Publisher<ipc::Service, [f64], ()>;
type Sub = iceoryx2::port::subscriber::Subscriber<ipc::Service, [f64], ()>;

fn ports(
    t: &Transport,
    node_name: &str,
    send: &str,
    recv: &str,
    width: usize,
) -> Result<(Node<ipc::Service>, Pub, Sub), TransportError> {
    let mut config = Config::default();
    config.global.prefix =
        FileName::new(t.file_prefix().as_bytes()).map_err(|e| err("prefix", e))?;
    let node = NodeBuilder::new()
        .name(&NodeName::new(node_name).map_err(|e| err("node name", e))?)
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| err("node", e))?;
    let open = |name: &str| {
        let sn = ServiceName::new(name).map_err(|e| err("service name", e))?;
        node.service_builder(&sn)
            .publish_subscribe::<[f64]>()
            .enable_safe_overflow(true)
            .subscriber_max_buffer_size(1)
            .history_size(1)
            .open_or_create()
            .map_err(|e| err("service", e))
    };
    let s_send = open(send)?;
    let s_recv = open(recv)?;
    let publisher = s_send
        .publisher_builder()
        .initial_max_slice_len(width)
        .create()
        .map_err(|e| err("publisher", e))?;
    let subscriber = s_recv
        .subscriber_builder()
        .buffer_size(1)
        .create()
        .map_err(|e| err("subscriber", e))?;
    Ok((node, publisher, subscriber))
}

/// Polls between two looks at the clock in the raw loops (`SPIN_BATCH` of the runtime's
/// input-triggered threads): the baseline must not pay for clock reads the framework avoids.
const POLLS_PER_CLOCK_READ: u32 = 16;

/// Answers every ping with a copy of its payload until `stop` is set.
pub fn raw_echo(t: &Transport, width: usize, stop: &AtomicBool) -> Result<(), TransportError> {
    let p = t.prefix().to_string();
    let (_node, publisher, subscriber) = ports(
        t,
        "raw-echo",
        &format!("{p}/raw/pong"),
        &format!("{p}/raw/ping"),
        width,
    )?;
    let mut last_refresh = Instant::now();
    let mut polls = 0u32;
    while !stop.load(Ordering::Relaxed) {
        polls = polls.wrapping_add(1);
        match subscriber.receive() {
            Ok(Some(s)) => {
                let out = publisher
                    .loan_slice_uninit(s.payload().len())
                    .map_err(|e| err("loan", e))?;
                out.write_from_slice(s.payload())
                    .send()
                    .map_err(|e| err("send", e))?;
            }
            Ok(None) => std::hint::spin_loop(),
            Err(e) => return Err(err("receive", e)),
        }
        if polls.is_multiple_of(POLLS_PER_CLOCK_READ)
            && last_refresh.elapsed() > Duration::from_millis(100)
        {
            last_refresh = Instant::now();
            let _ = publisher.update_connections();
            let _ = subscriber.update_connections();
        }
    }
    Ok(())
}

/// Round trips of [`raw_ping`]: the time of each, in ns, and when it ended, in order.
#[derive(Debug, Default)]
pub struct RawRounds {
    pub rtt_ns: Vec<u64>,
    pub end: Vec<Instant>,
}

/// Pings until `stop` is set and records every answered round trip (`bench.ping` records
/// alike: time and end of each, onto vectors of its own). The process is paused and resumed
/// from outside while it runs (`mca bench edge` takes turns in windows): a round trip that
/// spans a pause is recorded like any other, and the caller drops it by its end and duration.
///
/// Room for `capacity` round trips is made, and its memory touched, before the first ping.
pub fn raw_ping(
    t: &Transport,
    width: usize,
    capacity: usize,
    stop: &AtomicBool,
) -> Result<RawRounds, TransportError> {
    let p = t.prefix().to_string();
    let (_node, publisher, subscriber) = ports(
        t,
        "raw-ping",
        &format!("{p}/raw/ping"),
        &format!("{p}/raw/pong"),
        width,
    )?;
    let mut out = RawRounds::default();
    let now = Instant::now();
    out.rtt_ns.resize(capacity, 0);
    out.rtt_ns.clear();
    out.end.resize(capacity, now);
    out.end.clear();
    let mut seq = 0u64;
    while !stop.load(Ordering::Relaxed) {
        seq += 1;
        let s = publisher
            .loan_slice_uninit(width)
            .map_err(|e| err("loan", e))?;
        let s = s.write_from_fn(|i| if i == 0 { seq as f64 } else { i as f64 });
        // The clock starts once the payload is written, as `bench.ping` starts it once its
        // module has written the output: both time the path from a written edge to the answer.
        let t0 = Instant::now();
        s.send().map_err(|e| err("send", e))?;
        let mut polls = 0u32;
        // Wait for this sequence number; resend after a while (the echo may not be connected yet).
        loop {
            match subscriber.receive() {
                Ok(Some(r)) if r.payload().first().copied() == Some(seq as f64) => {
                    let end = Instant::now();
                    out.rtt_ns.push(end.duration_since(t0).as_nanos() as u64);
                    out.end.push(end);
                    break;
                }
                Ok(_) => {
                    polls += 1;
                    // The clock only every few polls, as the framework's input-triggered loop
                    // reads it: a read costs ~25 ns here, which would delay noticing the answer.
                    if polls.is_multiple_of(POLLS_PER_CLOCK_READ)
                        && t0.elapsed() > Duration::from_millis(50)
                    {
                        let _ = publisher.update_connections();
                        let _ = subscriber.update_connections();
                        break;
                    }
                    std::hint::spin_loop();
                }
                Err(e) => return Err(err("receive", e)),
            }
        }
    }
    Ok(out)
}

/// A stop flag for a peer process (`mca bench edge` has SIGTERM set it).
pub fn stop_flag() -> Arc<AtomicBool> {
    Arc::new(AtomicBool::new(false))
}
