//! Edges: named lists of `f64` elements, the common currency of wiring, admin tool and bridge.

use std::fmt;

/// The four edges of a module.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum EdgeKind {
    /// Commands arriving from above.
    ControlIn,
    /// Commands sent down.
    ControlOut,
    /// Measurements arriving from below.
    SensorIn,
    /// Measurements sent up.
    SensorOut,
}

impl EdgeKind {
    /// All four kinds, in a fixed order.
    pub const ALL: [EdgeKind; 4] = [
        EdgeKind::ControlIn,
        EdgeKind::ControlOut,
        EdgeKind::SensorIn,
        EdgeKind::SensorOut,
    ];

    /// The name used in config files and paths: `control_in`, `control_out`, ...
    pub fn as_str(self) -> &'static str {
        match self {
            EdgeKind::ControlIn => "control_in",
            EdgeKind::ControlOut => "control_out",
            EdgeKind::SensorIn => "sensor_in",
            EdgeKind::SensorOut => "sensor_out",
        }
    }

    /// Parses the config name of an edge.
    pub fn parse(s: &str) -> Option<EdgeKind> {
        EdgeKind::ALL.into_iter().find(|k| k.as_str() == s)
    }

    /// True for the two output edges.
    pub fn is_output(self) -> bool {
        matches!(self, EdgeKind::ControlOut | EdgeKind::SensorOut)
    }

    /// The input kind an output of this kind may feed (control to control, sensor to sensor).
    pub fn matching_input(self) -> Option<EdgeKind> {
        match self {
            EdgeKind::ControlOut => Some(EdgeKind::ControlIn),
            EdgeKind::SensorOut => Some(EdgeKind::SensorIn),
            _ => None,
        }
    }

    /// Index into per-kind arrays, in the order of [`EdgeKind::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }
}

impl fmt::Display for EdgeKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One element of an edge.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct ElementSpec {
    /// Unique within its edge.
    pub name: String,
    /// Physical unit, for display only (`"m"`, `"rad/s"`).
    pub unit: Option<String>,
}

/// The element list of one edge.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct EdgeSpec {
    pub elements: Vec<ElementSpec>,
}

impl EdgeSpec {
    /// Elements without units.
    pub fn new<I, S>(names: I) -> EdgeSpec
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        EdgeSpec {
            elements: names
                .into_iter()
                .map(|n| ElementSpec {
                    name: n.into(),
                    unit: None,
                })
                .collect(),
        }
    }

    /// Elements named `prefix0`, `prefix1`, ... (for wide edges such as joint vectors).
    pub fn indexed(prefix: &str, count: usize) -> EdgeSpec {
        EdgeSpec::new((0..count).map(|i| format!("{prefix}{i}")))
    }

    /// Appends one element with a unit.
    pub fn with(mut self, name: &str, unit: &str) -> EdgeSpec {
        self.elements.push(ElementSpec {
            name: name.to_string(),
            unit: Some(unit.to_string()),
        });
        self
    }

    /// Number of elements.
    pub fn width(&self) -> usize {
        self.elements.len()
    }

    /// Index of a named element.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.elements.iter().position(|e| e.name == name)
    }

    /// The element names, in order.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.elements.iter().map(|e| e.name.as_str())
    }
}

/// The four edges a module instance exposes.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Interface {
    pub control_in: EdgeSpec,
    pub control_out: EdgeSpec,
    pub sensor_in: EdgeSpec,
    pub sensor_out: EdgeSpec,
    /// Blackboard ports this module writes.
    #[serde(default)]
    pub writes: Vec<crate::BlackboardPort>,
    /// Blackboard ports this module reads (the size is the writer's).
    #[serde(default)]
    pub reads: Vec<crate::BlackboardPort>,
}

impl Interface {
    /// A module with four empty edges.
    pub fn new() -> Interface {
        Interface::default()
    }
    pub fn control_in(mut self, e: EdgeSpec) -> Interface {
        self.control_in = e;
        self
    }
    pub fn control_out(mut self, e: EdgeSpec) -> Interface {
        self.control_out = e;
        self
    }
    pub fn sensor_in(mut self, e: EdgeSpec) -> Interface {
        self.sensor_in = e;
        self
    }
    pub fn sensor_out(mut self, e: EdgeSpec) -> Interface {
        self.sensor_out = e;
        self
    }

    /// Declares a blackboard the module writes, `size` bytes.
    pub fn writes(mut self, port: &str, size: usize) -> Interface {
        self.writes.push(crate::BlackboardPort {
            port: port.to_string(),
            size,
        });
        self
    }
    /// Declares a blackboard the module reads.
    pub fn reads(mut self, port: &str) -> Interface {
        self.reads.push(crate::BlackboardPort {
            port: port.to_string(),
            size: 0,
        });
        self
    }

    /// The edge of the given kind.
    pub fn edge(&self, kind: EdgeKind) -> &EdgeSpec {
        match kind {
            EdgeKind::ControlIn => &self.control_in,
            EdgeKind::ControlOut => &self.control_out,
            EdgeKind::SensorIn => &self.sensor_in,
            EdgeKind::SensorOut => &self.sensor_out,
        }
    }
}

