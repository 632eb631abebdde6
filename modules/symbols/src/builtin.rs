//! The built-in template set: the letters of the tactile command language and the $1 shapes.
//!
//! Every template is generated from a polyline or arc description below (y grows downwards, as
//! on the sensor; the x-height band is `0 <= y <= 1`, ascenders reach `y = -1`, descenders
//! `y = 2`). Each shape gets three variants (as drawn, slanted, narrow) so one template per
//! class does not have to cover every writer. Letters are single strokes in the spirit of the
//! JMerlin/Graffiti stroke alphabet (Fig. 4.8 of the thesis is missing from the seed text, so
//! these shapes are this project's design):
//!
//! * the command letters of the DFA's SIGMA (section 4.4): a c d e f g h i k l m o p q r s t u z
//!   (t as in Graffiti: the bar left to right, then down),
//!   with `l` written as an L (down, then right) so it differs from `i` (a plain down stroke),
//!   and `o` drawn counter-clockwise from the top;
//! * `at` (@), `ampersand` (&) and `slash` (/), the other SIGMA symbols;
//! * the 16 gestures of the $1 data set plus `zig_zag`; `circle` is the clockwise loop, so it
//!   stays apart from the counter-clockwise `o`.
//!
//! They are meant to be matched orientation-sensitively ([`crate::Options::SENSITIVE`]); a user
//! who writes differently records their own templates (`mca strokes record`).

use crate::geometry::{Gesture, Point};
use crate::recognizer::TemplateSet;

/// Class names of the built-in set, in the order they are defined here.
pub const CLASSES: &[&str] = &[
    "a",
    "c",
    "d",
    "e",
    "f",
    "g",
    "h",
    "i",
    "k",
    "l",
    "m",
    "o",
    "p",
    "q",
    "r",
    "s",
    "t",
    "u",
    "z",
    "at",
    "ampersand",
    "slash",
    "arrow",
    "caret",
    "check",
    "circle",
    "delete_mark",
    "left_curly_brace",
    "left_sq_bracket",
    "pigtail",
    "question_mark",
    "rectangle",
    "right_curly_brace",
    "right_sq_bracket",
    "star",
    "triangle",
    "v",
    "x",
    "zig_zag",
];

/// Points along an elliptic arc; angles in degrees, increasing clockwise on the sensor
/// (0 = right, 90 = down), so a decreasing range runs counter-clockwise.
fn arc(cx: f64, cy: f64, r: f64, from: f64, to: f64) -> Vec<(f64, f64)> {
    let steps = (((to - from).abs() / 10.0).ceil() as usize).max(2);
    (0..=steps)
        .map(|i| {
            let a = (from + (to - from) * i as f64 / steps as f64).to_radians();
            (cx + r * a.cos(), cy + r * a.sin())
        })
        .collect()
}

fn join(parts: &[Vec<(f64, f64)>]) -> Vec<(f64, f64)> {
    parts.iter().flatten().copied().collect()
}

fn line(pts: &[(f64, f64)]) -> Vec<(f64, f64)> {
    pts.to_vec()
}

