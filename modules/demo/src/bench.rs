//! The two ends of `mca bench edge`: `bench.ping` sends a sequence number down its control
//! output and times the round trip until `bench.echo` returns it on its sensor output.

use std::sync::Mutex;
use std::time::Instant;

use mca_core::*;

/// Round trips measured by every ping module of this process.
#[derive(Debug, Default, Clone)]
pub struct PingStats {
    /// Round-trip times in nanoseconds, in order.
    pub rtt_ns: Vec<u64>,
}

static STATS: Mutex<PingStats> = Mutex::new(PingStats { rtt_ns: Vec::new() });

/// Takes the round trips measured so far.
pub fn ping_stats() -> PingStats {
    match STATS.lock() {
        Ok(mut s) => std::mem::take(&mut *s),
        Err(p) => std::mem::take(&mut *p.into_inner()),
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
    /// Round trips not yet handed to [`STATS`].
    pending: Vec<u64>,
}

/// A round trip still pending when the part stops is not lost: this may wait, nothing is timed.
impl Drop for Ping {
    fn drop(&mut self) {
        if let Ok(mut s) = STATS.lock() {
            s.rtt_ns.append(&mut self.pending);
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
                pending: Vec::new(),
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
        if answered && let Some(t) = self.sent.take() {
            self.pending.push(t.elapsed().as_nanos() as u64);
        }
        // Never wait for the thread that collects them: it may be off its core.
        if !self.pending.is_empty()
            && let Ok(mut s) = STATS.try_lock()
        {
            s.rtt_ns.append(&mut self.pending);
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
