//! Per-path stroke analysis (thesis 4.3.1 and 4.3.3): the line-segment test (eq. 4.15), the
//! polygonal approximation for turns, turn types and the physical features of a path.
//!
//! Turn directions are as seen looking at the sensor with row 0 at the top: a left turn is
//! counter-clockwise on the printed image. Because image y grows downwards, a left turn has a
//! negative cross product `v1.x * v2.y - v1.y * v2.x`. Directions and arc angles are likewise
//! measured counter-clockwise as seen, with 0 along +x.

use crate::path::{Path, PathPoint};

/// Thresholds of the stroke analysis, all with the defaults found on the simulated sensor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StrokeParams {
    /// k of eq. 4.15: a path is a line when every point is within d = lambda / k of the chord
    /// (lambda = chord length). Default 8: centroids of neighbouring fingers wobble by
    /// up to a millimetre as the fingers cross cell borders.
    pub line_k: f64,
    /// Split threshold d_max of the polygonal approximation, mm. Default 1.5 mm.
    pub dp_epsilon_mm: f64,
    /// Bends below this angle between successive polygon edges count as straight. Default 8 deg.
    pub min_turn_deg: f64,
    /// A path that never leaves a circle of this radius around its first point is stationary
    /// (a finger held still). Default 4 mm.
    pub stationary_mm: f64,
    /// A curve is closed when its chord is below this fraction of its length. Default 0.35.
    pub closed_ratio: f64,
}

impl Default for StrokeParams {
    fn default() -> StrokeParams {
        StrokeParams {
            line_k: 8.0,
            dp_epsilon_mm: 1.5,
            min_turn_deg: 8.0,
            stationary_mm: 4.0,
            closed_ratio: 0.35,
        }
    }
}

/// The pattern of one path (`getPattern` of Table 4.1). Stationary is not in the thesis' four
/// categories, but held fingers are part of several symbols and must not count as lines.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Turn {
    Stationary,
    Line,
    Left,
    Right,
    /// A left turn followed by a right turn.
    SigmoidLeftRight,
    /// A right turn followed by a left turn.
    SigmoidRightLeft,
    /// More than two changes of turn direction.
    Irregular,
}

impl Turn {
    /// True for every pattern that is neither stationary nor a line (`isCurve`).
    pub fn is_curve(self) -> bool {
        !matches!(self, Turn::Stationary | Turn::Line)
    }
}

/// The features of one path (thesis 4.3.1 "further symbol interpretation" and 4.3.3).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PathFeatures {
    pub turn: Turn,
    /// Chord length for a line, the summed point distances otherwise, mm.
    pub length: f64,
    /// Distance from the first to the last point, mm.
    pub chord: f64,
    /// Direction of the chord, radians counter-clockwise as seen from +x.
    pub direction: f64,
    /// Seconds between first and last point.
    pub duration: f64,
    /// length / duration, mm/s (the thesis' speed is inversely proportional to the duration).
    pub speed: f64,
    /// Mean pressure of the points, 0 to 1.
    pub pressure: f64,
    /// Largest contact size (axis a) along the path, mm.
    pub size: f64,
    /// Signed central angle of the three-point circle through start, end and the point
    /// equidistant to both, radians (positive = left); 0 for lines and stationary paths.
    pub arc_angle: f64,
    /// Curve whose end comes back near its start.
    pub closed: bool,
}

/// Eq. 4.15: every point within lambda / k of the segment from the first to the last point.
pub fn is_line_segment(points: &[PathPoint], k: f64) -> bool {
    let (Some(a), Some(b)) = (points.first(), points.last()) else {
        return false;
    };
    let lambda = dist(a, b);
    let d = lambda / k;
    points.iter().all(|p| segment_distance(p, a, b) <= d)
}

/// Polygonal approximation by recursive splitting at the farthest point (Fig. 4.12, the
/// Douglas-Peucker / Sklansky-Gonzalez scheme): the indices of the control points.
pub fn polygon(points: &[PathPoint], epsilon: f64) -> Vec<usize> {
    let mut keep = vec![false; points.len()];
    if points.is_empty() {
        return Vec::new();
    }
    keep[0] = true;
    keep[points.len() - 1] = true;
    let mut stack = vec![(0, points.len() - 1)];
    while let Some((i, j)) = stack.pop() {
        if j <= i + 1 {
            continue;
        }
        let (a, b) = (&points[i], &points[j]);
        let (mut far, mut far_d) = (i, 0.0);
        for (k, p) in points.iter().enumerate().take(j).skip(i + 1) {
            let d = segment_distance(p, a, b);
            if d > far_d {
                far = k;
                far_d = d;
            }
        }
        if far_d > epsilon {
            keep[far] = true;
            stack.push((i, far));
            stack.push((far, j));
        }
    }
    keep.iter()
        .enumerate()
        .filter(|(_, k)| **k)
        .map(|(i, _)| i)
        .collect()
}

