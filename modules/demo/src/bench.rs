//! The two ends of `mca bench edge`: `bench.ping` sends a sequence number down its control
//! output and times the round trip until `bench.echo` returns it on its sensor output.

use std::sync::Mutex;
use std::time::{Duration, Instant};

use mca_core::*;

/// Round trips measured by every ping module of this process.
#[derive(Debug, Default, Clone)]
pub struct PingStats {
    /// Round-trip times in nanoseconds, in order.
    pub rtt_ns: Vec<u64>,
    /// When each round trip ended (its answer was seen), beside `rtt_ns`: `mca bench edge`
    /// keeps only the round trips that lay wholly inside a window its side ran in.
    pub end: Vec<Instant>,
}

static STATS: Mutex<PingStats> = Mutex::new(PingStats {
    rtt_ns: Vec::new(),
    end: Vec::new(),
});

/// Takes the round trips measured so far.
pub fn ping_stats() -> PingStats {
    match STATS.lock() {
        Ok(mut s) => std::mem::take(&mut *s),
        Err(p) => std::mem::take(&mut *p.into_inner()),
    }
}

/// Makes room for `n` more round trips in what [`ping_stats`] returns, memory touched now: a
/// run that keeps all its round trips until it ends then neither moves them nor faults pages
/// in on the way (the raw ping of `mca bench edge` makes the same room).
pub fn reserve_ping_stats(n: usize) {
    if let Ok(mut s) = STATS.lock() {
        let (len, now) = (s.rtt_ns.len(), Instant::now());
        s.rtt_ns.resize(len + n, 0);
        s.rtt_ns.truncate(len);
        s.end.resize(len + n, now);
        s.end.truncate(len);
    }
}

fn width_spec() -> ParamSpec {
    ParamSpec::i64("width", 1, "elements per sample (8 bytes each)")
        .range(1.0, 1_048_576.0)
        .startup_only()
}

fn width(p: &ParamSet) -> Result<usize, BuildError> {
    Ok(p.i64("width")? as usize)
}

/// Returns its control input on its sensor output, unchanged.
pub struct Echo {
    width: usize,
}

pub fn echo_descriptor() -> ModuleDescriptor {
    ModuleDescriptor {
        type_name: "bench.echo",
        doc: "copies control input to sensor output (benchmark peer)",
        params: vec![width_spec()],
        build: |p| Ok(Box::new(Echo { width: width(p)? })),
    }
}

impl Module for Echo {
    fn interface(&self) -> Interface {
        Interface::new()
            .control_in(EdgeSpec::indexed("d", self.width))
            .sensor_out(EdgeSpec::indexed("d", self.width))
    }

    fn passes(&self) -> Passes {
        Passes::Sense
    }

    fn sense(&mut self, _c: &Cycle, io: &mut SenseIo<'_>) -> Result<(), ModuleError> {
        io.sensor_out.copy_from(io.control_in.values());
        Ok(())
    }
}

/// Sends sequence numbers and records the round trip of each.
pub struct Ping {
    width: usize,
    rounds: u64,
    seq: u64,
    sent: Option<Instant>,
    /// Round trips not yet handed to [`STATS`]: times and ends.
    pending: Vec<u64>,
    pending_end: Vec<Instant>,
    /// When round trips were last handed over.
    handed: Instant,
}

/// Round trips are handed to [`STATS`] this many at a time, or when this long has passed since
/// the last handover, or once the last round is answered. A lock per round trip put two atomic
/// read-modify-writes between the answer and the next ping, where the raw baseline only
/// pushes onto a vector of its own; the collector polls every 20 ms anyway.
const HANDOVER_BATCH: usize = 256;
const HANDOVER_EVERY: Duration = Duration::from_millis(5);

/// A round trip still pending when the part stops is not lost: this may wait, nothing is timed.
impl Drop for Ping {
    fn drop(&mut self) {
        if let Ok(mut s) = STATS.lock() {
            s.rtt_ns.append(&mut self.pending);
            s.end.append(&mut self.pending_end);
        }
    }
}

