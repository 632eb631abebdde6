//! A $1-family unistroke matcher with Protractor's closed-form rotation.
//!
//! Preprocessing follows $1 (Wobbrock et al., UIST 2007): resample the path to `n` equidistant
//! points, translate the centroid to the origin, optionally rotate the indicative angle to 0.
//! Instead of $1's golden-section search over rotations, the best rotation within
//! `±max_rotation` is found in closed form as in Protractor (Y. Li, CHI 2010): with both shapes
//! as unit vectors, the cosine similarity after rotating by `θ` is `a cos θ + b sin θ`, which
//! has a single maximum on the circle, so clamping its unconstrained optimum `atan2(b, a)` to
//! the allowed interval is exact. Normalising to a unit vector scales uniformly, so lines and
//! flat shapes keep their aspect ratio.
//!
//! With [`Options::stretch`] (the $1 data set's setting, [`Options::INVARIANT`]) shapes are
//! instead scaled to the unit square as in $1 and scored by $1's mean point distance at the
//! closed-form rotation (the rotation maximising the dot product also minimises the summed
//! squared distance). Measured on `../shared/data/dollar1` this beats cosine scoring by about
//! 0.5 points user-dependent and 1 point user-independent (docs/mca-symbols.md).
//!
//! Multi-stroke input is joined into one path in time order: it matches templates entered in
//! the same stroke order and direction (use [`crate::pcloud`] when order varies).

use crate::geometry::{self, Gesture, V2};
use crate::recognizer::{ClassifyError, Match, ONE_D_RATIO, Options, Recognizer, TemplateSet};

/// Fewest raw points a gesture must have.
pub const MIN_POINTS: usize = 2;

/// A preprocessed template or candidate: `n` points as one unit vector (x0, y0, x1, y1, ...).
#[derive(Debug, Clone)]
struct Shape {
    v: Vec<f64>,
}

/// The Protractor recogniser over a [`TemplateSet`].
#[derive(Debug, Clone)]
pub struct Protractor {
    classes: Vec<String>,
    templates: Vec<(usize, Shape)>,
    options: Options,
    n: usize,
}

impl Protractor {
    /// Preprocesses every template; templates without extent (taps) are left out.
    pub fn new(set: &TemplateSet, options: Options) -> Protractor {
        let n = options.points.max(4);
        let templates = set
            .templates()
            .iter()
            .filter_map(|(c, g)| preprocess(g, options, n).ok().map(|s| (*c, s)))
            .collect();
        Protractor {
            classes: set.classes().to_vec(),
            templates,
            options,
            n,
        }
    }

    /// Number of usable templates.
    pub fn template_count(&self) -> usize {
        self.templates.len()
    }
}

fn preprocess(g: &Gesture, options: Options, n: usize) -> Result<Shape, ClassifyError> {
    let raw = geometry::concatenate(g);
    if raw.len() < MIN_POINTS {
        return Err(ClassifyError::TooFewPoints {
            points: raw.len(),
            min: MIN_POINTS,
        });
    }
    if geometry::path_length(&raw) <= f64::EPSILON {
        return Err(ClassifyError::NoExtent);
    }
    let mut pts = geometry::resample(&raw, n).ok_or(ClassifyError::NoExtent)?;
    geometry::translate_to_origin(&mut pts);
    if options.rotation_invariant {
        let p0 = pts[0];
        geometry::rotate(&mut pts, -p0.y.atan2(p0.x));
    }
    if options.stretch {
        geometry::scale_to_square(&mut pts, ONE_D_RATIO);
        geometry::translate_to_origin(&mut pts);
        return Ok(raw_vector(&pts));
    }
    vectorize(&pts)
}

fn vectorize(pts: &[V2]) -> Result<Shape, ClassifyError> {
    let norm = pts
        .iter()
        .map(|p| p.x * p.x + p.y * p.y)
        .sum::<f64>()
        .sqrt();
    if norm <= f64::EPSILON {
        return Err(ClassifyError::NoExtent);
    }
    let mut v = Vec::with_capacity(pts.len() * 2);
    for p in pts {
        v.push(p.x / norm);
        v.push(p.y / norm);
    }
    Ok(Shape { v })
}

