//! Tactile sensing for mca-rs (thesis chapter 4.2-4.3): sensors, tactile image processing,
//! contact tracking, stroke features and multi-finger symbols.
//!
//! The chain, each stage plain Rust without framework types:
//!
//! * a [`TactileSource`] delivers [`Sample`]s: raw [`Frame`]s (the [`SimulatedDsamod6`], a
//!   [`ReplaySource`] of a [`Recording`]) or contact lists ([`ContactListSource`], pad style);
//! * [`ContactExtractor`] turns a frame into [`Contact`]s (local maxima, modified watershed,
//!   moments, ellipse features);
//! * [`Tracker`] links contacts frame to frame ([`TrackedContact`] ids) and reports a contact
//!   only once its track is confirmed, so one-frame noise blips never reach a consumer
//!   ([`NoiseModel`] gives the false-alarm rate of threshold and confirmation);
//! * [`SymbolAssembler`] collects them into [`Path`]s and closes a [`Symbol`] when the hand has
//!   left the sensor for a while;
//! * [`classify`] computes [`PathFeatures`] and [`SymbolFeatures`] and names the
//!   [`SymbolKind`] (the functions of Table 4.1 are public in [`table41`]).
//!
//! [`Pipeline`] runs the whole chain; [`modules`] wraps the stages as `mca_core` modules.
//! [`Pad`] is the simulated sensor on demand: gestures, letters and finger paths queued by
//! text requests ([`PadCommand`]), which `tactile.sensor` answers.
//!
//! ```
//! use mca_tactile::*;
//!
//! let g = Geometry::DSAMOD6;
//! let script = synth::gesture(SymbolKind::Prismatic2, &synth::Variation::default(), &g);
//! let mut sensor = SimulatedDsamod6::new(SimConfig::default(), script, false);
//! let mut pipeline = Pipeline::new(g, PipelineParams::default());
//! let events = pipeline.run(&mut sensor, 0.001, 1.5).unwrap();
//! assert_eq!(events[0].recognition.kind, SymbolKind::Prismatic2);
//! ```

// Tests may unwrap: a panic there is a failed test, not a crash on bad input.
#![cfg_attr(test, allow(clippy::unwrap_used))]

mod classify;
mod frame;
mod image;
pub mod modules;
mod noise;
mod pad;
mod path;
mod pipeline;
mod record;
mod sim;
mod source;
mod stroke;
pub mod synth;
mod track;

pub use classify::{ClassifierParams, Recognition, SymbolFeatures, SymbolKind, classify};
pub use frame::{Frame, FrameParseError, Geometry};
pub use image::{Contact, ContactExtractor, DEFAULT_THRESHOLD, ImageParams, contacts};
pub use modules::register;
pub use noise::{NoiseModel, gate_cells, upper_tail};
pub use pad::{
    Item as PadItem, LIVE_FINGERS, PAD_HELP, Pad, PadCommand, PadStatus, letter, path_item,
};
pub use path::{AssemblerParams, Path, PathPoint, Symbol, SymbolAssembler};
pub use pipeline::{Event, Pipeline, PipelineParams};
pub use record::Recording;
pub use sim::{FingerKey, FingerScript, PressureCurve, Script, SimConfig, SimulatedDsamod6};
pub use source::{ContactListSource, Reading, ReplaySource, Sample, SourceError, TactileSource};
pub use stroke::{PathFeatures, StrokeParams, Turn, arc_angle, circle_through, polygon};
pub use track::{DEFAULT_CONFIRM_FRAMES, TrackedContact, Tracker, TrackerParams};

/// The symbol-classification functions of Table 4.1, by their thesis names in snake case.
pub mod table41 {
    pub use crate::classify::{
        RelativeDirection, all_at_same_time, get_number_of_one_direction, get_pattern,
        get_relative_direction, get_same_end_time_paths, get_same_start_time_paths,
        get_same_time_paths, is_bigger, is_curve, is_line_segment, is_on_line, is_smaller, spread,
    };
}