pub fn ping_descriptor() -> ModuleDescriptor {
    ModuleDescriptor {
        type_name: "bench.ping",
        doc: "sends a sequence number, times its return (benchmark driver)",
        params: vec![
            width_spec(),
            ParamSpec::i64(
                "rounds",
                0,
                "round trips to measure, then stop sending (0: no limit)",
            )
            .range(0.0, 1e12),
        ],
        build: |p| {
            Ok(Box::new(Ping {
                width: width(p)?,
                rounds: p.i64("rounds")? as u64,
                seq: 0,
                sent: None,
                pending: Vec::with_capacity(HANDOVER_BATCH),
                pending_end: Vec::with_capacity(HANDOVER_BATCH),
                handed: Instant::now(),
            }))
        },
    }
}

impl Module for Ping {
    fn interface(&self) -> Interface {
        Interface::new()
            .sensor_in(EdgeSpec::indexed("d", self.width))
            .control_out(EdgeSpec::indexed("d", self.width))
    }

    fn passes(&self) -> Passes {
        Passes::Control
    }

    fn control(&mut self, _c: &Cycle, io: &mut ControlIo<'_>) -> Result<(), ModuleError> {
        let back = io.sensor_in.get(0) as u64;
        let answered = self.sent.is_some() && back == self.seq && !io.sensor_in.is_stale(0);
        let mut now = None;
        if answered && let Some(t) = self.sent.take() {
            let n = Instant::now();
            self.pending.push(n.duration_since(t).as_nanos() as u64);
            self.pending_end.push(n);
            now = Some(n);
        }
        let last_answered = self.rounds != 0 && self.seq >= self.rounds && self.sent.is_none();
        let due = self.pending.len() >= HANDOVER_BATCH
            || last_answered
            || now.is_some_and(|n| n.duration_since(self.handed) >= HANDOVER_EVERY);
        // Never wait for the thread that collects them: it may be off its core.
        if due
            && !self.pending.is_empty()
            && let Ok(mut s) = STATS.try_lock()
        {
            s.rtt_ns.append(&mut self.pending);
            s.end.append(&mut self.pending_end);
            if let Some(n) = now {
                self.handed = n;
            }
        }
        // No answer for a long time: the peer was not connected yet; send the next number.
        if self.sent.is_some_and(|t| t.elapsed().as_millis() > 50) {
            self.sent = None;
        }
        if self.sent.is_none() && (self.rounds == 0 || self.seq < self.rounds) {
            self.seq += 1;
            let seq = self.seq as f64;
            // Touch the whole payload so a wide sample costs what it would in real use.
            io.control_out
                .write_all(|i| if i == 0 { seq } else { i as f64 });
            self.sent = Some(Instant::now());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs one control pass of `m` with `back` on its sensor input; returns its control output.
    fn step(m: &mut dyn Module, i: u64, back: f64) -> f64 {
        let c = Cycle {
            count: i,
            now: Duration::from_millis(i),
            period: Duration::ZERO,
        };
        let (sin, stale) = ([back], [false]);
        let mut out = [0.0];
        let mut io = ControlIo {
            control_in: EdgeIn::new(&[], &[]),
            sensor_in: EdgeIn::new(&sin, &stale),
            sensor_out: &[],
            control_out: EdgeOut::new(&mut out),
        };
        m.control(&c, &mut io).expect("control");
        out[0]
    }

    #[test]
    fn every_round_trip_is_handed_over_once_the_last_round_is_answered() {
        let mut p = ParamSet::defaults(&ping_descriptor().params);
        p.set("rounds", ParamValue::I64(5)).expect("rounds");
        let mut m = (ping_descriptor().build)(&p).expect("ping");
        let _ = ping_stats();
        let mut back = 0.0;
        for i in 0..5 {
            // The echo's answer: the number just sent.
            back = step(m.as_mut(), i, back);
            assert_eq!(back, (i + 1) as f64, "ping {i}");
        }
        // Fewer than a batch, yet the fifth answer ends the run: all five are handed over
        // while the module still lives (not only when it is dropped).
        step(m.as_mut(), 5, back);
        let got = ping_stats();
        assert_eq!(got.rtt_ns.len(), 5, "{got:?}");
        assert_eq!(got.end.len(), 5, "an end beside every round trip: {got:?}");
        assert!(got.end.is_sorted(), "{got:?}");
        // A stray answer after the last round adds nothing.
        step(m.as_mut(), 6, back);
        drop(m);
        assert!(ping_stats().rtt_ns.is_empty());
    }
}