/// The turn type of a path (`getPattern`).
pub fn turn_type(points: &[PathPoint], params: &StrokeParams) -> Turn {
    let Some(first) = points.first() else {
        return Turn::Stationary;
    };
    if points
        .iter()
        .all(|p| dist(p, first) <= params.stationary_mm)
    {
        return Turn::Stationary;
    }
    if is_line_segment(points, params.line_k) {
        return Turn::Line;
    }
    let control = polygon(points, params.dp_epsilon_mm);
    let min_sin = params.min_turn_deg.to_radians().sin();
    // Signs of the bends between successive polygon edges, runs of one sign merged.
    let mut runs: Vec<bool> = Vec::new(); // true = left
    for w in control.windows(3) {
        let (a, b, c) = (&points[w[0]], &points[w[1]], &points[w[2]]);
        let (v1, v2) = ((b.x - a.x, b.y - a.y), (c.x - b.x, c.y - b.y));
        let cross = v1.0 * v2.1 - v1.1 * v2.0;
        let norm = (v1.0.hypot(v1.1) * v2.0.hypot(v2.1)).max(f64::MIN_POSITIVE);
        if (cross / norm).abs() < min_sin && v1.0 * v2.0 + v1.1 * v2.1 > 0.0 {
            continue;
        }
        let left = cross < 0.0;
        if runs.last() != Some(&left) {
            runs.push(left);
        }
    }
    match runs.as_slice() {
        [] => Turn::Line,
        [true] => Turn::Left,
        [false] => Turn::Right,
        [true, false] => Turn::SigmoidLeftRight,
        [false, true] => Turn::SigmoidRightLeft,
        _ => Turn::Irregular,
    }
}

/// Centre and radius of the circle through three points (eq. 4.16 solved as a linear system);
/// `None` when they are collinear.
pub fn circle_through(a: (f64, f64), b: (f64, f64), c: (f64, f64)) -> Option<((f64, f64), f64)> {
    let d = 2.0 * (a.0 * (b.1 - c.1) + b.0 * (c.1 - a.1) + c.0 * (a.1 - b.1));
    if d.abs() < 1e-12 {
        return None;
    }
    let (a2, b2, c2) = (
        a.0 * a.0 + a.1 * a.1,
        b.0 * b.0 + b.1 * b.1,
        c.0 * c.0 + c.1 * c.1,
    );
    let x = (a2 * (b.1 - c.1) + b2 * (c.1 - a.1) + c2 * (a.1 - b.1)) / d;
    let y = (a2 * (c.0 - b.0) + b2 * (a.0 - c.0) + c2 * (b.0 - a.0)) / d;
    Some(((x, y), (a.0 - x).hypot(a.1 - y)))
}

/// The signed central angle S-C-E of the arc through the path (thesis 4.3.3): the circle
/// passes through the first point S, the last point E and the point whose distances to S and
/// E match best; the angle runs from S to E through that point. Positive = left (as seen).
pub fn arc_angle(points: &[PathPoint]) -> Option<f64> {
    let (s, e) = (points.first()?, points.last()?);
    let inner = points.get(1..points.len().saturating_sub(1))?;
    let m = inner.iter().min_by(|p, q| {
        let dp = (dist(p, s) - dist(p, e)).abs();
        let dq = (dist(q, s) - dist(q, e)).abs();
        dp.total_cmp(&dq)
    })?;
    let (centre, _) = circle_through((s.x, s.y), (m.x, m.y), (e.x, e.y))?;
    // Angles counter-clockwise as seen: image y is flipped.
    let phi = |p: &PathPoint| (-(p.y - centre.1)).atan2(p.x - centre.0);
    let tau = std::f64::consts::TAU;
    let sweep_e = (phi(e) - phi(s)).rem_euclid(tau);
    let sweep_m = (phi(m) - phi(s)).rem_euclid(tau);
    Some(if sweep_m <= sweep_e {
        sweep_e
    } else {
        sweep_e - tau
    })
}

/// Every feature of one path.
pub fn features(path: &Path, params: &StrokeParams) -> PathFeatures {
    let pts = &path.points;
    let turn = turn_type(pts, params);
    let (chord, direction) = match (pts.first(), pts.last()) {
        (Some(a), Some(b)) => (dist(a, b), (-(b.y - a.y)).atan2(b.x - a.x)),
        _ => (0.0, 0.0),
    };
    let polyline: f64 = pts.windows(2).map(|w| dist(&w[0], &w[1])).sum();
    let length = if turn == Turn::Line { chord } else { polyline };
    let duration = path.end_t() - path.start_t();
    let n = pts.len().max(1) as f64;
    PathFeatures {
        turn,
        length,
        chord,
        direction,
        duration,
        speed: if duration > 0.0 {
            length / duration
        } else {
            0.0
        },
        pressure: pts.iter().map(|p| p.pressure).sum::<f64>() / n,
        size: pts.iter().map(|p| p.size).fold(0.0, f64::max),
        arc_angle: if turn.is_curve() {
            arc_angle(pts).unwrap_or(0.0)
        } else {
            0.0
        },
        closed: turn.is_curve() && chord < params.closed_ratio * polyline,
    }
}

fn dist(a: &PathPoint, b: &PathPoint) -> f64 {
    (a.x - b.x).hypot(a.y - b.y)
}

