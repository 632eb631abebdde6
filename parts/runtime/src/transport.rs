//! iceoryx2 publish-subscribe between parts: the only file of the runtime that names iceoryx2.
//!
//! Each output edge that feeds another part is one service, `PREFIX/SYSTEM/MODULE/EDGE`, carrying
//! `[f64]` slices of the edge's width with an [`EdgeHeader`]. Latest-value semantics come from the
//! service settings: a one-sample subscriber buffer with safe overflow (a slow consumer overwrites,
//! never blocks the producer) and a history of one (a late joiner gets the current value).

use core::fmt::Debug;
use std::cell::Cell;
use std::ptr::NonNull;
use std::rc::Rc;

use iceoryx2::node::NodeView;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;
use iceoryx2::sample_mut::SampleMut;

/// Producer timestamp, sequence number and producer of every sample, 16 bytes: with iceoryx2's
/// own 48-byte chunk header that is one cache line, and the payload starts on the next one
/// (see [`PAYLOAD_ALIGN`]).
#[derive(Debug, Default, Clone, Copy, ZeroCopySend)]
#[repr(C)]
pub struct EdgeHeader {
    /// CLOCK_MONOTONIC of the producer's cycle, in ns (one clock for all parts of a host).
    pub stamp_ns: u64,
    /// Counts samples of this edge from 1, wrapping at 2^32: readers only compare it with the
    /// one they saw last.
    pub seq: u32,
    /// The publisher's process id in the low [`PID_BITS`] bits (0: unknown), flags above.
    pid_flags: u32,
}

/// Bits of [`EdgeHeader`]'s process id: Linux pids stay below 2^22 (`PID_MAX_LIMIT`).
const PID_BITS: u32 = 24;

impl EdgeHeader {
    /// The producer is unreachable; do not trust these values (set by a bridge whose link
    /// dropped), so consumers mark them stale at once.
    pub const STALE: u64 = 1;

    /// A header; `flags` keeps its low 8 bits, a pid that does not fit counts as unknown.
    pub fn new(seq: u32, stamp_ns: u64, flags: u64, pid: u32) -> EdgeHeader {
        let pid = if pid < 1 << PID_BITS { pid } else { 0 };
        EdgeHeader {
            stamp_ns,
            seq,
            pid_flags: pid | (((flags & 0xff) as u32) << PID_BITS),
        }
    }

    /// The header's flags ([`EdgeHeader::STALE`]).
    pub fn flags(&self) -> u64 {
        u64::from(self.pid_flags >> PID_BITS)
    }

    /// Process id of the publisher (0: unknown), so a consumer can tell a producer that is late
    /// from one that is gone ([`EdgeSubscriber::producer_gone`]).
    pub fn pid(&self) -> u32 {
        self.pid_flags & ((1 << PID_BITS) - 1)
    }
}

/// Payload alignment of every edge service: a payload starts on a cache line of its own, and
/// no two chunks share a line. Unaligned, iceoryx2 packs 88-byte chunks of an 8-byte edge back
/// to back, so a sample spanned two or three lines, one of them shared with the chunk loaned
/// next: the producer's loan, right after its send, wrote the line the consumer was about to
/// read.
pub const PAYLOAD_ALIGN: usize = 64;

/// A transport failure, with the service it concerns.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// The node, service or port could not be created.
    #[error("iceoryx2 {what} for '{service}': {detail}")]
    Setup {
        what: &'static str,
        service: String,
        detail: String,
    },
    /// Sending failed.
    #[error("iceoryx2 send on '{service}': {detail}")]
    Send { service: String, detail: String },
    /// Receiving failed.
    #[error("iceoryx2 receive on '{service}': {detail}")]
    Receive { service: String, detail: String },
}

fn setup(what: &'static str, service: &str, e: impl Debug) -> TransportError {
    TransportError::Setup {
        what,
        service: service.to_string(),
        detail: format!("{e:?}"),
    }
}

/// iceoryx2 settings for one system prefix: the file prefix keeps the shared-memory files of
/// concurrently running systems (and tests) apart and countable.
#[derive(Clone)]
pub struct Transport {
    config: Config,
    prefix: String,
}

/// The iceoryx2 file prefix of a system prefix: one definition for edges and blackboards, so
/// both live in one namespace in /dev/shm and go away with one cleanup.
fn file_prefix(prefix: &str) -> String {
    mca_blackboard::file_prefix(prefix)
}

impl Transport {
    /// Settings for a service prefix (e.g. `mca` or a test's unique name).
    pub fn new(prefix: &str) -> Result<Transport, TransportError> {
        // Quiet the "no config file" notice: the settings are made here, not read from a file.
        set_log_level(LogLevel::Error);
        let mut config = Config::default();
        let fp = file_prefix(prefix);
        config.global.prefix =
            FileName::new(fp.as_bytes()).map_err(|e| setup("file prefix", &fp, e))?;
        Ok(Transport {
            config,
            prefix: prefix.to_string(),
        })
    }

