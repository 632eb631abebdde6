//! The $P point-cloud recogniser (Vatavu, Anthony, Wobbrock, ICMI 2012).
//!
//! Strokes are resampled together to `n` points (interpolating only inside a stroke), scaled
//! uniformly and centred; the order and direction of strokes is then forgotten. Two clouds are
//! compared by a greedy one-to-one matching started at `n^0.5` points, each match weighted by
//! how early it was made. This is what handles multi-stroke symbols entered in any order.

use crate::geometry::{self, Gesture, V2};
use crate::recognizer::{ClassifyError, Match, Recognizer, TemplateSet};

/// Points per cloud, the $P value.
pub const DEFAULT_POINTS: usize = 32;

/// The $P recogniser over a [`TemplateSet`].
#[derive(Debug, Clone)]
pub struct PointCloud {
    classes: Vec<String>,
    templates: Vec<(usize, Vec<V2>)>,
    n: usize,
}

impl PointCloud {
    pub fn new(set: &TemplateSet) -> PointCloud {
        PointCloud::with_points(set, DEFAULT_POINTS)
    }

    pub fn with_points(set: &TemplateSet, n: usize) -> PointCloud {
        let n = n.max(4);
        let templates = set
            .templates()
            .iter()
            .filter_map(|(c, g)| normalize(g, n).ok().map(|s| (*c, s)))
            .collect();
        PointCloud {
            classes: set.classes().to_vec(),
            templates,
            n,
        }
    }
}

/// Resamples all strokes to `n` points in total, then scales and centres.
fn normalize(g: &Gesture, n: usize) -> Result<Vec<V2>, ClassifyError> {
    let strokes: Vec<Vec<V2>> = g
        .iter()
        .map(|s| {
            s.iter()
                .filter(|p| p.x.is_finite() && p.y.is_finite())
                .map(|p| V2::new(p.x, p.y))
                .collect::<Vec<_>>()
        })
        .filter(|s| !s.is_empty())
        .collect();
    let count: usize = strokes.iter().map(Vec::len).sum();
    if count < 2 {
        return Err(ClassifyError::TooFewPoints {
            points: count,
            min: 2,
        });
    }
    let total: f64 = strokes.iter().map(|s| geometry::path_length(s)).sum();
    if total <= f64::EPSILON {
        return Err(ClassifyError::NoExtent);
    }
    let interval = total / (n - 1) as f64;
    let mut out = Vec::with_capacity(n);
    let mut acc = 0.0;
    for s in &strokes {
        let mut prev = s[0];
        if out.is_empty() {
            out.push(prev);
        }
        let mut i = 1;
        while i < s.len() && out.len() < n {
            let cur = s[i];
            let d = prev.dist(cur);
            if d > 0.0 && acc + d >= interval {
                let f = (interval - acc) / d;
                let q = V2::new(prev.x + f * (cur.x - prev.x), prev.y + f * (cur.y - prev.y));
                out.push(q);
                prev = q;
                acc = 0.0;
            } else {
                acc += d;
                prev = cur;
                i += 1;
            }
        }
    }
    let last = strokes
        .last()
        .and_then(|s| s.last().copied())
        .ok_or(ClassifyError::NoExtent)?;
    while out.len() < n {
        out.push(last);
    }
    geometry::scale_uniform(&mut out);
    geometry::translate_to_origin(&mut out);
    Ok(out)
}

/// Greedy cloud distance from `a` to `b` starting at `start`, abandoned once above `bound`.
fn cloud_distance(a: &[V2], b: &[V2], start: usize, bound: f64, matched: &mut [bool]) -> f64 {
    let n = a.len();
    matched.iter_mut().for_each(|m| *m = false);
    let mut sum = 0.0;
    let mut i = start;
    for k in 0..n {
        let mut min = f64::INFINITY;
        let mut index = 0;
        for (j, q) in b.iter().enumerate() {
            if !matched[j] {
                // Squared distances find the nearest point; one root per match below.
                let d = a[i].dist2(*q);
                if d < min {
                    min = d;
                    index = j;
                }
            }
        }
        matched[index] = true;
        let weight = 1.0 - k as f64 / n as f64;
        sum += weight * min.sqrt();
        if sum >= bound {
            return sum;
        }
        i = (i + 1) % n;
    }
    sum
}