/// Distance from `p` to the segment a-b.
fn segment_distance(p: &PathPoint, a: &PathPoint, b: &PathPoint) -> f64 {
    let (dx, dy) = (b.x - a.x, b.y - a.y);
    let len2 = dx * dx + dy * dy;
    if len2 == 0.0 {
        return dist(p, a);
    }
    let s = (((p.x - a.x) * dx + (p.y - a.y) * dy) / len2).clamp(0.0, 1.0);
    (p.x - (a.x + s * dx)).hypot(p.y - (a.y + s * dy))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::PI;

    fn pts(xy: &[(f64, f64)]) -> Vec<PathPoint> {
        xy.iter()
            .enumerate()
            .map(|(i, &(x, y))| PathPoint {
                t: i as f64 * 0.02,
                x,
                y,
                pressure: 0.5,
                size: 10.0,
            })
            .collect()
    }

    /// An arc as seen on the sensor: `left` = counter-clockwise on the printed image.
    fn arc(r: f64, sweep: f64, left: bool, n: usize) -> Vec<PathPoint> {
        let xy: Vec<(f64, f64)> = (0..n)
            .map(|i| {
                let a = sweep * i as f64 / (n - 1) as f64 * if left { 1.0 } else { -1.0 };
                (50.0 + r * a.cos(), 50.0 - r * a.sin())
            })
            .collect();
        pts(&xy)
    }

    #[test]
    fn lines_and_stationary_paths() {
        let p = StrokeParams::default();
        let line = pts(&[(0.0, 0.0), (5.0, 0.3), (10.0, -0.2), (20.0, 0.0)]);
        assert!(is_line_segment(&line, p.line_k));
        assert_eq!(turn_type(&line, &p), Turn::Line);
        let held = pts(&[(0.0, 0.0), (1.0, 0.5), (0.5, 1.0)]);
        assert_eq!(turn_type(&held, &p), Turn::Stationary);
    }

    #[test]
    fn turn_directions_follow_the_printed_image() {
        let p = StrokeParams::default();
        assert_eq!(turn_type(&arc(20.0, PI / 2.0, true, 30), &p), Turn::Left);
        assert_eq!(turn_type(&arc(20.0, PI / 2.0, false, 30), &p), Turn::Right);
        // y = -10 sin: heading right and up as seen (image y is down), bending down first
        // (clockwise: right) and up again later (left).
        let sig: Vec<(f64, f64)> = (0..60)
            .map(|i| {
                let x = i as f64;
                (x, -10.0 * (x / 60.0 * 2.0 * PI).sin())
            })
            .collect();
        assert_eq!(turn_type(&pts(&sig), &p), Turn::SigmoidRightLeft);
        let mirrored: Vec<(f64, f64)> = sig.iter().map(|&(x, y)| (x, -y)).collect();
        assert_eq!(turn_type(&pts(&mirrored), &p), Turn::SigmoidLeftRight);
    }

    #[test]
    fn arc_angle_of_three_point_circle() {
        let a = arc_angle(&arc(20.0, PI / 2.0, true, 31)).unwrap();
        assert!((a - PI / 2.0).abs() < 1e-9, "{a}");
        let a = arc_angle(&arc(20.0, 1.5 * PI, false, 31)).unwrap();
        assert!((a + 1.5 * PI).abs() < 1e-9, "{a}");
        assert!(circle_through((0.0, 0.0), (1.0, 1.0), (2.0, 2.0)).is_none());
    }

    #[test]
    fn polygon_keeps_the_corner() {
        let l = pts(&[
            (0.0, 0.0),
            (5.0, 0.0),
            (10.0, 0.0),
            (10.0, 5.0),
            (10.0, 10.0),
        ]);
        assert_eq!(polygon(&l, 1.0), vec![0, 2, 4]);
    }

    proptest! {
        #[test]
        fn straight_noisy_lines_are_lines(
            angle in 0.0f64..std::f64::consts::TAU, len in 10.0f64..60.0,
            noise in proptest::collection::vec(-0.3f64..0.3, 20),
        ) {
            let (c, s) = (angle.cos(), angle.sin());
            let xy: Vec<(f64, f64)> = noise.iter().enumerate().map(|(i, n)| {
                let u = len * i as f64 / 19.0;
                let v = if i == 0 || i == 19 { 0.0 } else { *n };
                (u * c - v * s, u * s + v * c)
            }).collect();
            prop_assert_eq!(turn_type(&pts(&xy), &StrokeParams::default()), Turn::Line);
        }

        #[test]
        fn arcs_turn_the_right_way(r in 15.0f64..40.0, sweep in 1.2f64..4.5, left: bool) {
            let t = turn_type(&arc(r, sweep, left, 40), &StrokeParams::default());
            prop_assert_eq!(t, if left { Turn::Left } else { Turn::Right });
            let a = arc_angle(&arc(r, sweep, left, 41)).unwrap();
            prop_assert!((a.abs() - sweep).abs() < 1e-6 && (a > 0.0) == left);
        }
    }
}