    /// The service-name prefix.
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// The shared-memory file prefix (what to count in /dev/shm).
    pub fn file_prefix(&self) -> String {
        file_prefix(&self.prefix)
    }

    /// A plain iceoryx2 node with these settings (for the admin and blackboard services).
    pub(crate) fn raw_node(&self, name: &str) -> Result<Node<ipc::Service>, TransportError> {
        let node_name = NodeName::new(name).map_err(|e| setup("node name", name, e))?;
        NodeBuilder::new()
            .name(&node_name)
            .config(&self.config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| setup("node", name, e))
    }

    /// A node for one thread of a part; ports are created from it on that thread.
    pub fn node(&self, name: &str) -> Result<EdgeNode, TransportError> {
        let node_name = NodeName::new(name).map_err(|e| setup("node name", name, e))?;
        let node = NodeBuilder::new()
            .name(&node_name)
            .config(&self.config)
            // The part installs its own SIGINT/SIGTERM handling and stops in order.
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| setup("node", name, e))?;
        Ok(EdgeNode { node })
    }

    /// Removes what dead processes of this prefix left behind; returns how many nodes were cleaned.
    pub fn cleanup_dead(&self) -> usize {
        let mut cleaned = 0;
        let _ = Node::<ipc::Service>::list(&self.config, |state| {
            if let NodeState::Dead(view) = state
                && view.try_remove_stale_resources().is_ok()
            {
                cleaned += 1;
            }
            CallbackProgression::Continue
        });
        cleaned
    }

    /// When no node of this prefix is alive any more, removes the small global management
    /// segment iceoryx2 keeps per prefix, so a finished system leaves nothing in /dev/shm.
    /// Returns the number of files removed.
    pub fn remove_idle_leftovers(&self) -> usize {
        self.cleanup_dead();
        mca_blackboard::BlackboardSet::remove_idle_leftovers(&self.prefix)
    }

    /// The pids of live nodes of this prefix with their names (for the launcher and admin tool).
    pub fn alive_nodes(&self) -> Vec<(u32, String)> {
        let mut out = Vec::new();
        let _ = Node::<ipc::Service>::list(&self.config, |state| {
            if let NodeState::Alive(view) = state
                && let Some(d) = view.details().as_ref()
            {
                out.push((d.process_id().value() as u32, d.name().as_str().to_string()));
            }
            CallbackProgression::Continue
        });
        out
    }
}

/// One iceoryx2 node.
pub struct EdgeNode {
    node: Node<ipc::Service>,
}

impl EdgeNode {
    fn service(
        &self,
        name: &str,
    ) -> Result<
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<
            ipc::Service,
            [f64],
            EdgeHeader,
        >,
        TransportError,
    > {
        let sn = ServiceName::new(name).map_err(|e| setup("service name", name, e))?;
        self.node
            .service_builder(&sn)
            .publish_subscribe::<[f64]>()
            .user_header::<EdgeHeader>()
            .payload_alignment(
                Alignment::new(PAYLOAD_ALIGN)
                    .ok_or_else(|| setup("payload alignment", name, PAYLOAD_ALIGN))?,
            )
            .enable_safe_overflow(true)
            .subscriber_max_buffer_size(1)
            .history_size(1)
            .subscriber_max_borrowed_samples(2)
            .open_or_create()
            .map_err(|e| setup("service", name, e))
    }

    /// A publisher for an edge of `width` elements.
    pub fn publisher(&self, name: &str, width: usize) -> Result<EdgePublisher, TransportError> {
        let service = self.service(name)?;
        let publisher = service
            .publisher_builder()
            .initial_max_slice_len(width.max(1))
            // One loan at a time is all an edge needs (the next one is loaned after the send),
            // and it is what makes `reclaim` allocate nothing.
            .max_loaned_samples(1)
            .create()
            .map_err(|e| setup("publisher", name, e))?;
        let _ = publisher.update_connections();
        Ok(EdgePublisher {
            publisher,
            name: name.to_string(),
            seq: 0,
            pid: std::process::id(),
            lent: Rc::new(Cell::new(false)),
        })
    }

    /// A subscriber for an edge.
    pub fn subscriber(&self, name: &str) -> Result<EdgeSubscriber, TransportError> {
        let service = self.service(name)?;
        let subscriber = service
            .subscriber_builder()
            .buffer_size(1)
            .create()
            .map_err(|e| setup("subscriber", name, e))?;
        let _ = subscriber.update_connections();
        Ok(EdgeSubscriber {
            subscriber,
            name: name.to_string(),
            latest: None,
            previous: None,
            producer: ProducerWatch::default(),
        })
    }
}

