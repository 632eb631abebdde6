//! From the tactile chain (`mca-tactile`) and the handwriting recogniser (`mca-symbols`) to the
//! language's inputs: symbol ids by name, a finished entry as an [`Input`] (symbol and stroke),
//! and live contacts as the per-finger [`ContactSample`]s of the direct mode.
//!
//! Coordinates. mca-tactile gives millimetres from the *centre* of cell (0, 0) with y along the
//! rows, downwards as the image is printed. The language works in millimetres on the sensor
//! surface with the origin at its lower-left corner and y up, the frame the DFA's FIELD squares
//! are written in (EXIT at (0, 0), DIRECT HAND at (78, 54) on the 96 x 72 mm DSAMOD-6). So
//! [`SensorFrame::to_language`] shifts by half a cell and flips y. Flipping y does not change
//! the sense of rotation *as seen*, so mca-tactile's counter-clockwise-as-seen arc angles keep
//! their sign; its directions (from +x, ccw as seen) become the language's (from +y towards +x)
//! by `pi/2 - angle`.
//!
//! Features. mca-tactile's speed is mm/s (length over duration), the language's is the inverse
//! of the entry's duration in 1/s (4.3.1), so the speed is recomputed from the duration.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use mca_tactile::{Geometry, Recognition, SymbolKind, TrackedContact};

use crate::direct::{ContactSample, Finger};
use crate::interpreter::Input;
use crate::stroke::{Stroke, StrokePoint};
use crate::symbol::{Symbol, SymbolId, SymbolKey, SymbolParams};

/// The language's symbol for a multi-finger symbol of mca-tactile, by name (the numeric ids of
/// the two crates differ). `Unknown` and `SingleStroke` have none: such an entry reaches the
/// language as a stroke only (indirect and button modes), or through the handwriting
/// recogniser ([`symbol_for_class`]).
pub fn symbol_for_kind(kind: SymbolKind) -> Option<SymbolId> {
    match kind {
        SymbolKind::Unknown | SymbolKind::SingleStroke => None,
        k => SymbolId::from_name(k.name()),
    }
}

/// Class names of mca-symbols' built-in set that stand for a character of JMerlin's alphabet
/// (Fig. 4.8) under another name.
const CLASS_CHARS: &[(&str, char)] = &[
    ("at", '@'),
    ("ampersand", '&'),
    ("slash", '/'),
    ("question_mark", '?'),
];

/// The language's symbol for a handwriting class of mca-symbols: single-character classes are
/// that letter, `at`, `ampersand`, `slash`, `question_mark` their character; a class that names
/// a custom symbol (`stop`, `home` in a user's own template set) maps to it; the other shapes
/// (`circle`, `star`, ...) have no meaning in the tactile language and give `None`.
pub fn symbol_for_class(class: &str) -> Option<SymbolId> {
    if let Some((_, c)) = CLASS_CHARS.iter().find(|(n, _)| *n == class) {
        return SymbolId::from_name(&c.to_string());
    }
    let single = class.chars().count() == 1;
    let id = SymbolId::from_name(class)?;
    // `from_name` also reads the file spellings `COMMA`, `SPACE`, ...; a class must be the
    // character itself or a custom symbol, not a DFA-file escape.
    (single || id.is_custom()).then_some(id)
}

/// The sensor surface, to convert mca-tactile's coordinates (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorFrame {
    pub pitch_mm: f64,
    pub height_mm: f64,
}

impl SensorFrame {
    pub fn new(g: &Geometry) -> SensorFrame {
        SensorFrame {
            pitch_mm: g.pitch_mm,
            height_mm: g.rows as f64 * g.pitch_mm,
        }
    }

    /// mca-tactile millimetres (cell centres, y down) to the language's (corner, y up).
    pub fn to_language(&self, x_mm: f64, y_mm: f64) -> (f64, f64) {
        let half = self.pitch_mm / 2.0;
        (x_mm + half, self.height_mm - (y_mm + half))
    }

    /// Cell coordinates (a [`mca_tactile::Contact`]'s x, y) to the language's millimetres.
    pub fn cell_to_language(&self, x: f64, y: f64) -> (f64, f64) {
        self.to_language(x * self.pitch_mm, y * self.pitch_mm)
    }
}

/// A direction of mca-tactile (from +x, ccw as seen) as the language's (from +y towards +x),
/// in (-pi, pi].
pub fn direction_to_language(angle: f64) -> f64 {
    let d = (FRAC_PI_2 - angle).rem_euclid(TAU);
    if d > PI { d - TAU } else { d }
}

/// The language's features of a recognised symbol.
pub fn params(r: &Recognition) -> SymbolParams {
    let f = &r.features;
    SymbolParams {
        pressure: f.pressure,
        speed: if f.duration > 0.0 {
            1.0 / f.duration
        } else {
            0.0
        },
        length: f.length,
        direction: direction_to_language(f.direction),
        angle: f.arc_angle,
    }
}

