//! Frame-to-frame tracking: gives every contact the id of the finger track it continues, and
//! reports a contact only once its track is confirmed (track initiation).
//!
//! Why confirmation: the image threshold alone lets white cell noise through as one-pixel,
//! one-frame contacts (at the simulated DSAMOD-6's defaults about 7 per hour, see
//! [`crate::NoiseModel`]), and every consumer of the contacts (the live contact the language
//! and the handwriting recogniser follow, direct mode) took such a blip for a touch. A finger
//! stays for many frames; independent noise almost never repeats within the gate, so
//! requiring [`TrackerParams::confirm_frames`] consecutive frames removes the noise at the
//! cost of that many frames minus one of touch-down latency.

use crate::image::Contact;

/// Consecutive frames a new track must be seen in before its contacts are reported: 2, one
/// frame (20 ms at 50 frames/s) of touch-down latency, which brings the simulated sensor's
/// noise from about 7 phantom contacts per hour to about 4e-5 (one in some 2.7 years).
pub const DEFAULT_CONFIRM_FRAMES: u32 = 2;

/// Parameters of the tracker.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackerParams {
    /// Largest distance, in cells, between a track's predicted position and a contact that
    /// continues it. Default 3 cells: a fast finger moves about 0.5 cells per 20 ms frame.
    pub gate_cells: f64,
    /// Frames a track survives without a contact before it ends (bridges a flickering
    /// contact). Default 2. Only confirmed tracks are bridged: a tentative one ends at its
    /// first miss, so noise cannot be confirmed by blips a few frames apart.
    pub max_missed: u32,
    /// Consecutive frames (this one included) a new track must be matched in before its
    /// contacts are reported; 1 reports every contact at once. Default
    /// [`DEFAULT_CONFIRM_FRAMES`].
    pub confirm_frames: u32,
}

impl Default for TrackerParams {
    fn default() -> TrackerParams {
        TrackerParams {
            gate_cells: 3.0,
            max_missed: 2,
            confirm_frames: DEFAULT_CONFIRM_FRAMES,
        }
    }
}

/// A contact with the id of its track. Ids are unique for the tracker's lifetime and given in
/// the order tracks are confirmed, so the oldest finger on the sensor has the smallest id.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackedContact {
    pub id: u32,
    pub contact: Contact,
}

#[derive(Debug, Clone, Copy)]
struct Track {
    /// 0 while tentative.
    id: u32,
    /// Consecutive frames matched while tentative.
    hits: u32,
    x: f64,
    y: f64,
    vx: f64,
    vy: f64,
    missed: u32,
    matched: bool,
}

/// Nearest-neighbour tracking with a constant-velocity prediction. Pairs are assigned
/// greedily from the closest one, which is deterministic and, for the few fingers of a hand,
/// as good as an optimal assignment; confirmed tracks choose before tentative ones, so a noise
/// blip beside a moving finger cannot take the finger's contact from its track.
#[derive(Default)]
pub struct Tracker {
    params: TrackerParams,
    tracks: Vec<Track>,
    next_id: u32,
    /// (tentative, distance^2, track, contact).
    pairs: Vec<(bool, f64, usize, usize)>,
    taken: Vec<usize>,
    out: Vec<TrackedContact>,
}

impl Tracker {
    pub fn new(params: TrackerParams) -> Tracker {
        Tracker {
            params,
            next_id: 1,
            ..Tracker::default()
        }
    }

    pub fn set_params(&mut self, params: TrackerParams) {
        self.params = params;
    }

    /// Forgets every track (ids keep counting up).
    pub fn reset(&mut self) {
        self.tracks.clear();
    }

    /// Assigns the contacts of a new frame to tracks; returns the contacts of confirmed tracks
    /// with their ids, in input order (contacts of tentative tracks are held back).
    pub fn update(&mut self, contacts: &[Contact]) -> &[TrackedContact] {
        self.pairs.clear();
        let gate2 = self.params.gate_cells * self.params.gate_cells;
        for (ti, t) in self.tracks.iter().enumerate() {
            let (px, py) = (t.x + t.vx, t.y + t.vy);
            for (ci, c) in contacts.iter().enumerate() {
                let d2 = (c.x - px).powi(2) + (c.y - py).powi(2);
                if d2 <= gate2 {
                    self.pairs.push((t.id == 0, d2, ti, ci));
                }
            }
        }
        self.pairs.sort_unstable_by(|a, b| {
            a.0.cmp(&b.0)
                .then(a.1.total_cmp(&b.1))
                .then(a.2.cmp(&b.2))
                .then(a.3.cmp(&b.3))
        });
        // The track each contact went to, by contact index.
        self.taken.clear();
        self.taken.resize(contacts.len(), usize::MAX);
        for t in &mut self.tracks {
            t.matched = false;
        }
        for &(_, _, ti, ci) in &self.pairs {
            let t = &mut self.tracks[ti];
            if t.matched || self.taken[ci] != usize::MAX {
                continue;
            }
            let c = &contacts[ci];
            // The velocity is smoothed so one noisy centroid does not throw the prediction off.
            t.vx = 0.5 * t.vx + 0.5 * (c.x - t.x);
            t.vy = 0.5 * t.vy + 0.5 * (c.y - t.y);
            t.x = c.x;
            t.y = c.y;
            t.missed = 0;
            t.matched = true;
            t.hits = t.hits.saturating_add(1);
            self.taken[ci] = ti;
        }
        for (ci, c) in contacts.iter().enumerate() {
            if self.taken[ci] == usize::MAX {
                self.taken[ci] = self.tracks.len();
                self.tracks.push(Track {
                    id: 0,
                    hits: 1,
                    x: c.x,
                    y: c.y,
                    vx: 0.0,
                    vy: 0.0,
                    missed: 0,
                    matched: true,
                });
            }
        }
        // Ids in track order (creation order), so fingers confirmed in the same frame are
        // numbered by who came first.
        let confirm = self.params.confirm_frames;
        for t in &mut self.tracks {
            if t.id == 0 && t.matched && t.hits >= confirm {
                t.id = Self::next(&mut self.next_id);
            }
        }
        self.out.clear();
        for (ci, &contact) in contacts.iter().enumerate() {
            let id = self.tracks[self.taken[ci]].id;
            if id != 0 {
                self.out.push(TrackedContact { id, contact });
            }
        }
        let max_missed = self.params.max_missed;
        self.tracks.retain_mut(|t| {
            if !t.matched {
                t.missed += 1;
            }
            t.missed <= if t.id == 0 { 0 } else { max_missed }
        });
        &self.out
    }

