//! A finished input as contact paths (section 4.3.3-4.3.4): the vector from first to last point,
//! the arc through three points, and what the button mode needs (one path, its end point).

use crate::symbol::SymbolParams;

/// One sample of the primary contact: position in sensor units (mm or cells), pressure, time (s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StrokePoint {
    pub x: f64,
    pub y: f64,
    pub pressure: f64,
    pub t: f64,
}

/// The samples of one input, from the first touch to the lift of the last finger.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Stroke {
    /// The primary (first touching) contact's path.
    pub points: Vec<StrokePoint>,
    /// The largest number of simultaneous contacts seen; the button mode needs exactly one.
    pub paths: usize,
}

/// What the interpreter needs of a finished stroke.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StrokeSummary {
    pub paths: usize,
    pub first: (f64, f64),
    pub last: (f64, f64),
    /// First-to-last distance (the vector's length).
    pub length: f64,
    /// The vector's angle from the +y axis towards +x (the thesis measures it against y).
    pub direction: f64,
    /// The central angle of the three-point circle, ccw positive; `None` for a straight stroke.
    pub arc: Option<f64>,
    pub pressure: f64,
    pub duration: f64,
}

impl Stroke {
    /// Summarises the stroke; `None` without points.
    pub fn summary(&self) -> Option<StrokeSummary> {
        let first = self.points.first()?;
        let last = self.points.last()?;
        let (length, direction) = vector((first.x, first.y), (last.x, last.y));
        let pressure =
            self.points.iter().map(|p| p.pressure).sum::<f64>() / self.points.len() as f64;
        Some(StrokeSummary {
            paths: self.paths.max(1),
            first: (first.x, first.y),
            last: (last.x, last.y),
            length,
            direction,
            arc: arc_angle(&self.points),
            pressure,
            duration: (last.t - first.t).max(0.0),
        })
    }
}

impl StrokeSummary {
    /// The stroke as the features of a `dir` symbol: both the vector and the arc, since "how
    /// the input is interpreted depends on the chosen context" (4.3.3).
    pub fn params(&self) -> SymbolParams {
        SymbolParams {
            pressure: self.pressure,
            // Speed is inversely proportional to the input's duration (4.3.1).
            speed: if self.duration > 0.0 {
                1.0 / self.duration
            } else {
                0.0
            },
            length: self.length,
            direction: self.direction,
            angle: self.arc.unwrap_or(0.0),
        }
    }
}

/// Length and direction (radians from +y towards +x) of the vector from `s` to `e`.
pub fn vector(s: (f64, f64), e: (f64, f64)) -> (f64, f64) {
    let (dx, dy) = (e.0 - s.0, e.1 - s.1);
    (dx.hypot(dy), dx.atan2(dy))
}

/// Centre of the circle through three points; `None` when they are (nearly) collinear.
pub fn circle_through(a: (f64, f64), b: (f64, f64), c: (f64, f64)) -> Option<(f64, f64)> {
    let d = 2.0 * (a.0 * (b.1 - c.1) + b.0 * (c.1 - a.1) + c.0 * (a.1 - b.1));
    let scale = [(a, b), (b, c), (a, c)]
        .iter()
        .map(|(p, q)| (p.0 - q.0).powi(2) + (p.1 - q.1).powi(2))
        .fold(0.0, f64::max);
    // Relative test: d has the units of an area, compared with the squared extent.
    if scale == 0.0 || d.abs() <= 1e-6 * scale {
        return None;
    }
    let sa = a.0 * a.0 + a.1 * a.1;
    let sb = b.0 * b.0 + b.1 * b.1;
    let sc = c.0 * c.0 + c.1 * c.1;
    let ux = (sa * (b.1 - c.1) + sb * (c.1 - a.1) + sc * (a.1 - b.1)) / d;
    let uy = (sa * (c.0 - b.0) + sb * (a.0 - c.0) + sc * (b.0 - a.0)) / d;
    Some((ux, uy))
}