/// The entry as a stroke: the path of the first finger down (the primary contact, as the
/// `language.dfa` module sees it), and the largest number of paths on the sensor at one time.
pub fn stroke(symbol: &mca_tactile::Symbol, frame: &SensorFrame) -> Stroke {
    let paths = &symbol.paths;
    let primary = paths
        .iter()
        .min_by(|a, b| a.start_t().total_cmp(&b.start_t()));
    let points = primary.map_or_else(Vec::new, |p| {
        p.points
            .iter()
            .map(|q| {
                let (x, y) = frame.to_language(q.x, q.y);
                StrokePoint {
                    x,
                    y,
                    pressure: q.pressure,
                    t: q.t,
                }
            })
            .collect()
    });
    // The maximum overlap is reached at some path's start.
    let simultaneous = paths
        .iter()
        .map(|p| {
            let t = p.start_t();
            paths
                .iter()
                .filter(|q| q.start_t() <= t && t <= q.end_t())
                .count()
        })
        .max()
        .unwrap_or(0);
    Stroke {
        points,
        paths: simultaneous,
    }
}

/// One finished entry of the tactile pipeline as the interpreter's input: the recognised
/// symbol (if it names one of the language's symbols) and the stroke.
pub fn input(event: &mca_tactile::Event, frame: &SensorFrame) -> Input {
    let symbol = symbol_for_kind(event.recognition.kind).map(|id| Symbol {
        key: SymbolKey::Id(id),
        params: params(&event.recognition),
    });
    Input {
        symbol,
        stroke: stroke(&event.symbol, frame).summary(),
    }
}

/// Gives tracked contacts finger roles for the direct mode (Fig. 4.13 is missing, so the rule
/// is ours): the first finger down on an empty sensor is the middle finger, the one that drives
/// the TCP; a later finger clearly below it (more than `thumb_drop_mm`) is the thumb, one left
/// of it the index, one right of it the ring finger, and a second one on the right the little
/// finger (a right hand). A role stays with its track until the track ends.
#[derive(Debug, Clone)]
pub struct FingerRoles {
    pub thumb_drop_mm: f64,
    roles: Vec<(u32, Finger)>,
    samples: Vec<ContactSample>,
    /// Contacts without a role this frame, in touch order (reused, so a frame allocates nothing).
    fresh: Vec<usize>,
}

impl Default for FingerRoles {
    fn default() -> FingerRoles {
        FingerRoles {
            thumb_drop_mm: 15.0,
            roles: Vec::new(),
            samples: Vec::new(),
            fresh: Vec::new(),
        }
    }
}