/// The polyline of one built-in class.
fn shape(class: &str) -> Option<Vec<(f64, f64)>> {
    let bowl = || arc(0.5, 0.5, 0.4, -30.0, -360.0);
    Some(match class {
        "a" => join(&[bowl(), line(&[(0.9, 1.0)])]),
        "c" => arc(0.5, 0.5, 0.5, -45.0, -315.0),
        "d" => join(&[bowl(), line(&[(0.9, -1.0), (0.9, 1.0)])]),
        "e" => join(&[line(&[(0.1, 0.5)]), arc(0.5, 0.5, 0.4, 0.0, -315.0)]),
        "f" => join(&[arc(0.6, -0.6, 0.3, -30.0, -180.0), line(&[(0.3, 1.0)])]),
        "g" => join(&[bowl(), line(&[(0.9, 1.6)]), arc(0.5, 1.6, 0.4, 0.0, 160.0)]),
        "h" => join(&[
            line(&[(0.0, -1.0), (0.0, 1.0), (0.0, 0.5)]),
            arc(0.45, 0.5, 0.45, 180.0, 360.0),
            line(&[(0.9, 1.0)]),
        ]),
        "i" => line(&[(0.5, 0.0), (0.5, 1.0)]),
        "k" => line(&[
            (0.0, -1.0),
            (0.0, 1.0),
            (0.0, 0.5),
            (0.8, -0.1),
            (0.05, 0.5),
            (0.9, 1.0),
        ]),
        "l" => line(&[(0.0, -1.0), (0.0, 1.0), (0.8, 1.0)]),
        "m" => join(&[
            line(&[(0.0, 0.0), (0.0, 1.0), (0.0, 0.45)]),
            arc(0.25, 0.45, 0.25, 180.0, 360.0),
            line(&[(0.5, 1.0), (0.5, 0.45)]),
            arc(0.75, 0.45, 0.25, 180.0, 360.0),
            line(&[(1.0, 1.0)]),
        ]),
        "o" => arc(0.5, 0.5, 0.5, -90.0, -450.0),
        "p" => join(&[
            line(&[(0.0, 0.0), (0.0, 2.0), (0.0, 0.3)]),
            arc(0.45, 0.5, 0.45, 200.0, 520.0),
        ]),
        "q" => join(&[bowl(), line(&[(0.9, 2.0), (1.15, 1.75)])]),
        "r" => join(&[
            line(&[(0.0, 0.0), (0.0, 1.0), (0.0, 0.4)]),
            arc(0.4, 0.4, 0.4, 180.0, 300.0),
        ]),
        "s" => join(&[
            arc(0.5, 0.25, 0.3, -20.0, -270.0),
            arc(0.5, 0.75, 0.3, -90.0, 160.0),
        ]),
        // Graffiti's t: the bar from the left, then down from its right end (one stroke).
        "t" => line(&[(0.0, -0.6), (1.0, -0.6), (1.0, 1.0)]),
        "u" => join(&[
            line(&[(0.0, 0.0)]),
            arc(0.45, 0.55, 0.45, 180.0, 0.0),
            line(&[(0.9, 0.0), (0.9, 1.0)]),
        ]),
        "z" => line(&[(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)]),
        "at" => join(&[
            arc(0.5, 0.5, 0.25, -30.0, -360.0),
            line(&[(0.75, 0.75)]),
            arc(0.5, 0.5, 0.55, 45.0, -270.0),
        ]),
        "ampersand" => line(&[
            (1.0, 1.0),
            (0.3, 0.3),
            (0.3, 0.0),
            (0.5, -0.1),
            (0.65, 0.05),
            (0.5, 0.3),
            (0.0, 0.7),
            (0.1, 1.0),
            (0.5, 1.0),
            (0.9, 0.6),
        ]),
        "slash" => line(&[(1.0, 0.0), (0.0, 1.0)]),
        "arrow" => line(&[
            (0.0, 1.0),
            (0.9, 0.1),
            (0.45, 0.12),
            (1.0, 0.0),
            (0.98, 0.6),
        ]),
        "caret" => line(&[(0.0, 1.0), (0.5, 0.0), (1.0, 1.0)]),
        "check" => line(&[(0.0, 0.5), (0.4, 0.9), (1.0, 0.0)]),
        "circle" => arc(0.5, 0.5, 0.5, -90.0, 270.0),
        "delete_mark" => line(&[(0.0, 0.0), (1.0, 1.0), (0.0, 1.0), (1.0, 0.0)]),
        "left_curly_brace" => line(&[
            (0.9, 0.0),
            (0.5, 0.05),
            (0.45, 0.4),
            (0.1, 0.5),
            (0.45, 0.6),
            (0.5, 0.95),
            (0.9, 1.0),
        ]),
        "left_sq_bracket" => line(&[(0.4, 0.0), (0.0, 0.0), (0.0, 1.0), (0.4, 1.0)]),
        "pigtail" => line(&[
            (0.0, 1.0),
            (0.5, 0.85),
            (0.8, 0.5),
            (0.75, 0.2),
            (0.6, 0.25),
            (0.4, 0.6),
            (0.45, 0.9),
            (0.7, 0.95),
            (1.0, 0.8),
        ]),
        "question_mark" => line(&[
            (0.1, 0.4),
            (0.3, 0.1),
            (0.6, 0.0),
            (0.85, 0.1),
            (0.8, 0.35),
            (0.5, 0.55),
            (0.45, 0.75),
            (0.5, 1.0),
        ]),
        "rectangle" => line(&[(0.0, 0.0), (0.0, 1.0), (1.0, 1.0), (1.0, 0.0), (0.0, 0.0)]),
        "right_curly_brace" => line(&[
            (0.1, 0.0),
            (0.5, 0.05),
            (0.55, 0.4),
            (0.9, 0.5),
            (0.55, 0.6),
            (0.5, 0.95),
            (0.1, 1.0),
        ]),
        "right_sq_bracket" => line(&[(0.0, 0.0), (0.4, 0.0), (0.4, 1.0), (0.0, 1.0)]),
        "star" => line(&[
            (0.2, 1.0),
            (0.5, 0.0),
            (0.8, 1.0),
            (0.0, 0.38),
            (1.0, 0.38),
            (0.2, 1.0),
        ]),
        "triangle" => line(&[(0.5, 0.0), (0.0, 1.0), (1.0, 1.0), (0.5, 0.0)]),
        "v" => line(&[(0.0, 0.0), (0.5, 1.0), (1.0, 0.0)]),
        "x" => line(&[(0.0, 0.0), (1.0, 1.0), (1.0, 0.0), (0.0, 1.0)]),
        "zig_zag" => line(&[
            (0.0, 0.5),
            (0.2, 0.0),
            (0.4, 1.0),
            (0.6, 0.0),
            (0.8, 1.0),
            (1.0, 0.5),
        ]),
        _ => return None,
    })
}

