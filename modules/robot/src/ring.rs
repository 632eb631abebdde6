//! Event rings: lossless streams of events over latest-value edges.
//!
//! An edge only ever shows its producer's latest values, and a consumer at a lower rate (or in
//! another part) may see several producer cycles at once. Events (a skill signal, a supervisor
//! report, a task request) therefore go into a ring of `slots` slots on the edge: event number
//! `n` (from 1) is written to slot `(n - 1) % slots` as `[n, field0, field1, ...]`. A reader
//! remembers the last number it consumed and takes every slot with a higher number, in order.
//! Nothing is lost while fewer than `slots` events arrive between two reads; a gap is counted.
//! A producer that restarted (every number below the last one read) is followed from 1 again.

use mca_core::EdgeSpec;

/// Element names of a ring: `{prefix}{k}_seq`, then `{prefix}{k}_{field}` for every field.
pub fn ring_spec(prefix: &str, slots: usize, fields: &[&str]) -> EdgeSpec {
    let mut names = Vec::with_capacity(slots * (fields.len() + 1));
    for k in 0..slots {
        names.push(format!("{prefix}{k}_seq"));
        names.extend(fields.iter().map(|f| format!("{prefix}{k}_{f}")));
    }
    EdgeSpec::new(names)
}

/// Writes events into a ring region of an output edge.
#[derive(Debug, Clone)]
pub struct RingWriter {
    slots: usize,
    fields: usize,
    seq: u64,
}

impl RingWriter {
    pub fn new(slots: usize, fields: usize) -> RingWriter {
        RingWriter {
            slots: slots.max(1),
            fields,
            seq: 0,
        }
    }

    /// Number of edge elements the ring takes.
    pub fn width(&self) -> usize {
        self.slots * (self.fields + 1)
    }

    /// Number of the last event written (0 before the first).
    pub fn seq(&self) -> u64 {
        self.seq
    }

    /// The slot the next event goes to, for data sent beside the edge (a blackboard).
    pub fn next_slot(&self) -> usize {
        (self.seq % self.slots as u64) as usize
    }

    /// Writes one event into `region` (the ring's elements); fields past `fields` are dropped,
    /// missing ones written as 0. Returns the event's number.
    pub fn push(&mut self, region: &mut [f64], event: &[f64]) -> u64 {
        let slot = self.next_slot();
        self.seq += 1;
        let base = slot * (self.fields + 1);
        if let Some(s) = region.get_mut(base..base + self.fields + 1) {
            s[0] = self.seq as f64;
            for (i, v) in s[1..].iter_mut().enumerate() {
                *v = event.get(i).copied().unwrap_or(0.0);
            }
        }
        self.seq
    }
}

/// Reads the events of a ring region of an input edge.
#[derive(Debug, Clone)]
pub struct RingReader {
    slots: usize,
    fields: usize,
    last: u64,
    /// Events overwritten before they were read.
    pub lost: u64,
}

impl RingReader {
    pub fn new(slots: usize, fields: usize) -> RingReader {
        RingReader {
            slots: slots.max(1),
            fields,
            last: 0,
            lost: 0,
        }
    }

    pub fn width(&self) -> usize {
        self.slots * (self.fields + 1)
    }

    /// Number of the last event consumed.
    pub fn last(&self) -> u64 {
        self.last
    }

    fn seq_at(&self, region: &[f64], slot: usize) -> u64 {
        let v = region.get(slot * (self.fields + 1)).copied().unwrap_or(0.0);
        if v.is_finite() && v >= 1.0 {
            v as u64
        } else {
            0
        }
    }

    /// Calls `f` with the fields of every event newer than the last one read, oldest first.
    pub fn read(&mut self, region: &[f64], mut f: impl FnMut(&[f64])) {
        let newest = (0..self.slots)
            .map(|k| self.seq_at(region, k))
            .max()
            .unwrap_or(0);
        if newest < self.last {
            // The producer started again from 1.
            self.last = 0;
        }
        let Some(oldest_new) = (0..self.slots)
            .map(|k| self.seq_at(region, k))
            .filter(|s| *s > self.last)
            .min()
        else {
            return;
        };
        if oldest_new > self.last + 1 {
            self.lost += oldest_new - self.last - 1;
        }
        let mut n = oldest_new;
        loop {
            let slot = ((n - 1) % self.slots as u64) as usize;
            if self.seq_at(region, slot) != n {
                break;
            }
            let base = slot * (self.fields + 1) + 1;
            match region.get(base..base + self.fields) {
                Some(fields) => f(fields),
                None => break,
            }
            self.last = n;
            n += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn names_follow_the_layout() {
        let s = ring_spec("s", 2, &["a", "b"]);
        let names: Vec<&str> = s.names().collect();
        assert_eq!(names, ["s0_seq", "s0_a", "s0_b", "s1_seq", "s1_a", "s1_b"]);
    }

    #[test]
    fn overwritten_events_are_counted_and_a_restart_is_followed() {
        let mut w = RingWriter::new(2, 1);
        let mut r = RingReader::new(2, 1);
        let mut region = vec![0.0; w.width()];
        for v in 1..=5 {
            w.push(&mut region, &[f64::from(v)]);
        }
        let mut got = Vec::new();
        r.read(&region, |e| got.push(e[0]));
        assert_eq!(got, [4.0, 5.0]);
        assert_eq!(r.lost, 3);
        let mut w2 = RingWriter::new(2, 1);
        let mut fresh = vec![0.0; w2.width()];
        w2.push(&mut fresh, &[9.0]);
        got.clear();
        r.read(&fresh, |e| got.push(e[0]));
        assert_eq!(got, [9.0]);
    }

    proptest! {
        /// Whatever the batching, a reader that reads often enough sees every event once, in order.
        #[test]
        fn no_event_is_lost_or_repeated(batches in proptest::collection::vec(0usize..=4, 1..40)) {
            let mut w = RingWriter::new(4, 2);
            let mut r = RingReader::new(4, 2);
            let mut region = vec![0.0; w.width()];
            let mut sent = Vec::new();
            let mut got = Vec::new();
            let mut v = 0.0;
            for n in batches {
                for _ in 0..n {
                    v += 1.0;
                    w.push(&mut region, &[v, -v]);
                    sent.push(v);
                }
                r.read(&region, |e| { assert_eq!(e[1], -e[0]); got.push(e[0]); });
            }
            prop_assert_eq!(got, sent);
            prop_assert_eq!(r.lost, 0);
        }
    }
}