impl FingerRoles {
    /// The contacts of one frame (cell coordinates, raw peak values) as samples in the
    /// language's frame, pressure over the sensor's full scale.
    pub fn update(&mut self, contacts: &[TrackedContact], geometry: &Geometry) -> &[ContactSample] {
        let frame = SensorFrame::new(geometry);
        self.roles
            .retain(|(id, _)| contacts.iter().any(|c| c.id == *id));
        let pos = |c: &TrackedContact| frame.cell_to_language(c.contact.x, c.contact.y);
        // New contacts take roles in the order they touched down (the tracker numbers tracks
        // in that order), not in the order of the list, which may change from frame to frame:
        // two fingers that arrive in one frame, or come back after a frame without contacts,
        // must not swap middle and ring (which turns the TCP's z motion upside down).
        self.fresh.clear();
        self.fresh.extend(
            (0..contacts.len())
                .filter(|&i| !self.roles.iter().any(|(id, _)| *id == contacts[i].id)),
        );
        self.fresh.sort_by_key(|&i| contacts[i].id);
        for &i in &self.fresh {
            let c = &contacts[i];
            let middle = self
                .roles
                .iter()
                .find(|(_, f)| *f == Finger::Middle)
                .and_then(|(id, _)| contacts.iter().find(|m| m.id == *id))
                .map(pos);
            let taken = |f: Finger| self.roles.iter().any(|(_, g)| *g == f);
            let (x, y) = pos(c);
            let wanted: &[Finger] = match middle {
                None => &[Finger::Middle],
                Some((_, my)) if my - y > self.thumb_drop_mm => &[Finger::Thumb],
                Some((mx, _)) if x < mx => &[Finger::Index],
                Some(_) => &[Finger::Ring, Finger::Little],
            };
            if let Some(f) = wanted.iter().copied().find(|f| !taken(*f)) {
                self.roles.push((c.id, f));
            }
        }
        self.samples.clear();
        for (id, finger) in &self.roles {
            if let Some(c) = contacts.iter().find(|c| c.id == *id) {
                let (x, y) = pos(c);
                self.samples.push(ContactSample {
                    finger: *finger,
                    x,
                    y,
                    pressure: c.contact.peak / geometry.max_value.max(f64::MIN_POSITIVE),
                    touching: true,
                });
            }
        }
        &self.samples
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn touch(id: u32, col: f64, row: f64) -> TrackedContact {
        TrackedContact {
            id,
            contact: mca_tactile::Contact {
                x: col,
                y: row,
                peak: 500.0,
                area: 1000.0,
                eccentricity: 0.0,
                eccentricity_moments: 0.0,
                axis_a: 1.0,
                angle: 0.0,
                pixels: 4,
            },
        }
    }

    fn role_of(samples: &[ContactSample], x_of: f64, frame: &SensorFrame) -> Option<Finger> {
        let (x, _) = frame.cell_to_language(x_of, 6.0);
        samples
            .iter()
            .find(|s| (s.x - x).abs() < 1e-9)
            .map(|s| s.finger)
    }

    #[test]
    fn fingers_new_in_one_frame_take_roles_in_touch_order_not_list_order() {
        let g = Geometry::DSAMOD6;
        let frame = SensorFrame::new(&g);
        // Middle (touched first, lower track id) at column 8, ring at column 12, listed ring
        // first, as the contacts edge may list them; both new to the roles at once.
        for list in [
            vec![touch(8, 12.0, 6.0), touch(7, 8.0, 6.0)],
            vec![touch(7, 8.0, 6.0), touch(8, 12.0, 6.0)],
        ] {
            let mut roles = FingerRoles::default();
            let samples = roles.update(&list, &g).to_vec();
            assert_eq!(
                role_of(&samples, 8.0, &frame),
                Some(Finger::Middle),
                "{list:?}"
            );
            assert_eq!(
                role_of(&samples, 12.0, &frame),
                Some(Finger::Ring),
                "{list:?}"
            );
            // The order of the list changes in the next frame; the roles stay.
            let swapped: Vec<_> = list.iter().rev().copied().collect();
            let samples = roles.update(&swapped, &g).to_vec();
            assert_eq!(role_of(&samples, 8.0, &frame), Some(Finger::Middle));
            assert_eq!(role_of(&samples, 12.0, &frame), Some(Finger::Ring));
        }
    }

    #[test]
    fn every_tactile_gesture_has_a_language_symbol_of_its_name() {
        for k in SymbolKind::GESTURES {
            let id = symbol_for_kind(k);
            assert!(id.is_some_and(|id| id.is_custom()), "{k:?}");
            assert_eq!(id.and_then(|i| i.name()).as_deref(), Some(k.name()));
        }
        assert_eq!(symbol_for_kind(SymbolKind::Unknown), None);
        assert_eq!(symbol_for_kind(SymbolKind::SingleStroke), None);
        assert_eq!(symbol_for_kind(SymbolKind::Stop), Some(crate::symbol::STOP));
    }

    #[test]
    fn handwriting_classes_map_to_their_characters() {
        assert_eq!(symbol_for_class("h"), Some(SymbolId(104)));
        assert_eq!(symbol_for_class("at"), Some(SymbolId(64)));
        assert_eq!(symbol_for_class("ampersand"), Some(SymbolId(38)));
        assert_eq!(symbol_for_class("question_mark"), Some(SymbolId(63)));
        assert_eq!(symbol_for_class("stop"), Some(crate::symbol::STOP));
        assert_eq!(symbol_for_class("circle"), None);
        assert_eq!(symbol_for_class("COMMA"), None);
        let mut mapped = 0;
        for c in mca_symbols::builtin::CLASSES {
            if let Some(id) = symbol_for_class(c) {
                mapped += 1;
                assert!(id.name().is_some(), "{c}");
            }
        }
        // 19 letters, x and v, and the four named characters.
        assert_eq!(mapped, 25);
    }

    #[test]
    fn the_corners_of_the_dsamod6_are_where_the_dfa_puts_its_buttons() {
        let f = SensorFrame::new(&Geometry::DSAMOD6);
        // Bottom-left cell (row 11, col 0) is near the origin, top-right near (96, 72).
        assert_eq!(f.cell_to_language(0.0, 11.0), (3.0, 3.0));
        assert_eq!(f.cell_to_language(15.0, 0.0), (93.0, 69.0));
    }

    proptest! {
        #[test]
        fn directions_agree_with_the_flipped_vector(dx in -50.0..50.0f64, dy in -50.0..50.0f64) {
            prop_assume!(dx.hypot(dy) > 1e-6);
            // A vector in image coordinates (y down), its tactile direction as seen.
            let tactile = (-dy).atan2(dx);
            let f = SensorFrame { pitch_mm: 6.0, height_mm: 72.0 };
            let (x0, y0) = f.to_language(10.0, 10.0);
            let (x1, y1) = f.to_language(10.0 + dx, 10.0 + dy);
            let (_, lang) = crate::stroke::vector((x0, y0), (x1, y1));
            let diff = (direction_to_language(tactile) - lang).rem_euclid(TAU);
            prop_assert!(diff < 1e-9 || TAU - diff < 1e-9, "{} vs {}", direction_to_language(tactile), lang);
        }
    }
}