fn greedy_match(a: &[V2], b: &[V2], bound: f64, matched: &mut [bool]) -> f64 {
    let n = a.len();
    let step = ((n as f64).sqrt().floor() as usize).max(1);
    let mut best = bound;
    for start in (0..n).step_by(step) {
        best = best.min(cloud_distance(a, b, start, best, matched));
        best = best.min(cloud_distance(b, a, start, best, matched));
    }
    best
}

impl Recognizer for PointCloud {
    fn name(&self) -> &'static str {
        "pcloud"
    }

    fn classes(&self) -> &[String] {
        &self.classes
    }

    fn classify(&self, gesture: &Gesture) -> Result<Match, ClassifyError> {
        if self.templates.is_empty() {
            return Err(ClassifyError::NoTemplates);
        }
        let c = normalize(gesture, self.n)?;
        let mut matched = vec![false; self.n];
        let mut best = (f64::INFINITY, 0usize);
        for (class, t) in &self.templates {
            let d = greedy_match(&c, t, best.0, &mut matched);
            if d < best.0 {
                best = (d, *class);
            }
        }
        // The weights sum to about n/2, so d / (n/2) is a mean distance in unit-box units.
        let mean = best.0 / (self.n as f64 / 2.0);
        Ok(Match {
            class_id: best.1,
            score: (1.0 - mean).clamp(0.0, 1.0),
            distance: best.0,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Point;

    fn g(strokes: &[&[(f64, f64)]]) -> Gesture {
        strokes
            .iter()
            .map(|s| s.iter().map(|&(x, y)| Point::xy(x, y)).collect())
            .collect()
    }

    #[test]
    fn stroke_order_and_direction_do_not_matter() {
        let set = TemplateSet::from_pairs([
            (
                "x",
                g(&[&[(0.0, 0.0), (1.0, 1.0)], &[(1.0, 0.0), (0.0, 1.0)]]),
            ),
            (
                "t",
                g(&[&[(0.0, 0.0), (1.0, 0.0)], &[(0.5, 0.0), (0.5, 1.0)]]),
            ),
        ]);
        let r = PointCloud::new(&set);
        let reversed = g(&[&[(0.0, 1.0), (1.0, 0.0)], &[(1.0, 1.0), (0.0, 0.0)]]);
        let m = r.classify(&reversed).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(r.classes()[m.class_id], "x");
        assert!(m.score > 0.9, "{m:?}");
        let t = g(&[&[(5.0, 0.0), (5.0, 10.0)], &[(0.0, 0.0), (10.0, 0.0)]]);
        let m = r.classify(&t).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(r.classes()[m.class_id], "t");
    }

    #[test]
    fn normalize_gives_n_points_and_keeps_strokes_apart() {
        let two = g(&[&[(0.0, 0.0), (1.0, 0.0)], &[(0.0, 1.0), (1.0, 1.0)]]);
        let pts = normalize(&two, 32).unwrap_or_default();
        assert_eq!(pts.len(), 32);
        // No point lies on the pen-up jump between the strokes (y = 0.5 after centring: 0).
        assert!(
            pts.iter().all(|p| (p.y.abs() - 0.5).abs() < 1e-9),
            "{pts:?}"
        );
    }

    #[test]
    fn taps_are_errors() {
        let r = PointCloud::new(&TemplateSet::from_pairs([(
            "l",
            g(&[&[(0.0, 0.0), (0.0, 1.0)]]),
        )]));
        assert_eq!(
            r.classify(&g(&[&[(2.0, 2.0)], &[(2.0, 2.0)]])),
            Err(ClassifyError::NoExtent)
        );
    }
}