/// Edges up to this many elements (512 B) are filled right after each send; larger ones when the
/// module first writes part of them (see [`Loan`]). Measured at 8 B (eager faster), 520 B (alike)
/// and 4 KiB (lazy faster: eager added 40-50 ns a hop, though the fill runs after the send).
const EAGER_FILL_MAX: usize = 64;

/// Sends one output edge, either by copying values into a fresh sample ([`EdgePublisher::send`])
/// or zero-copy: the module writes straight into a sample loaned ahead of the cycle
/// ([`EdgePublisher::loan`], [`EdgePublisher::send_loan`]).
pub struct EdgePublisher {
    publisher: Publisher<ipc::Service, [f64], EdgeHeader>,
    name: String,
    seq: u32,
    pid: u32,
    /// Set while a loan from [`EdgePublisher::send_loan`] stands for the sample sent last (not
    /// yet filled): this publisher must loan nothing else then, or the chunk those values are
    /// in could be handed out and overwritten.
    lent: Rc<Cell<bool>>,
}

/// A loaned sample of an output edge, holding the edge's current values: edge values persist
/// across cycles, so a module that writes one element must find the others in place.
///
/// A loan made right after a send of a wide edge (over [`EAGER_FILL_MAX`] elements) is not
/// filled yet: until it is, the edge's values are those of the sample just sent (`previous`),
/// and the fill happens at the module's first partial write ([`EdgeOut::with_previous`](mca_core::EdgeOut::with_previous)), before the
/// loan is sent, or never, when the module overwrites the whole edge. The copy right after
/// each send, which a whole-edge writer did not need, cost its peer time: its writes pulled
/// 4 KiB of cache lines away from the core that was just then reading the edge.
pub struct Loan {
    sample: SampleMut<ipc::Service, [f64], EdgeHeader>,
    /// Where the edge's values are while the sample is not filled: the payload of the sample
    /// this publisher sent last, its length, and the publisher's flag that it must not loan
    /// until then.
    previous: Option<Pending>,
}

/// The values an unfilled [`Loan`] stands for; lets its publisher loan again when it goes
/// (filled, or the loan dropped).
struct Pending {
    ptr: NonNull<f64>,
    len: usize,
    lent: Rc<Cell<bool>>,
}

impl Pending {
    fn values(&self) -> &[f64] {
        // SAFETY: `Pending` is made only by `EdgePublisher::send_loan`, for the payload of the
        // chunk it just sent, `len` initialised f64 in this publisher's data segment, which
        // stays mapped while the publisher (and so this loan) lives. Subscribers map it
        // read-only; only this publisher writes chunks, and only chunks it has loaned, and it
        // loans nothing while `lent` is set, i.e. while this lives. So nobody writes it.
        unsafe { std::slice::from_raw_parts(self.ptr.as_ptr().cast_const(), self.len) }
    }
}

impl Drop for Pending {
    fn drop(&mut self) {
        self.lent.set(false);
    }
}

impl Loan {
    fn filled(sample: SampleMut<ipc::Service, [f64], EdgeHeader>) -> Loan {
        Loan {
            sample,
            previous: None,
        }
    }

    /// The edge's values.
    #[inline]
    pub fn values(&self) -> &[f64] {
        match &self.previous {
            Some(p) => p.values(),
            None => self.sample.payload(),
        }
    }

    /// The edge's values, writable in place (filled first).
    #[inline]
    pub fn values_mut(&mut self) -> &mut [f64] {
        self.fill();
        self.sample.payload_mut()
    }

    /// The sample's memory and, while it is not filled, the values it stands for: what
    /// [`EdgeOut::with_previous`](mca_core::EdgeOut::with_previous) takes. Call
    /// [`Loan::mark_filled`] when the module filled it.
    #[inline]
    pub fn out_parts(&mut self) -> (&mut [f64], Option<&[f64]>) {
        // The chunk `previous` points into is not the one `payload_mut` gives (`send_loan`
        // makes no `Pending` when it gets the same chunk back), so the two do not overlap.
        let previous = self.previous.as_ref().map(Pending::values);
        (self.sample.payload_mut(), previous)
    }

    /// The module filled the sample (wrote it whole, or through a partial write).
    #[inline]
    pub fn mark_filled(&mut self) {
        self.previous = None;
    }

    #[inline]
    fn fill(&mut self) {
        if self.previous.is_some() {
            self.fill_now();
        }
    }

    #[cold]
    #[inline(never)]
    fn fill_now(&mut self) {
        let (dst, previous) = self.out_parts();
        mca_core::EdgeOut::with_previous(dst, previous).fill();
        self.mark_filled();
    }
}