/// Read access to an input edge for one cycle.
///
/// Values of elements that are not wired, or whose producer has gone quiet, keep their last
/// value; [`EdgeIn::is_stale`] tells which.
#[derive(Clone, Copy)]
pub struct EdgeIn<'a> {
    values: &'a [f64],
    stale: &'a [bool],
}

impl<'a> EdgeIn<'a> {
    /// Wraps value and staleness slices of equal length.
    pub fn new(values: &'a [f64], stale: &'a [bool]) -> EdgeIn<'a> {
        debug_assert_eq!(values.len(), stale.len());
        EdgeIn { values, stale }
    }

    /// Value of element `i`; 0.0 for an index past the edge (a module bug, not input).
    #[inline]
    pub fn get(&self, i: usize) -> f64 {
        self.values.get(i).copied().unwrap_or(0.0)
    }

    /// All values.
    #[inline]
    pub fn values(&self) -> &'a [f64] {
        self.values
    }

    /// True when element `i` has no fresh producer (never written, timed out, or producer gone).
    #[inline]
    pub fn is_stale(&self, i: usize) -> bool {
        self.stale.get(i).copied().unwrap_or(true)
    }

    /// True when any element is stale.
    pub fn any_stale(&self) -> bool {
        self.stale.iter().any(|s| *s)
    }

    /// Number of elements.
    pub fn width(&self) -> usize {
        self.values.len()
    }
}

/// Write access to an output edge for one cycle. The values written persist across cycles
/// until overwritten, so a module only writes what changed.
///
/// Like MCA2's changed flags, the edge remembers whether the module wrote it this cycle:
/// input-triggered threads send only written edges (plus a heartbeat), so two modules that
/// answer each other do not keep each other busy with unchanged values.
pub struct EdgeOut<'a> {
    values: &'a mut [f64],
    written: bool,
    /// The edge's values while `values` does not hold them yet (see [`EdgeOut::with_previous`]).
    previous: Option<&'a [f64]>,
    /// Runs once, at the first write (see [`EdgeOut::on_first_write`]).
    first_write: Option<&'a dyn Fn()>,
}

impl<'a> EdgeOut<'a> {
    pub fn new(values: &'a mut [f64]) -> EdgeOut<'a> {
        EdgeOut {
            values,
            written: false,
            previous: None,
            first_write: None,
        }
    }

    /// An edge whose current values are `previous` while `values` is memory still to be filled
    /// (a fresh zero-copy sample): `values` is filled from `previous` at the first write that
    /// does not cover the whole edge, and never when the module overwrites all of it. So a
    /// module that rewrites its whole output pays no copy of the old values, and one that
    /// writes one element finds the others in place. With `None`, as [`EdgeOut::new`].
    pub fn with_previous(values: &'a mut [f64], previous: Option<&'a [f64]>) -> EdgeOut<'a> {
        EdgeOut {
            values,
            written: false,
            previous,
            first_write: None,
        }
    }