    /// Hands out the next id; 0 is never one (it marks tentative tracks).
    fn next(next_id: &mut u32) -> u32 {
        let id = (*next_id).max(1);
        *next_id = id.wrapping_add(1).max(1);
        id
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(x: f64, y: f64) -> Contact {
        Contact {
            x,
            y,
            peak: 1.0,
            area: 1.0,
            eccentricity: 0.0,
            eccentricity_moments: 0.0,
            axis_a: 1.0,
            angle: 0.0,
            pixels: 1,
        }
    }

    #[test]
    fn crossing_fingers_keep_their_ids() {
        let mut t = Tracker::new(TrackerParams::default());
        let mut ids = Vec::new();
        for i in 0..10 {
            let s = f64::from(i) * 0.4;
            // Listed in changing order, so ids cannot come from the list position.
            let frame = if i % 2 == 0 {
                vec![at(s, 2.0), at(10.0 - s, 6.0)]
            } else {
                vec![at(10.0 - s, 6.0), at(s, 2.0)]
            };
            let out = t.update(&frame);
            let by_row = |r: f64| out.iter().find(|c| c.contact.y == r).map(|c| c.id);
            ids.push((by_row(2.0), by_row(6.0)));
        }
        // Held back while tentative, then the same two ids to the end.
        let confirmed = DEFAULT_CONFIRM_FRAMES as usize - 1;
        assert!(
            ids[..confirmed].iter().all(|p| *p == (None, None)),
            "{ids:?}"
        );
        let first = ids[confirmed];
        assert!(first.0.is_some() && first.1.is_some(), "{ids:?}");
        assert!(ids[confirmed..].iter().all(|p| *p == first), "{ids:?}");
        assert_ne!(first.0, first.1);
    }

    #[test]
    fn a_lost_contact_gets_a_new_id_after_max_missed() {
        let mut t = Tracker::new(TrackerParams {
            confirm_frames: 1,
            ..TrackerParams::default()
        });
        let a = t.update(&[at(1.0, 1.0)])[0].id;
        t.update(&[]);
        assert_eq!(t.update(&[at(1.1, 1.0)])[0].id, a);
        for _ in 0..3 {
            t.update(&[]);
        }
        assert_ne!(t.update(&[at(1.1, 1.0)])[0].id, a);
    }

    #[test]
    fn a_contact_is_reported_from_its_confirming_frame_on() {
        for confirm in 1..=4u32 {
            let mut t = Tracker::new(TrackerParams {
                confirm_frames: confirm,
                ..TrackerParams::default()
            });
            let seen: Vec<usize> = (0..6)
                .map(|i| t.update(&[at(2.0 + 0.3 * f64::from(i), 3.0)]).len())
                .collect();
            let held = confirm as usize - 1;
            assert!(seen[..held].iter().all(|n| *n == 0), "{confirm}: {seen:?}");
            assert!(seen[held..].iter().all(|n| *n == 1), "{confirm}: {seen:?}");
        }
    }

    #[test]
    fn blips_that_do_not_repeat_in_consecutive_frames_are_never_reported() {
        let mut t = Tracker::new(TrackerParams::default());
        // The same cell blips every other frame: a tentative track is not bridged, so it
        // never collects two consecutive hits; far-apart blips in consecutive frames neither.
        for i in 0..20 {
            let frame = match i % 4 {
                0 => vec![at(1.0, 1.0)],
                2 => vec![at(14.0, 10.0)],
                3 => vec![at(1.0, 10.0)],
                _ => vec![],
            };
            assert!(t.update(&frame).is_empty(), "frame {i}");
        }
    }

    #[test]
    fn a_blip_beside_a_finger_does_not_take_its_contact() {
        let mut t = Tracker::new(TrackerParams::default());
        t.update(&[at(5.0, 5.0)]);
        let id = t.update(&[at(5.5, 5.0)])[0].id;
        // A blip appears where the finger goes next; the finger's track keeps the finger.
        let out = t.update(&[at(6.0, 5.0), at(6.4, 5.2)]).to_vec();
        assert_eq!(out.len(), 1, "{out:?}");
        assert_eq!((out[0].id, out[0].contact.x), (id, 6.0));
        let out = t.update(&[at(6.5, 5.0)]).to_vec();
        assert_eq!((out.len(), out[0].id), (1, id), "{out:?}");
    }

    #[test]
    fn ids_follow_the_order_fingers_touched() {
        let mut t = Tracker::new(TrackerParams::default());
        t.update(&[at(2.0, 2.0)]);
        // The second finger touches a frame later, nearer the first in the list.
        let out = t.update(&[at(9.0, 9.0), at(2.0, 2.1)]).to_vec();
        assert_eq!(out.len(), 1);
        let out = t.update(&[at(9.0, 9.0), at(2.0, 2.2)]).to_vec();
        assert_eq!(out.len(), 2);
        assert!(out[1].id < out[0].id, "{out:?}");
    }
}