impl EdgePublisher {
    /// The header of the next sample sent: the next sequence number, this process's pid.
    #[inline]
    fn next_header(&mut self, stamp_ns: u64, flags: u64) -> EdgeHeader {
        self.seq = self.seq.wrapping_add(1);
        EdgeHeader::new(self.seq, stamp_ns, flags, self.pid)
    }

    /// Refuses a loan while an unfilled loan of [`EdgePublisher::send_loan`] stands for the
    /// sample sent last (see [`Loan`]).
    fn check_not_lent(&self) -> Result<(), TransportError> {
        if self.lent.get() {
            return Err(self.send_error(
                "a loan from send_loan is not filled yet: send it, or write it whole, first",
            ));
        }
        Ok(())
    }

    fn send_error(&self, e: impl Debug) -> TransportError {
        TransportError::Send {
            service: self.name.clone(),
            detail: format!("{e:?}"),
        }
    }

    /// Loans a sample, copies `values` into it and sends it.
    #[inline]
    pub fn send(&mut self, values: &[f64], stamp_ns: u64) -> Result<(), TransportError> {
        self.send_flagged(values, stamp_ns, 0)
    }

    /// Sends with header flags (a bridge forwarding a remote edge uses [`EdgeHeader::STALE`]).
    #[inline]
    pub fn send_flagged(
        &mut self,
        values: &[f64],
        stamp_ns: u64,
        flags: u64,
    ) -> Result<(), TransportError> {
        self.check_not_lent()?;
        let mut sample = self
            .publisher
            .loan_slice_uninit(values.len())
            .map_err(|e| self.send_error(e))?;
        *sample.user_header_mut() = self.next_header(stamp_ns, flags);
        let sample = sample.write_from_slice(values);
        sample.send().map_err(|e| self.send_error(e))?;
        Ok(())
    }

    /// Sends the f64 elements whose little-endian bytes are `bytes` (a bridge forwarding a
    /// frame): one copy, from the receive buffer into the sample. `bytes` must be a whole
    /// number of elements.
    pub fn send_bytes(
        &mut self,
        bytes: &[u8],
        stamp_ns: u64,
        flags: u64,
    ) -> Result<(), TransportError> {
        if !bytes.len().is_multiple_of(8) {
            return Err(TransportError::Send {
                service: self.name.clone(),
                detail: format!("{} bytes are not whole f64 elements", bytes.len()),
            });
        }
        let n = bytes.len() / 8;
        self.check_not_lent()?;
        let mut sample = self
            .publisher
            .loan_slice_uninit(n)
            .map_err(|e| self.send_error(e))?;
        *sample.user_header_mut() = self.next_header(stamp_ns, flags);
        #[cfg(target_endian = "big")]
        compile_error!("send_bytes copies little-endian f64 bytes as they are");
        let dst = sample.payload_mut();
        // SAFETY: `dst` holds exactly `n` f64 slots, `n * 8 == bytes.len()` bytes, and the
        // receive buffer does not overlap a freshly loaned chunk. Every byte is written, so
        // every element is initialised (any bit pattern is a valid f64).
        let sample = unsafe {
            std::ptr::copy_nonoverlapping(
                bytes.as_ptr(),
                dst.as_mut_ptr().cast::<u8>(),
                bytes.len(),
            );
            sample.assume_init()
        };
        sample.send().map_err(|e| self.send_error(e))?;
        Ok(())
    }

    /// Takes back the chunks subscribers returned since the last loan or send, which iceoryx2
    /// otherwise does in the next `send`. Meant for while this publisher's one loan is held
    /// (a [`Loan`] from it lives): iceoryx2 0.10's loan takes back returned chunks first and
    /// only then checks the number of loans, so with the one permitted loan held the attempt
    /// fails with `ExceedsMaxLoans` having allocated nothing. (Without a loan held it would
    /// loan a chunk and drop it again: harmless, only slower.)
    ///
    /// Why: taking a returned chunk back reads a cache line the consumer's core wrote last. A
    /// hand-written publisher pays that in its loan, before it writes its output; the runtime
    /// calls this at the module's first write, so the framework pays it at the same place
    /// rather than in the send after the module (`mca bench edge`, docs/mca-runtime.md).
    #[inline]
    pub fn reclaim(&self) {
        let _ = self.publisher.loan_slice_uninit(1);
    }

    /// Loans a sample filled with `current`, for a module to write in place. Runs before the
    /// cycle, off the path from input to output. `None` when no chunk is free: the caller then
    /// writes its own buffer and uses [`EdgePublisher::send`].
    pub fn loan(&mut self, current: &[f64]) -> Option<Loan> {
        self.check_not_lent().ok()?;
        let s = self.publisher.loan_slice_uninit(current.len()).ok()?;
        Some(Loan::filled(s.write_from_slice(current)))
    }