    /// Runs `f` once, when the module first writes this edge (not if it never does). The
    /// runtime hands its publisher's upkeep over this way: work that a hand-written publisher
    /// does in its loan, between reading its input and writing its output, lands at the same
    /// place instead of in the send after the module.
    pub fn on_first_write<F: Fn()>(mut self, f: Option<&'a F>) -> EdgeOut<'a> {
        self.first_write = f.map(|f| f as &dyn Fn());
        self
    }

    #[inline]
    fn begin_write(&mut self) {
        if !self.written {
            self.written = true;
            if let Some(f) = self.first_write {
                f();
            }
        }
    }

    /// True when `values` holds the edge's values (always, unless made
    /// [`EdgeOut::with_previous`] and not written since).
    pub fn is_filled(&self) -> bool {
        self.previous.is_none()
    }

    /// Brings the previous values into `values` now, as the first partial write would; the
    /// runtime fills a loan nobody wrote this way before it sends it.
    #[inline]
    pub fn fill(&mut self) {
        // Checked on every write: a narrow edge (always filled) pays one test, no store.
        if self.previous.is_some() {
            self.fill_now();
        }
    }

    #[cold]
    #[inline(never)]
    fn fill_now(&mut self) {
        if let Some(p) = self.previous.take() {
            let n = p.len().min(self.values.len());
            self.values[..n].copy_from_slice(&p[..n]);
        }
    }

    /// True when anything was written through this handle.
    pub fn written(&self) -> bool {
        self.written
    }

    /// Sets element `i`; an index past the edge is ignored (a module bug, caught in debug builds).
    #[inline]
    pub fn set(&mut self, i: usize, v: f64) {
        debug_assert!(i < self.values.len(), "element {i} past edge width");
        self.begin_write();
        self.fill();
        if let Some(slot) = self.values.get_mut(i) {
            *slot = v;
        }
    }

    /// Current value of element `i` (what was last written).
    #[inline]
    pub fn get(&self, i: usize) -> f64 {
        self.previous
            .unwrap_or(&*self.values)
            .get(i)
            .copied()
            .unwrap_or(0.0)
    }

    /// All values, writable in place.
    #[inline]
    pub fn values_mut(&mut self) -> &mut [f64] {
        self.begin_write();
        self.fill();
        self.values
    }

    /// Sets every element to `f(index)`. The whole edge is overwritten, so a wide edge whose
    /// loan was not filled yet is never filled: `values_mut` must bring the previous values in
    /// first, since the module may write only some of them.
    pub fn write_all(&mut self, mut f: impl FnMut(usize) -> f64) {
        self.begin_write();
        self.previous = None;
        for (i, v) in self.values.iter_mut().enumerate() {
            *v = f(i);
        }
    }

    /// Copies `src` into the start of the edge (as many elements as fit).
    pub fn copy_from(&mut self, src: &[f64]) {
        self.begin_write();
        let n = src.len().min(self.values.len());
        if n < self.values.len() {
            self.fill();
        } else {
            // Every element is overwritten: the previous values are not needed.
            self.previous = None;
        }
        self.values[..n].copy_from_slice(&src[..n]);
    }

    pub fn width(&self) -> usize {
        self.values.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_edge_with_previous_values_fills_only_for_a_partial_write() {
        let previous = [1.0, 2.0, 3.0];
        // Memory not yet filled: what a fresh sample may hold.
        let mut fresh = [f64::NAN; 3];
        let mut e = EdgeOut::with_previous(&mut fresh, Some(&previous));
        assert!(!e.is_filled());
        assert_eq!(e.get(1), 2.0, "reads see the previous values");
        e.set(1, 9.0);
        assert!(e.is_filled() && e.written());
        assert_eq!(fresh, [1.0, 9.0, 3.0]);

        let mut fresh = [f64::NAN; 3];
        let mut e = EdgeOut::with_previous(&mut fresh, Some(&previous));
        e.copy_from(&[7.0, 8.0, 9.0]);
        assert!(e.is_filled());
        assert_eq!(fresh, [7.0, 8.0, 9.0], "a whole write needs no fill");

        let mut fresh = [f64::NAN; 3];
        let mut e = EdgeOut::with_previous(&mut fresh, Some(&previous));
        let mut order = Vec::new();
        e.write_all(|i| {
            order.push(i);
            10.0 + i as f64
        });
        assert!(e.is_filled() && e.written());
        assert_eq!(order, [0, 1, 2], "one call per element, in order");
        assert_eq!(fresh, [10.0, 11.0, 12.0], "a whole write needs no fill");

        let mut fresh = [f64::NAN; 3];
        let mut e = EdgeOut::with_previous(&mut fresh, Some(&previous));
        e.copy_from(&[5.0]);
        assert_eq!(fresh, [5.0, 2.0, 3.0], "a short copy keeps the rest");

        let mut fresh = [f64::NAN; 3];
        let mut e = EdgeOut::with_previous(&mut fresh, Some(&previous));
        e.values_mut()[2] = 4.0;
        assert_eq!(fresh, [1.0, 2.0, 4.0]);

        // Nothing written: still unfilled, the caller knows to fill before it sends.
        let mut fresh = [f64::NAN; 3];
        let e = EdgeOut::with_previous(&mut fresh, Some(&previous));
        assert!(!e.is_filled() && !e.written());
    }

    #[test]
    fn the_first_write_hook_runs_once_at_the_first_write_of_any_kind() {
        let calls = std::cell::Cell::new(0);
        let count = || calls.set(calls.get() + 1);
        let mut v = [0.0; 3];
        let mut e = EdgeOut::new(&mut v).on_first_write(Some(&count));
        assert_eq!(e.get(0), 0.0);
        assert_eq!(calls.get(), 0, "reading is not writing");
        e.set(0, 1.0);
        e.set(1, 2.0);
        e.values_mut()[2] = 3.0;
        e.copy_from(&[4.0]);
        assert_eq!(calls.get(), 1);
        assert_eq!(v, [4.0, 2.0, 3.0]);

        for write in [
            (|e: &mut EdgeOut| e.set(2, 1.0)) as fn(&mut EdgeOut),
            |e| e.values_mut()[0] = 1.0,
            |e| e.copy_from(&[1.0, 1.0, 1.0]),
            |e| e.write_all(|_| 1.0),
        ] {
            calls.set(0);
            let mut v = [0.0; 3];
            let mut e = EdgeOut::new(&mut v).on_first_write(Some(&count));
            write(&mut e);
            assert!(e.written());
            assert_eq!(calls.get(), 1);
        }

        calls.set(0);
        let mut v = [0.0; 3];
        {
            let e = EdgeOut::new(&mut v).on_first_write(Some(&count));
            assert!(!e.written());
            assert_eq!(e.get(1), 0.0);
        }
        assert_eq!(calls.get(), 0, "never written, never run");
    }
}
