//! Frame-to-frame tracking: gives every contact the id of the finger track it continues.

use crate::image::Contact;

/// Parameters of the tracker.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackerParams {
    /// Largest distance, in cells, between a track's predicted position and a contact that
    /// continues it. Default 3 cells: a fast finger moves about 0.5 cells per 20 ms frame.
    pub gate_cells: f64,
    /// Frames a track survives without a contact before it ends (bridges a flickering
    /// contact). Default 2.
    pub max_missed: u32,
}

impl Default for TrackerParams {
    fn default() -> TrackerParams {
        TrackerParams {
            gate_cells: 3.0,
            max_missed: 2,
        }
    }
}

/// A contact with the id of its track. Ids are unique for the tracker's lifetime.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackedContact {
    pub id: u32,
    pub contact: Contact,
}

#[derive(Debug, Clone, Copy)]
struct Track {
    id: u32,
    x: f64,
    y: f64,
    vx: f64,
    vy: f64,
    missed: u32,
    matched: bool,
}

/// Nearest-neighbour tracking with a constant-velocity prediction. Pairs are assigned
/// greedily from the closest one, which is deterministic and, for the few fingers of a hand,
/// as good as an optimal assignment.
#[derive(Default)]
pub struct Tracker {
    params: TrackerParams,
    tracks: Vec<Track>,
    next_id: u32,
    pairs: Vec<(f64, usize, usize)>,
    taken: Vec<bool>,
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

    /// Assigns the contacts of a new frame to tracks; returns them with ids, in input order.
    pub fn update(&mut self, contacts: &[Contact]) -> &[TrackedContact] {
        self.pairs.clear();
        let gate2 = self.params.gate_cells * self.params.gate_cells;
        for (ti, t) in self.tracks.iter().enumerate() {
            let (px, py) = (t.x + t.vx, t.y + t.vy);
            for (ci, c) in contacts.iter().enumerate() {
                let d2 = (c.x - px).powi(2) + (c.y - py).powi(2);
                if d2 <= gate2 {
                    self.pairs.push((d2, ti, ci));
                }
            }
        }
        self.pairs
            .sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        self.taken.clear();
        self.taken.resize(contacts.len(), false);
        self.out.clear();
        self.out.extend(
            contacts
                .iter()
                .map(|&contact| TrackedContact { id: 0, contact }),
        );
        for t in &mut self.tracks {
            t.matched = false;
        }
        for &(_, ti, ci) in &self.pairs {
            let t = &mut self.tracks[ti];
            if t.matched || self.taken[ci] {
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
            self.taken[ci] = true;
            self.out[ci].id = t.id;
        }
        let max_missed = self.params.max_missed;
        self.tracks.retain_mut(|t| {
            if !t.matched {
                t.missed += 1;
            }
            t.missed <= max_missed
        });
        for (ci, c) in contacts.iter().enumerate() {
            if !self.taken[ci] {
                let id = self.next_id;
                self.next_id = self.next_id.wrapping_add(1).max(1);
                self.tracks.push(Track {
                    id,
                    x: c.x,
                    y: c.y,
                    vx: 0.0,
                    vy: 0.0,
                    missed: 0,
                    matched: true,
                });
                self.out[ci].id = id;
            }
        }
        &self.out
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
        assert!(ids.iter().all(|p| *p == ids[0]), "{ids:?}");
        assert_ne!(ids[0].0, ids[0].1);
    }

    #[test]
    fn a_lost_contact_gets_a_new_id_after_max_missed() {
        let mut t = Tracker::new(TrackerParams::default());
        let a = t.update(&[at(1.0, 1.0)])[0].id;
        t.update(&[]);
        assert_eq!(t.update(&[at(1.1, 1.0)])[0].id, a);
        for _ in 0..3 {
            t.update(&[]);
        }
        assert_ne!(t.update(&[at(1.1, 1.0)])[0].id, a);
    }
}