    /// Sends a loaned sample (filled first, if the module did not), then loans the next one,
    /// which stands for the values just sent until it is filled (see [`Loan`]), so nothing is
    /// copied between the module's write and the consumer's read. When no next sample can be
    /// loaned, the values go to `keep` instead and `None` comes back: the caller's buffer
    /// holds the edge's values again.
    #[inline]
    pub fn send_loan(
        &mut self,
        mut loan: Loan,
        stamp_ns: u64,
        flags: u64,
        keep: &mut [f64],
    ) -> Result<Option<Loan>, TransportError> {
        loan.fill();
        let mut sample = loan.sample;
        *sample.user_header_mut() = self.next_header(stamp_ns, flags);
        let sent_ptr = sample.payload().as_ptr();
        let len = sample.payload().len();
        let sent = sample.send().map_err(|e| self.send_error(e));
        // SAFETY: the chunk just handed over lies in this publisher's data segment, which stays
        // mapped while the publisher lives. Subscribers map it read-only, and only this
        // publisher writes chunks, and only chunks it has loaned; it loans nothing until the
        // next loan is filled (a loan does not touch payload memory). So these are the values
        // just sent, and nobody writes them while they are read.
        let old = unsafe { std::slice::from_raw_parts(sent_ptr, len) };
        let next = match self.publisher.loan_slice_uninit(len) {
            // SAFETY: the same chunk, its payload still the `len` initialised f64 just sent.
            Ok(s) if s.payload().as_ptr().cast::<f64>() == sent_ptr => {
                Some(Loan::filled(unsafe { s.assume_init() }))
            }
            // A small edge is filled at once: the copy is a few cache lines, and it leaves them
            // in this core's cache for the module's write (at 8 B, filling later measured
            // slower: the first write of the cycle then fetched the line from the other core).
            Ok(s) if len <= EAGER_FILL_MAX => Some(Loan::filled(s.write_from_slice(old))),
            // SAFETY: a chunk of the mapped data segment, whose every byte holds a value (zero
            // from its creation, or an earlier sample's f64), and any bit pattern is an f64.
            // Its values are not read before it is filled from `previous`: `Loan::values`
            // gives `previous` until then.
            Ok(s) => {
                let previous = NonNull::new(sent_ptr.cast_mut()).map(|ptr| {
                    self.lent.set(true);
                    Pending {
                        ptr,
                        len,
                        lent: self.lent.clone(),
                    }
                });
                Some(Loan {
                    sample: unsafe { s.assume_init() },
                    previous,
                })
            }
            Err(_) => {
                let n = keep.len().min(len);
                keep[..n].copy_from_slice(&old[..n]);
                None
            }
        };
        if let Err(e) = sent {
            // Not sent: the values stay the edge's, in the caller's buffer.
            let n = keep.len().min(len);
            keep[..n].copy_from_slice(&old[..n]);
            return Err(e);
        }
        Ok(next)
    }

    /// Loans a zeroed sample of `len` elements, for values that arrive piece by piece (a
    /// bridge reading a frame from its socket straight into shared memory).
    pub fn loan_zeroed(&mut self, len: usize) -> Result<Loan, TransportError> {
        self.check_not_lent()?;
        let s = self
            .publisher
            .loan_slice(len)
            .map_err(|e| self.send_error(e))?;
        Ok(Loan::filled(s))
    }

    /// Sends a loaned sample as it is (no next loan, unlike [`EdgePublisher::send_loan`]), then
    /// copies the values sent into `keep`: after the send, off the path to the consumer.
    pub fn send_loaned(
        &mut self,
        mut loan: Loan,
        stamp_ns: u64,
        flags: u64,
        keep: &mut [f64],
    ) -> Result<(), TransportError> {
        loan.fill();
        let mut sample = loan.sample;
        *sample.user_header_mut() = self.next_header(stamp_ns, flags);
        let sent_ptr = sample.payload().as_ptr();
        let len = sample.payload().len().min(keep.len());
        sample.send().map_err(|e| self.send_error(e))?;
        // SAFETY: as in `send_loan`: the chunk stays mapped while the publisher lives, and only
        // this publisher writes its chunks, only ones it has loaned, and it loans nothing before
        // this copy is done; `len` is within the sample.
        let sent = unsafe { std::slice::from_raw_parts(sent_ptr, len) };
        keep[..len].copy_from_slice(sent);
        Ok(())
    }

    /// Connects to subscribers that appeared since the last call.
    pub fn refresh(&self) {
        let _ = self.publisher.update_connections();
    }

    pub fn name(&self) -> &str {
        &self.name
    }
}