/// A polyline as a one-stroke gesture in sensor-like units (100 per x-height, 10 ms a point).
fn to_gesture(pts: &[(f64, f64)], shear: f64, x_scale: f64) -> Gesture {
    vec![
        pts.iter()
            .enumerate()
            .map(|(i, &(x, y))| Point {
                x: 100.0 * (x * x_scale - shear * y),
                y: 100.0 * y,
                t_ms: 10.0 * i as f64,
                pressure: None,
            })
            .collect(),
    ]
}

/// The gesture of one built-in class as drawn (no variant); `None` for an unknown class.
pub fn gesture(class: &str) -> Option<Gesture> {
    shape(class).map(|p| to_gesture(&p, 0.0, 1.0))
}

/// Every built-in template: each class as drawn, slanted forward and narrowed.
pub fn templates() -> TemplateSet {
    let mut pairs = Vec::new();
    for class in CLASSES {
        if let Some(p) = shape(class) {
            pairs.push((*class, to_gesture(&p, 0.0, 1.0)));
            pairs.push((*class, to_gesture(&p, 0.2, 1.0)));
            pairs.push((*class, to_gesture(&p, 0.0, 0.7)));
        }
    }
    TemplateSet::from_pairs(pairs)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{self, V2};
    use crate::recognizer::{Algorithm, Options, build};
    use rand::{Rng, SeedableRng};

    #[test]
    fn every_class_has_a_shape() {
        for c in CLASSES {
            assert!(shape(c).is_some(), "{c}");
        }
        assert_eq!(templates().classes().len(), CLASSES.len());
    }

    /// Each class drawn with jitter, slant, scale and offset must come back as itself: the
    /// built-in alphabet has no two classes so alike that small writing variation swaps them.
    #[test]
    fn perturbed_builtin_shapes_are_recognised() {
        let set = templates();
        let r = build(Algorithm::Protractor, &set, Options::SENSITIVE);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut wrong = Vec::new();
        let trials = 20;
        for class in CLASSES {
            let pts = shape(class).unwrap_or_default();
            for _ in 0..trials {
                let shear = rng.random_range(-0.15..0.25);
                let xs = rng.random_range(0.75..1.2);
                let scale = rng.random_range(0.3..3.0);
                let (ox, oy) = (rng.random_range(-50.0..50.0), rng.random_range(-50.0..50.0));
                let mut g = to_gesture(&pts, shear, xs);
                // Sampling every 2 % of the x-height plus jitter of 1 %, about what a
                // tracked finger gives after the module's minimum-movement filter.
                let path: Vec<V2> = g[0].iter().map(|p| V2::new(p.x, p.y)).collect();
                let n = (geometry::path_length(&path) / 2.0) as usize + 2;
                let dense = geometry::resample(&path, n).unwrap_or_default();
                g[0] = dense
                    .into_iter()
                    .map(|p| {
                        let jx = p.x + rng.random_range(-1.0..1.0);
                        let jy = p.y + rng.random_range(-1.0..1.0);
                        Point::xy(ox + scale * jx, oy + scale * jy)
                    })
                    .collect();
                match r.classify(&g) {
                    Ok(m) if set.classes()[m.class_id] == *class => {}
                    Ok(m) => wrong.push(format!("{class} -> {}", set.classes()[m.class_id])),
                    Err(e) => wrong.push(format!("{class}: {e}")),
                }
            }
        }
        let total = CLASSES.len() * trials;
        let rate = 1.0 - wrong.len() as f64 / total as f64;
        println!(
            "built-in self-test: {:.3} of {total} perturbed shapes recognised",
            rate
        );
        assert!(rate >= 0.97, "rate {rate}: {wrong:?}");
    }
}