/// The points as they are (already in the unit square): distances then are $1's.
fn raw_vector(pts: &[V2]) -> Shape {
    Shape {
        v: pts.iter().flat_map(|p| [p.x, p.y]).collect(),
    }
}

/// The rotation within `±max_rot` that maximises `t . R(θ) c`, and that dot product.
fn best_rotation(t: &Shape, c: &Shape, max_rot: f64) -> (f64, f64) {
    let (mut a, mut b) = (0.0, 0.0);
    for (tp, cp) in t.v.chunks_exact(2).zip(c.v.chunks_exact(2)) {
        a += tp[0] * cp[0] + tp[1] * cp[1];
        b += tp[1] * cp[0] - tp[0] * cp[1];
    }
    let best = b.atan2(a);
    if best.abs() <= max_rot {
        return (best, a.hypot(b));
    }
    let at = |th: f64| a * th.cos() + b * th.sin();
    if at(max_rot) >= at(-max_rot) {
        (max_rot, at(max_rot))
    } else {
        (-max_rot, at(-max_rot))
    }
}

/// Best cosine similarity of `c` rotated by at most `max_rot` onto `t`.
fn similarity(t: &Shape, c: &Shape, max_rot: f64) -> f64 {
    best_rotation(t, c, max_rot).1
}

/// $1's path distance: the mean Euclidean distance of corresponding points after rotating
/// `c` by `theta`. Unlike the squared distance it does not let one stray point dominate.
fn path_distance(t: &Shape, c: &Shape, theta: f64) -> f64 {
    let (s, co) = theta.sin_cos();
    let n = (t.v.len() / 2).max(1) as f64;
    t.v.chunks_exact(2)
        .zip(c.v.chunks_exact(2))
        .map(|(tp, cp)| {
            let (x, y) = (cp[0] * co - cp[1] * s, cp[0] * s + cp[1] * co);
            (tp[0] - x).hypot(tp[1] - y)
        })
        .sum::<f64>()
        / n
}

impl Recognizer for Protractor {
    fn name(&self) -> &'static str {
        "protractor"
    }

    fn classes(&self) -> &[String] {
        &self.classes
    }

    fn classify(&self, gesture: &Gesture) -> Result<Match, ClassifyError> {
        if self.templates.is_empty() {
            return Err(ClassifyError::NoTemplates);
        }
        let c = preprocess(gesture, self.options, self.n)?;
        if self.options.stretch {
            return Ok(self.classify_dollar(&c));
        }
        let mut best = (f64::NEG_INFINITY, 0usize);
        for (class, t) in &self.templates {
            let s = similarity(t, &c, self.options.max_rotation);
            if s > best.0 {
                best = (s, *class);
            }
        }
        // Protractor: the cosine similarity and the angle between the two unit vectors.
        let cos = best.0.clamp(-1.0, 1.0);
        Ok(Match {
            class_id: best.1,
            score: cos.max(0.0),
            distance: cos.acos(),
        })
    }
}