/// Receives one remote output edge and keeps its latest sample in shared memory (zero-copy: the
/// consumer reads the values where the producer wrote them).
pub struct EdgeSubscriber {
    subscriber: Subscriber<ipc::Service, [f64], EdgeHeader>,
    name: String,
    latest: Option<Sample<ipc::Service, [f64], EdgeHeader>>,
    /// The sample `latest` replaced, handed back to the producer by [`EdgeSubscriber::release`]
    /// after the cycle: returning it costs time that should not sit between a sample's
    /// arrival and the cycle that reacts to it.
    previous: Option<Sample<ipc::Service, [f64], EdgeHeader>>,
    producer: ProducerWatch,
}

impl EdgeSubscriber {
    /// Takes the sample that arrived, if any, and keeps it as the newest. Returns true when one
    /// arrived.
    ///
    /// One `receive` per call: with a one-sample buffer and safe overflow the queue holds only
    /// the newest sample, so a second call would only find it empty, and it cost ~100 ns between
    /// a sample's arrival and the cycle that reacts to it.
    #[inline]
    pub fn poll(&mut self) -> Result<bool, TransportError> {
        // The replaced sample of a caller that did not release would exceed the borrow limit.
        if self.previous.is_some() {
            self.previous = None;
        }
        match self.subscriber.receive() {
            Ok(Some(s)) => {
                // The first reads of a sample miss the cache (the producer wrote it on the other
                // core), and the runtime reads its header long before the module reads its values:
                // asked for together now, the misses overlap instead of following each other.
                prefetch(s.header());
                prefetch(s.user_header());
                prefetch(s.payload().as_ptr());
                self.previous = self.latest.replace(s);
                Ok(true)
            }
            Ok(None) => Ok(false),
            Err(e) => Err(TransportError::Receive {
                service: self.name.clone(),
                detail: format!("{e:?}"),
            }),
        }
    }

    /// Returns the replaced sample to its producer (call after the cycle).
    #[inline]
    pub fn release(&mut self) {
        self.previous = None;
    }

    /// The newest values, if any sample arrived yet.
    #[inline]
    pub fn values(&self) -> Option<&[f64]> {
        self.latest.as_ref().map(|s| s.payload())
    }

    /// Header of the newest sample.
    #[inline]
    pub fn header(&self) -> Option<EdgeHeader> {
        self.latest.as_ref().map(|s| *s.user_header())
    }

    /// Whether the process that published the newest sample has exited (a part killed, or a
    /// bridge gone). Costs a system call; the runtime asks only about inputs already older than
    /// three producer cycles.
    pub fn producer_gone(&mut self) -> bool {
        match self.header() {
            Some(h) => self.producer.gone(u64::from(h.pid())),
            None => false,
        }
    }

    /// Connects to publishers that appeared since the last call.
    pub fn refresh(&self) {
        let _ = self.subscriber.update_connections();
    }

    pub fn name(&self) -> &str {
        &self.name
    }
}

