//! Input types (points, strokes, gestures) and the shared normalisation steps of the matchers.

/// One sample of a pen or finger: position in sensor units, time in ms, optional pressure.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Point {
    pub x: f64,
    pub y: f64,
    /// Time stamp in milliseconds (any origin; only differences matter).
    pub t_ms: f64,
    /// Contact pressure when the sensor measures it.
    pub pressure: Option<f64>,
}

impl Point {
    /// A point without time or pressure (templates drawn from polylines).
    pub fn xy(x: f64, y: f64) -> Point {
        Point {
            x,
            y,
            t_ms: 0.0,
            pressure: None,
        }
    }
}

/// The points of one continuous contact, in time order.
pub type Stroke = Vec<Point>;

/// One symbol: every stroke entered before the contact stayed lifted long enough.
pub type Gesture = Vec<Stroke>;

/// A plain 2-D vector for the normalised shapes the matchers compare.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct V2 {
    pub x: f64,
    pub y: f64,
}

impl V2 {
    pub fn new(x: f64, y: f64) -> V2 {
        V2 { x, y }
    }
    pub fn dist(self, o: V2) -> f64 {
        (self.x - o.x).hypot(self.y - o.y)
    }
    pub fn dist2(self, o: V2) -> f64 {
        let (dx, dy) = (self.x - o.x, self.y - o.y);
        dx * dx + dy * dy
    }
}

/// The number of points of a gesture, over all strokes.
pub fn point_count(g: &Gesture) -> usize {
    g.iter().map(Vec::len).sum()
}

/// Every stroke joined in time order into one path, as $1-style matchers see multi-stroke input
/// (so a multi-stroke symbol matches a template drawn in the same stroke order).
pub fn concatenate(g: &Gesture) -> Vec<V2> {
    g.iter()
        .flatten()
        .filter(|p| p.x.is_finite() && p.y.is_finite())
        .map(|p| V2::new(p.x, p.y))
        .collect()
}

/// Length of a polyline.
pub fn path_length(pts: &[V2]) -> f64 {
    pts.windows(2).map(|w| w[0].dist(w[1])).sum()
}

/// Resamples a polyline to `n` points equally spaced along its length (the $1 step 1).
/// Returns `None` for an empty path; a path of zero length yields `n` copies of its point.
pub fn resample(pts: &[V2], n: usize) -> Option<Vec<V2>> {
    let first = *pts.first()?;
    let n = n.max(2);
    let total = path_length(pts);
    if total <= f64::EPSILON {
        return Some(vec![first; n]);
    }
    let interval = total / (n - 1) as f64;
    let mut out = Vec::with_capacity(n);
    out.push(first);
    let mut acc = 0.0;
    let mut prev = first;
    let mut i = 1;
    while i < pts.len() && out.len() < n {
        let cur = pts[i];
        let d = prev.dist(cur);
        if d > 0.0 && acc + d >= interval {
            let f = (interval - acc) / d;
            let q = V2::new(prev.x + f * (cur.x - prev.x), prev.y + f * (cur.y - prev.y));
            out.push(q);
            // The new point starts the next interval; `cur` is visited again from there.
            prev = q;
            acc = 0.0;
        } else {
            acc += d;
            prev = cur;
            i += 1;
        }
    }
    // Rounding can leave the last point out.
    let last = *pts.last()?;
    while out.len() < n {
        out.push(last);
    }
    Some(out)
}

/// The mean of the points.
pub fn centroid(pts: &[V2]) -> V2 {
    let n = pts.len().max(1) as f64;
    let (sx, sy) = pts.iter().fold((0.0, 0.0), |(a, b), p| (a + p.x, b + p.y));
    V2::new(sx / n, sy / n)
}

/// Moves the centroid to the origin.
pub fn translate_to_origin(pts: &mut [V2]) {
    let c = centroid(pts);
    for p in pts.iter_mut() {
        p.x -= c.x;
        p.y -= c.y;
    }
}

/// Rotates about the origin by `angle` radians.
pub fn rotate(pts: &mut [V2], angle: f64) {
    let (s, c) = angle.sin_cos();
    for p in pts.iter_mut() {
        let (x, y) = (p.x, p.y);
        p.x = x * c - y * s;
        p.y = x * s + y * c;
    }
}

/// Width and height of the bounding box.
pub fn extent(pts: &[V2]) -> (f64, f64) {
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for p in pts {
        x0 = x0.min(p.x);
        y0 = y0.min(p.y);
        x1 = x1.max(p.x);
        y1 = y1.max(p.y);
    }
    if pts.is_empty() {
        (0.0, 0.0)
    } else {
        (x1 - x0, y1 - y0)
    }
}

/// Scales uniformly so that the larger side of the bounding box is 1. Uniform scaling keeps
/// lines (i, slash) and flat shapes apart from their stretched relatives, which the
/// non-uniform scaling of the original $1 cannot.
pub fn scale_uniform(pts: &mut [V2]) {
    let (w, h) = extent(pts);
    let s = w.max(h);
    if s > f64::EPSILON {
        for p in pts.iter_mut() {
            p.x /= s;
            p.y /= s;
        }
    }
}

/// Scales each axis to length 1 ($1 step 3), unless the shape is thinner than `one_d_ratio`
/// (short side over long side): then uniformly, so a line stays a line.
pub fn scale_to_square(pts: &mut [V2], one_d_ratio: f64) {
    let (w, h) = extent(pts);
    let long = w.max(h);
    if long <= f64::EPSILON {
        return;
    }
    if w.min(h) / long < one_d_ratio {
        scale_uniform(pts);
        return;
    }
    for p in pts.iter_mut() {
        p.x /= w;
        p.y /= h;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn resample_spaces_points_evenly() {
        let line = [V2::new(0.0, 0.0), V2::new(10.0, 0.0)];
        let r = resample(&line, 11).unwrap_or_default();
        assert_eq!(r.len(), 11);
        for (i, p) in r.iter().enumerate() {
            assert!((p.x - i as f64).abs() < 1e-9, "{i}: {p:?}");
        }
    }

    #[test]
    fn resample_of_a_dot_repeats_it() {
        let r = resample(&[V2::new(3.0, 4.0)], 5).unwrap_or_default();
        assert_eq!(r, vec![V2::new(3.0, 4.0); 5]);
        assert!(resample(&[], 5).is_none());
    }

    proptest! {
        #[test]
        fn resample_gives_n_points_on_the_path_ends(
            pts in prop::collection::vec((-1e3f64..1e3, -1e3f64..1e3), 1..60),
            n in 2usize..128,
        ) {
            let pts: Vec<V2> = pts.into_iter().map(|(x, y)| V2::new(x, y)).collect();
            let r = resample(&pts, n).unwrap_or_default();
            prop_assert_eq!(r.len(), n);
            prop_assert!(r[0].dist(pts[0]) < 1e-9);
            let last = pts[pts.len() - 1];
            prop_assert!(r[n - 1].dist(last) < 1e-6 * (1.0 + path_length(&pts)));
            // Equal spacing along the path means the resampled path is never longer.
            prop_assert!(path_length(&r) <= path_length(&pts) + 1e-6);
        }
    }
}
