//! From a per-cycle contact stream to gestures: the symbol-end rule of section 4.3.
//!
//! Points are collected while the contact touches; lifting ends a stroke; a new touch within
//! `lift_ms` adds another stroke to the same gesture (multi-stroke symbols), and a lift that
//! lasts `lift_ms` ends the gesture.

use crate::geometry::{Gesture, Point};

/// Accumulates strokes and decides when a gesture is complete.
#[derive(Debug, Clone)]
pub struct Segmenter {
    /// How long the contact must stay lifted to end a gesture, in ms.
    pub lift_ms: f64,
    gesture: Gesture,
    touching: bool,
    lifted_at: f64,
}

impl Segmenter {
    pub fn new(lift_ms: f64) -> Segmenter {
        Segmenter {
            lift_ms,
            gesture: Vec::new(),
            touching: false,
            lifted_at: 0.0,
        }
    }

    /// Feeds one sample; returns the finished gesture when the lift time has just run out.
    /// Samples with a non-finite position are ignored (a sensor glitch, not a point).
    pub fn push(
        &mut self,
        t_ms: f64,
        x: f64,
        y: f64,
        pressure: f64,
        touching: bool,
    ) -> Option<Gesture> {
        if touching && x.is_finite() && y.is_finite() {
            if !self.touching || self.gesture.is_empty() {
                self.gesture.push(Vec::new());
            }
            self.touching = true;
            let p = Point {
                x,
                y,
                t_ms,
                pressure: pressure.is_finite().then_some(pressure),
            };
            if let Some(s) = self.gesture.last_mut() {
                s.push(p);
            }
            return None;
        }
        if touching {
            return None;
        }
        if self.touching {
            self.touching = false;
            self.lifted_at = t_ms;
        }
        if !self.gesture.is_empty() && t_ms - self.lifted_at >= self.lift_ms {
            return Some(std::mem::take(&mut self.gesture));
        }
        None
    }

    /// Points collected so far in the open gesture.
    pub fn pending_points(&self) -> usize {
        self.gesture.iter().map(Vec::len).sum()
    }

    /// Drops the open gesture.
    pub fn reset(&mut self) {
        self.gesture.clear();
        self.touching = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_short_lift_joins_strokes_and_a_long_one_ends_the_gesture() {
        let mut s = Segmenter::new(300.0);
        let mut out = Vec::new();
        let mut t = 0.0;
        let mut feed = |s: &mut Segmenter, touching: bool, n: usize, out: &mut Vec<Gesture>| {
            for i in 0..n {
                if let Some(g) = s.push(t, i as f64, 0.0, 0.5, touching) {
                    out.push(g);
                }
                t += 10.0;
            }
        };
        feed(&mut s, true, 5, &mut out); // stroke 1
        feed(&mut s, false, 10, &mut out); // 100 ms lift
        feed(&mut s, true, 4, &mut out); // stroke 2
        assert!(out.is_empty());
        assert_eq!(s.pending_points(), 9);
        feed(&mut s, false, 40, &mut out); // 400 ms lift
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].len(), 2);
        assert_eq!(out[0][0].len(), 5);
        assert_eq!(out[0][1].len(), 4);
        assert_eq!(out[0][0][0].pressure, Some(0.5));
        assert_eq!(s.pending_points(), 0);
    }

    #[test]
    fn idle_lifts_emit_nothing() {
        let mut s = Segmenter::new(100.0);
        for i in 0..100 {
            assert!(s.push(i as f64 * 10.0, 0.0, 0.0, 0.0, false).is_none());
        }
    }

    #[test]
    fn nan_positions_are_ignored() {
        let mut s = Segmenter::new(100.0);
        s.push(0.0, f64::NAN, 1.0, 0.0, true);
        assert_eq!(s.pending_points(), 0);
    }
}