impl Protractor {
    /// $1 scoring: the closed-form rotation, then $1's mean path distance at that rotation.
    fn classify_dollar(&self, c: &Shape) -> Match {
        let mut best = (f64::INFINITY, 0usize);
        for (class, t) in &self.templates {
            let (theta, _) = best_rotation(t, c, self.options.max_rotation);
            let d = path_distance(t, c, theta);
            if d < best.0 {
                best = (d, *class);
            }
        }
        Match {
            class_id: best.1,
            // $1's score: mean distance over half the diagonal of the unit square.
            score: (1.0 - best.0 / (0.5 * std::f64::consts::SQRT_2)).max(0.0),
            distance: best.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Point;

    fn stroke(pts: &[(f64, f64)]) -> Gesture {
        vec![pts.iter().map(|&(x, y)| Point::xy(x, y)).collect()]
    }

    fn set() -> TemplateSet {
        TemplateSet::from_pairs([
            ("v", stroke(&[(0.0, 0.0), (0.5, 1.0), (1.0, 0.0)])),
            ("caret", stroke(&[(0.0, 1.0), (0.5, 0.0), (1.0, 1.0)])),
            ("line", stroke(&[(0.0, 0.0), (0.0, 1.0)])),
            ("slash", stroke(&[(1.0, 0.0), (0.0, 1.0)])),
        ])
    }

    #[test]
    fn a_template_matches_itself_perfectly() {
        let r = Protractor::new(&set(), Options::SENSITIVE);
        let m = r.classify(&stroke(&[(0.0, 1.0), (0.5, 0.0), (1.0, 1.0)]));
        let m = m.unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(r.classes()[m.class_id], "caret");
        assert!((m.score - 1.0).abs() < 1e-9);
    }

    #[test]
    fn scale_and_translation_do_not_matter() {
        let r = Protractor::new(&set(), Options::SENSITIVE);
        let big = stroke(&[(100.0, 100.0), (150.0, 200.0), (200.0, 100.0)]);
        let m = r.classify(&big).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(r.classes()[m.class_id], "v");
    }

    #[test]
    fn orientation_separates_line_and_slash_when_sensitive() {
        let r = Protractor::new(&set(), Options::SENSITIVE);
        let m = r.classify(&stroke(&[(5.0, 0.0), (5.2, 10.0)]));
        assert_eq!(
            m.map(|m| r.classes()[m.class_id].clone()),
            Ok("line".to_string())
        );
        let m = r.classify(&stroke(&[(10.0, 0.0), (0.5, 10.0)]));
        assert_eq!(
            m.map(|m| r.classes()[m.class_id].clone()),
            Ok("slash".to_string())
        );
    }

    #[test]
    fn invariant_mode_accepts_any_rotation() {
        let r = Protractor::new(&set(), Options::INVARIANT);
        // A `v` turned by 100 degrees is still a `v` (first point, then the apex).
        let mut pts = vec![V2::new(0.0, 0.0), V2::new(0.5, 1.0), V2::new(1.0, 0.0)];
        geometry::rotate(&mut pts, 100f64.to_radians());
        let g = vec![pts.iter().map(|p| Point::xy(p.x, p.y)).collect()];
        let m = r.classify(&g).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(r.classes()[m.class_id], "v");
    }

    #[test]
    fn clamped_rotation_is_the_best_within_the_bound() {
        let r = Protractor::new(&set(), Options::SENSITIVE);
        let t = &r.templates[0].1;
        let mut pts = vec![V2::new(0.0, 0.0), V2::new(0.5, 1.0), V2::new(1.0, 0.0)];
        geometry::rotate(&mut pts, 1.0);
        let g = vec![pts.iter().map(|p| Point::xy(p.x, p.y)).collect()];
        let c = preprocess(&g, Options::SENSITIVE, 64).unwrap_or_else(|e| panic!("{e}"));
        let max = Options::SENSITIVE.max_rotation;
        let got = similarity(t, &c, max);
        // Brute force over the allowed interval.
        let mut brute = f64::NEG_INFINITY;
        for k in -300..=300 {
            let th = max * k as f64 / 300.0;
            let mut rotated: Vec<V2> = c.v.chunks_exact(2).map(|p| V2::new(p[0], p[1])).collect();
            geometry::rotate(&mut rotated, th);
            let s: f64 =
                t.v.chunks_exact(2)
                    .zip(&rotated)
                    .map(|(a, b)| a[0] * b.x + a[1] * b.y)
                    .sum();
            brute = brute.max(s);
        }
        assert!((got - brute).abs() < 1e-4, "{got} vs {brute}");
    }

    #[test]
    fn taps_and_empty_input_are_errors() {
        let r = Protractor::new(&set(), Options::SENSITIVE);
        assert_eq!(
            r.classify(&vec![]),
            Err(ClassifyError::TooFewPoints { points: 0, min: 2 })
        );
        assert_eq!(
            r.classify(&stroke(&[(1.0, 1.0), (1.0, 1.0)])),
            Err(ClassifyError::NoExtent)
        );
        let empty = Protractor::new(&TemplateSet::new(), Options::SENSITIVE);
        assert_eq!(
            empty.classify(&stroke(&[(0.0, 0.0), (1.0, 1.0)])),
            Err(ClassifyError::NoTemplates)
        );
    }
}