/// The central angle S-C-E of the arc through the first point S, the last point E and the
/// path point whose distances to S and E match best (4.3.3), signed ccw positive, swept the
/// way the path goes (through the middle point), so it can exceed pi.
pub fn arc_angle(points: &[StrokePoint]) -> Option<f64> {
    let s = points.first().map(|p| (p.x, p.y))?;
    let e = points.last().map(|p| (p.x, p.y))?;
    let dist = |p: (f64, f64), q: (f64, f64)| (p.0 - q.0).hypot(p.1 - q.1);
    let m = points.iter().map(|p| (p.x, p.y)).min_by(|p, q| {
        let dp = (dist(*p, s) - dist(*p, e)).abs();
        let dq = (dist(*q, s) - dist(*q, e)).abs();
        dp.total_cmp(&dq)
    })?;
    let c = circle_through(s, m, e)?;
    let ang = |p: (f64, f64)| (p.1 - c.1).atan2(p.0 - c.0);
    let tau = std::f64::consts::TAU;
    let to_e = (ang(e) - ang(s)).rem_euclid(tau);
    let to_m = (ang(m) - ang(s)).rem_euclid(tau);
    Some(if to_m <= to_e { to_e } else { to_e - tau })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    fn pts(xy: &[(f64, f64)]) -> Vec<StrokePoint> {
        xy.iter()
            .enumerate()
            .map(|(i, (x, y))| StrokePoint {
                x: *x,
                y: *y,
                pressure: 1.0,
                t: i as f64 * 0.1,
            })
            .collect()
    }

    fn arc_points(cx: f64, cy: f64, r: f64, a0: f64, sweep: f64, n: usize) -> Vec<StrokePoint> {
        let xy: Vec<(f64, f64)> = (0..=n)
            .map(|i| {
                let a = a0 + sweep * i as f64 / n as f64;
                (cx + r * a.cos(), cy + r * a.sin())
            })
            .collect();
        pts(&xy)
    }

    #[test]
    fn direction_is_measured_from_the_y_axis() {
        let (l, d) = vector((0.0, 0.0), (10.0, 0.0));
        assert!((l - 10.0).abs() < 1e-12 && (d - FRAC_PI_2).abs() < 1e-12);
        let (_, d) = vector((0.0, 0.0), (0.0, 5.0));
        assert!(d.abs() < 1e-12);
    }

    #[test]
    fn a_straight_stroke_has_no_arc() {
        assert_eq!(
            arc_angle(&pts(&[(0.0, 0.0), (5.0, 5.0), (10.0, 10.0)])),
            None
        );
    }

    #[test]
    fn a_three_quarter_circle_is_not_mistaken_for_a_quarter() {
        let a = arc_angle(&arc_points(0.0, 0.0, 20.0, 0.0, 1.5 * PI, 30));
        assert!(a.is_some_and(|a| (a - 1.5 * PI).abs() < 1e-9), "{a:?}");
        let a = arc_angle(&arc_points(0.0, 0.0, 20.0, 0.0, -FRAC_PI_2, 30));
        assert!(a.is_some_and(|a| (a + FRAC_PI_2).abs() < 1e-9), "{a:?}");
    }

    proptest! {
        #[test]
        fn arcs_on_a_circle_give_their_central_angle(
            cx in -50.0..50.0f64, cy in -50.0..50.0f64, r in 5.0..100.0f64,
            a0 in -PI..PI, sweep in prop_oneof![0.2..6.0f64, -6.0..-0.2f64], n in 8usize..60,
        ) {
            let a = arc_angle(&arc_points(cx, cy, r, a0, sweep, n));
            prop_assert!(a.is_some_and(|a| (a - sweep).abs() < 1e-6), "{:?} vs {}", a, sweep);
        }

        #[test]
        fn the_vector_joins_first_and_last_point(
            x0 in -100.0..100.0f64, y0 in -100.0..100.0f64, x1 in -100.0..100.0f64, y1 in -100.0..100.0f64,
        ) {
            let (l, d) = vector((x0, y0), (x1, y1));
            prop_assert!((x0 + l * d.sin() - x1).abs() < 1e-9);
            prop_assert!((y0 + l * d.cos() - y1).abs() < 1e-9);
        }
    }
}
