//! The sensor interface: one trait for arbitrary tactile sensors, whether they deliver raw frames
//! (DSAMOD-6 style) or contact lists segmented by their firmware (iGesture pad style).

use std::path::PathBuf;

use crate::frame::{Frame, Geometry};
use crate::image::Contact;
use crate::record::Recording;

/// What a sensor delivered at one instant.
#[derive(Debug, Clone, Copy)]
pub enum Sample<'a> {
    /// A raw tactile image; contacts are found by [`crate::ContactExtractor`].
    Frame(&'a Frame),
    /// Contacts already segmented by the sensor, in cell units of [`TactileSource::geometry`].
    Contacts(&'a [Contact]),
}

/// A sample with its time stamp (seconds on the caller's clock).
#[derive(Debug, Clone, Copy)]
pub struct Reading<'a> {
    pub t: f64,
    pub sample: Sample<'a>,
}

/// Reading a tactile sensor failed.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    /// A file could not be opened or read.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A recording is malformed; `at` is "line N" or "byte N".
    #[error("{path}: {at}: {message}")]
    Format {
        path: PathBuf,
        at: String,
        message: String,
    },
    /// The device stopped answering or reported a fault.
    #[error("sensor lost: {0}")]
    Lost(String),
}

/// A tactile sensor. The simulated DSAMOD-6, file replay and contact lists implement it, and a
/// real driver implements it the same way without touching anything else in the crate.
pub trait TactileSource: Send {
    /// The cell grid the sensor's coordinates refer to (for contact lists: the position grid).
    fn geometry(&self) -> Geometry;

    /// The newest sample that arrived since the last call, or `None` when nothing new came.
    /// `t` is the caller's current time in seconds; a driver reading hardware may ignore it and
    /// stamp samples with its own clock on the same time base.
    fn poll(&mut self, t: f64) -> Result<Option<Reading<'_>>, SourceError>;

    /// True when the source will deliver nothing more (a replay at its end).
    fn finished(&self) -> bool {
        false
    }
}

/// Replays a [`Recording`] on the caller's clock, starting at the first `poll`.
pub struct ReplaySource {
    recording: Recording,
    next: usize,
    start: Option<f64>,
}

impl ReplaySource {
    pub fn new(recording: Recording) -> ReplaySource {
        ReplaySource {
            recording,
            next: 0,
            start: None,
        }
    }
}

impl TactileSource for ReplaySource {
    fn geometry(&self) -> Geometry {
        self.recording.geometry
    }

    fn poll(&mut self, t: f64) -> Result<Option<Reading<'_>>, SourceError> {
        let first = self.recording.frames.first().map_or(0.0, |f| f.0);
        let origin = *self.start.get_or_insert(t - first);
        let mut newest = None;
        // Frames due since the last call are skipped to the newest one, as a real sensor
        // polled too slowly would only show its latest image.
        while let Some((ft, _)) = self.recording.frames.get(self.next) {
            if ft + origin > t {
                break;
            }
            newest = Some(self.next);
            self.next += 1;
        }
        Ok(newest.map(|i| {
            let (ft, frame) = &self.recording.frames[i];
            Reading {
                t: ft + origin,
                sample: Sample::Frame(frame),
            }
        }))
    }

    fn finished(&self) -> bool {
        self.next >= self.recording.frames.len()
    }
}

/// A pad-style sensor whose firmware reports contacts: replays timed contact lists.
pub struct ContactListSource {
    geometry: Geometry,
    lists: Vec<(f64, Vec<Contact>)>,
    next: usize,
    start: Option<f64>,
}

impl ContactListSource {
    /// `lists` are (time stamp, contacts) in ascending time.
    pub fn new(geometry: Geometry, lists: Vec<(f64, Vec<Contact>)>) -> ContactListSource {
        ContactListSource {
            geometry,
            lists,
            next: 0,
            start: None,
        }
    }
}

impl TactileSource for ContactListSource {
    fn geometry(&self) -> Geometry {
        self.geometry
    }

    fn poll(&mut self, t: f64) -> Result<Option<Reading<'_>>, SourceError> {
        let first = self.lists.first().map_or(0.0, |f| f.0);
        let origin = *self.start.get_or_insert(t - first);
        let mut newest = None;
        while let Some((lt, _)) = self.lists.get(self.next) {
            if lt + origin > t {
                break;
            }
            newest = Some(self.next);
            self.next += 1;
        }
        Ok(newest.map(|i| {
            let (lt, contacts) = &self.lists[i];
            Reading {
                t: lt + origin,
                sample: Sample::Contacts(contacts),
            }
        }))
    }

    fn finished(&self) -> bool {
        self.next >= self.lists.len()
    }
}