/// Asks the CPU to bring the cache line at `p` into this core's cache, without waiting for it.
/// A hint: it never faults, whatever the address.
#[inline(always)]
fn prefetch<T>(p: *const T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch reads nothing architecturally and cannot fault.
    unsafe {
        core::arch::x86_64::_mm_prefetch::<{ core::arch::x86_64::_MM_HINT_T0 }>(p.cast());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

/// Watches the process behind a pid through a pidfd, which turns readable when the process
/// exits, zombie or reaped, so a killed part counts as gone before its launcher reaps it.
#[derive(Default)]
struct ProducerWatch {
    pid: u64,
    fd: Option<std::os::fd::OwnedFd>,
    gone: bool,
}

impl ProducerWatch {
    fn gone(&mut self, pid: u64) -> bool {
        if pid == 0 {
            return false;
        }
        if pid != self.pid {
            self.pid = pid;
            self.gone = false;
            // None: no such process any more, or no pidfd support; kill(2) below answers
            // then (it cannot see a zombie, but still sees a reaped process).
            self.fd = pidfd_open(pid);
        }
        if self.gone {
            return true;
        }
        match &self.fd {
            Some(fd) => {
                use std::os::fd::AsRawFd;
                let mut p = libc::pollfd {
                    fd: fd.as_raw_fd(),
                    events: libc::POLLIN,
                    revents: 0,
                };
                // SAFETY: one valid pollfd, zero timeout.
                let n = unsafe { libc::poll(&mut p, 1, 0) };
                self.gone = n > 0 && p.revents & libc::POLLIN != 0;
            }
            None => self.gone = !process_exists(self.pid),
        }
        self.gone
    }
}

fn pidfd_open(pid: u64) -> Option<std::os::fd::OwnedFd> {
    use std::os::fd::FromRawFd;
    let pid = libc::pid_t::try_from(pid).ok()?;
    // SAFETY: pidfd_open(2) takes a pid and flags and returns a new descriptor or -1.
    let fd = unsafe { libc::syscall(libc::SYS_pidfd_open, pid, 0) };
    if fd < 0 {
        return None;
    }
    // SAFETY: a fresh descriptor that nothing else owns.
    Some(unsafe { std::os::fd::OwnedFd::from_raw_fd(fd as i32) })
}

fn process_exists(pid: u64) -> bool {
    let Ok(pid) = libc::pid_t::try_from(pid) else {
        return true;
    };
    // SAFETY: signal 0 only checks that the process exists.
    let r = unsafe { libc::kill(pid, 0) };
    r == 0 || std::io::Error::last_os_error().raw_os_error() != Some(libc::ESRCH)
}

#[cfg(test)]
mod tests {
    use mca_core::EdgeOut;

    use super::*;

    /// The newest values on `sub` once a sample arrived.
    fn received(sub: &mut EdgeSubscriber) -> Vec<f64> {
        let until = std::time::Instant::now() + std::time::Duration::from_secs(5);
        while std::time::Instant::now() < until {
            if sub.poll().expect("receive") {
                let v = sub.values().map(<[f64]>::to_vec).unwrap_or_default();
                sub.release();
                return v;
            }
            std::thread::yield_now();
        }
        Vec::new()
    }

    #[test]
    fn an_edge_header_keeps_pid_and_flags_apart_in_16_bytes() {
        assert_eq!(std::mem::size_of::<EdgeHeader>(), 16);
        let h = EdgeHeader::new(7, 123, EdgeHeader::STALE, 4_194_303);
        assert_eq!(
            (h.seq, h.stamp_ns, h.flags(), h.pid()),
            (7, 123, 1, 4_194_303)
        );
        let h = EdgeHeader::new(1, 5, 0, 42);
        assert_eq!((h.flags(), h.pid()), (0, 42));
        // Only the low 8 bits of flags have room; a pid past the field counts as unknown and
        // must not spill into the flags.
        let h = EdgeHeader::new(1, 5, 0x1ff, 1 << PID_BITS);
        assert_eq!((h.flags(), h.pid()), (0xff, 0));
        let h = EdgeHeader::new(1, 5, 0, u32::MAX);
        assert_eq!((h.flags(), h.pid()), (0, 0));
    }

    #[test]
    fn every_sample_has_its_own_cache_lines_and_its_payload_starts_one() {
        let prefix = format!("mca-ut-align-{}", std::process::id());
        let t = Transport::new(&prefix).expect("transport");
        let node = t.node("align-test").expect("node");
        for w in [1usize, 3, 8, 9, 512] {
            let name = format!("align{w}");
            let mut p = node.publisher(&name, w).expect("publisher");
            let mut sub = node.subscriber(&name).expect("subscriber");
            let _ = p.publisher.update_connections();
            let mut keep = vec![0.0; w];
            let mut loan = p.loan(&keep.clone());
            // Chunks in use at once, as in a ping-pong: the one sent, the subscriber's and the
            // next loan. Lines [first, last] of each.
            let mut lines = Vec::new();
            for _ in 0..6 {
                let l = loan.take().expect("a loan");
                let head = std::ptr::from_ref(l.sample.header()) as usize;
                let user = std::ptr::from_ref(l.sample.user_header()) as usize;
                let payload = l.sample.payload().as_ptr() as usize;
                assert_eq!(
                    payload % PAYLOAD_ALIGN,
                    0,
                    "width {w}: payload starts a line"
                );
                let line = |a: usize| a / PAYLOAD_ALIGN;
                let user_end = user + std::mem::size_of::<EdgeHeader>() - 1;
                assert_eq!(
                    (line(head), line(user_end)),
                    (line(payload) - 1, line(payload) - 1),
                    "width {w}: both headers in the line before the payload"
                );
                let end = payload + std::mem::size_of::<f64>() * w - 1;
                lines.push((line(head), line(end)));
                loan = p.send_loan(l, 1, 0, &mut keep).expect("send");
                assert!(
                    !received(&mut sub).is_empty(),
                    "width {w}: a sample arrives"
                );
            }
            lines.sort_unstable();
            lines.dedup();
            assert!(lines.len() >= 2, "width {w}: more than one chunk in use");
            for pair in lines.windows(2) {
                assert!(
                    pair[0].1 < pair[1].0,
                    "width {w}: chunks {pair:?} share a cache line"
                );
            }
            drop((loan, sub, p));
        }
        drop(node);
        t.remove_idle_leftovers();
    }

    #[test]
    fn a_loan_after_a_send_stands_for_the_values_sent_until_it_is_filled() {
        let prefix = format!("mca-ut-lazy-{}", std::process::id());
        let t = Transport::new(&prefix).expect("transport");
        let node = t.node("lazy-test").expect("node");
        // Wider than EAGER_FILL_MAX: filled lazily.
        let w = EAGER_FILL_MAX + 36;
        let mut p = node.publisher("lazy", w).expect("publisher");
        let mut sub = node.subscriber("lazy").expect("subscriber");
        let _ = p.publisher.update_connections();
        let mut keep = vec![0.0; w];
        let start: Vec<f64> = (0..w).map(|i| i as f64).collect();
        let first = p.loan(&start).expect("a loan");
        let mut l = p
            .send_loan(first, 1, 0, &mut keep)
            .expect("sent")
            .expect("next");
        assert_eq!(received(&mut sub), start);
        assert_eq!(l.values(), start, "the next loan reads as the values sent");

        // One element written: the others are found in place, on the wire too.
        let (dst, previous) = l.out_parts();
        assert!(previous.is_some(), "a wide edge is not filled at the send");
        let mut e = EdgeOut::with_previous(dst, previous);
        e.set(1, 0.5);
        assert!(e.is_filled());
        l.mark_filled();
        let mut l = p
            .send_loan(l, 2, 0, &mut keep)
            .expect("sent")
            .expect("next");
        let mut want = start.clone();
        want[1] = 0.5;
        assert_eq!(received(&mut sub), want);

        // While that loan is not filled, the publisher loans nothing else.
        assert!(p.send(&start, 3).is_err());
        assert!(p.loan(&start).is_none());

        // Written whole: nothing to fill.
        let whole: Vec<f64> = (0..w).map(|i| -(i as f64)).collect();
        let (dst, previous) = l.out_parts();
        let mut e = EdgeOut::with_previous(dst, previous);
        e.copy_from(&whole);
        assert!(e.is_filled());
        l.mark_filled();
        let l = p
            .send_loan(l, 3, 0, &mut keep)
            .expect("sent")
            .expect("next");
        assert_eq!(received(&mut sub), whole);

        // Not written at all (a heartbeat): sent as the values it stands for.
        let l = p
            .send_loan(l, 4, 0, &mut keep)
            .expect("sent")
            .expect("next");
        assert_eq!(received(&mut sub), whole);
        assert_eq!(l.values(), whole);
        drop(l);
        // Filled or dropped, the publisher loans again.
        assert!(p.send(&start, 5).is_ok());
        assert_eq!(received(&mut sub), start);

        // A small edge is filled at the send already.
        let mut q = node.publisher("small", 3).expect("publisher");
        let first = q.loan(&[1.0, 2.0, 3.0]).expect("a loan");
        let mut l = q
            .send_loan(first, 1, 0, &mut keep)
            .expect("sent")
            .expect("next");
        assert!(l.out_parts().1.is_none());
        assert_eq!(l.values(), [1.0, 2.0, 3.0]);
        drop((l, q, sub, p, node));
        t.remove_idle_leftovers();
    }

    #[test]
    fn reclaim_with_the_loan_held_allocates_nothing_and_loses_no_chunk() {
        let prefix = format!("mca-ut-reclaim-{}", std::process::id());
        let t = Transport::new(&prefix).expect("transport");
        let node = t.node("reclaim-test").expect("node");
        for w in [1, EAGER_FILL_MAX + 36] {
            let name = format!("reclaim{w}");
            let mut p = node.publisher(&name, w).expect("publisher");
            let mut sub = node.subscriber(&name).expect("subscriber");
            let _ = p.publisher.update_connections();
            let mut keep = vec![0.0; w];
            let mut l = p.loan(&vec![0.0; w]).expect("a loan");
            // Far more rounds than the publisher has chunks: a reclaim that kept or leaked a
            // chunk would run the loans dry.
            for round in 1..=2000u64 {
                p.reclaim();
                p.reclaim();
                // The one loan is still the only one: a second cannot be had.
                assert!(
                    matches!(
                        p.publisher.loan_slice_uninit(1),
                        Err(iceoryx2::port::LoanError::ExceedsMaxLoans)
                    ),
                    "round {round}"
                );
                let (dst, previous) = l.out_parts();
                let mut e = EdgeOut::with_previous(dst, previous);
                e.set(0, round as f64);
                l.mark_filled();
                l = p
                    .send_loan(l, round, 0, &mut keep)
                    .expect("sent")
                    .unwrap_or_else(|| panic!("no next loan in round {round}, width {w}"));
                let got = received(&mut sub);
                assert_eq!(got.first().copied(), Some(round as f64), "width {w}");
                assert_eq!(got.len(), w);
            }
            drop((l, sub, p));
        }
        drop(node);
        t.remove_idle_leftovers();
    }
}
