//! The whole per-frame path in one value: image processing, tracking, symbol assembly and
//! classification, for the command line, tests and benchmarks. The modules split the same
//! stages over three module instances.

use crate::classify::{ClassifierParams, Recognition, classify};
use crate::frame::Geometry;
use crate::image::{ContactExtractor, ImageParams};
use crate::path::{AssemblerParams, Symbol, SymbolAssembler};
use crate::source::{Reading, Sample, SourceError, TactileSource};
use crate::track::{TrackedContact, Tracker, TrackerParams};

/// Every parameter of the chain.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PipelineParams {
    pub image: ImageParams,
    pub tracker: TrackerParams,
    pub assembler: AssemblerParams,
    pub classifier: ClassifierParams,
}

/// A recognised symbol with the raw paths it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// Time the symbol ended (the gap elapsed), s.
    pub t: f64,
    pub symbol: Symbol,
    pub recognition: Recognition,
}

pub struct Pipeline {
    pub params: PipelineParams,
    geometry: Geometry,
    extractor: ContactExtractor,
    tracker: Tracker,
    assembler: SymbolAssembler,
}

impl Pipeline {
    pub fn new(geometry: Geometry, params: PipelineParams) -> Pipeline {
        Pipeline {
            params,
            geometry,
            extractor: ContactExtractor::new(),
            tracker: Tracker::new(params.tracker),
            assembler: SymbolAssembler::new(params.assembler),
        }
    }

    /// Image processing and tracking of one reading: the per-frame path the 1 ms budget is
    /// about. Returns the tracked contacts of the frame.
    pub fn track(&mut self, reading: &Reading<'_>) -> &[TrackedContact] {
        let contacts = match reading.sample {
            Sample::Frame(f) => self.extractor.process(f, &self.params.image),
            Sample::Contacts(c) => c,
        };
        self.tracker.update(contacts)
    }

    /// One reading through the whole chain; returns an event when a symbol just ended.
    pub fn step(&mut self, reading: &Reading<'_>) -> Option<Event> {
        let t = reading.t;
        let contacts = match reading.sample {
            Sample::Frame(f) => self.extractor.process(f, &self.params.image),
            Sample::Contacts(c) => c,
        };
        let tracked = self.tracker.update(contacts);
        let symbol = self.assembler.push(t, tracked, &self.geometry)?;
        Some(self.finish(t, symbol))
    }

    /// Time passes without a reading.
    pub fn idle(&mut self, t: f64) -> Option<Event> {
        let symbol = self.assembler.idle(t)?;
        Some(self.finish(t, symbol))
    }

    fn finish(&mut self, t: f64, symbol: Symbol) -> Event {
        let recognition = classify(&symbol, &self.params.classifier);
        Event {
            t,
            symbol,
            recognition,
        }
    }

    /// Polls `source` every `dt` seconds from 0 to `until` and collects the events.
    pub fn run(
        &mut self,
        source: &mut dyn TactileSource,
        dt: f64,
        until: f64,
    ) -> Result<Vec<Event>, SourceError> {
        let mut events = Vec::new();
        let steps = (until / dt).ceil() as u64;
        for i in 0..=steps {
            let t = i as f64 * dt;
            let event = match source.poll(t)? {
                Some(reading) => self.step(&reading),
                None => self.idle(t),
            };
            events.extend(event);
        }
        Ok(events)
    }
}
