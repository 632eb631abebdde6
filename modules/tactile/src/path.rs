//! Contact paths and symbols: tracked contacts collected until the hand leaves the sensor.

use crate::frame::Geometry;
use crate::track::TrackedContact;

/// One sample of a finger path. Positions are in millimetres on the sensor surface (cell
/// coordinates times the pitch), so thresholds carry over between sensors of other pitch.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PathPoint {
    /// Seconds.
    pub t: f64,
    /// Millimetres; x along the columns, y along the rows (downwards), origin at cell (0, 0).
    pub x: f64,
    pub y: f64,
    /// Peak value over the sensor's full scale, 0 to 1.
    pub pressure: f64,
    /// Principal axis length a of the contact, mm (eq. 4.13).
    pub size: f64,
}

/// The points of one finger track, in time order.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Path {
    /// The track id (unique per tracker lifetime).
    pub id: u32,
    pub points: Vec<PathPoint>,
}

impl Path {
    pub fn first(&self) -> Option<&PathPoint> {
        self.points.first()
    }
    pub fn last(&self) -> Option<&PathPoint> {
        self.points.last()
    }
    /// Time of the first point.
    pub fn start_t(&self) -> f64 {
        self.first().map_or(0.0, |p| p.t)
    }
    /// Time of the last point.
    pub fn end_t(&self) -> f64 {
        self.last().map_or(0.0, |p| p.t)
    }
}

/// A finished input: every path entered between the first touch and the moment no contact had
/// been seen for [`AssemblerParams::symbol_gap`].
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Symbol {
    pub paths: Vec<Path>,
}

/// Parameters of symbol assembly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AssemblerParams {
    /// Seconds without any contact that end a symbol. Default 0.25 s.
    pub symbol_gap: f64,
    /// Paths with fewer points are dropped as noise. Default 3.
    pub min_points: usize,
}

impl Default for AssemblerParams {
    fn default() -> AssemblerParams {
        AssemblerParams {
            symbol_gap: 0.25,
            min_points: 3,
        }
    }
}

/// Collects tracked contacts into paths and hands out a [`Symbol`] when the input ends.
#[derive(Default)]
pub struct SymbolAssembler {
    params: AssemblerParams,
    paths: Vec<Path>,
    last_contact: Option<f64>,
}

impl SymbolAssembler {
    pub fn new(params: AssemblerParams) -> SymbolAssembler {
        SymbolAssembler {
            params,
            ..SymbolAssembler::default()
        }
    }

    pub fn set_params(&mut self, params: AssemblerParams) {
        self.params = params;
    }

    /// The paths of the symbol being entered (for the direct control mode).
    pub fn current(&self) -> &[Path] {
        &self.paths
    }

    /// Adds the contacts of one frame at time `t`; returns the symbol when it just ended.
    pub fn push(
        &mut self,
        t: f64,
        contacts: &[TrackedContact],
        geometry: &Geometry,
    ) -> Option<Symbol> {
        if contacts.is_empty() {
            return self.idle(t);
        }
        self.last_contact = Some(t);
        let scale = geometry.pitch_mm;
        for tc in contacts {
            let c = &tc.contact;
            let point = PathPoint {
                t,
                x: c.x * scale,
                y: c.y * scale,
                pressure: c.peak / geometry.max_value.max(f64::MIN_POSITIVE),
                size: c.axis_a * scale,
            };
            match self.paths.iter_mut().rev().find(|p| p.id == tc.id) {
                Some(p) => p.points.push(point),
                None => self.paths.push(Path {
                    id: tc.id,
                    points: vec![point],
                }),
            }
        }
        None
    }

    /// Time passes without a frame or with an empty one; returns the symbol when it ended.
    pub fn idle(&mut self, t: f64) -> Option<Symbol> {
        let last = self.last_contact?;
        if t - last < self.params.symbol_gap {
            return None;
        }
        self.last_contact = None;
        let min = self.params.min_points;
        let paths: Vec<Path> = self
            .paths
            .drain(..)
            .filter(|p| p.points.len() >= min)
            .collect();
        (!paths.is_empty()).then_some(Symbol { paths })
    }
}
