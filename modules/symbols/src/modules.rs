//! The module adapter: `symbols.handwriting` wraps a [`Segmenter`] and a [`Recognizer`].
//!
//! sensor_in (one tracked contact per cycle):
//!
//! | element | meaning |
//! | --- | --- |
//! | `x`, `y` | contact position, any unit (sensor cells from the tracker) |
//! | `pressure` | contact pressure, carried into the points |
//! | `touching` | above `touch_threshold` while the contact is down; stale counts as lifted |
//!
//! sensor_out (held until the next gesture ends):
//!
//! | element | meaning |
//! | --- | --- |
//! | `class_id` | index of the class in the template set's sorted class list (`mca strokes classes` prints it); `-1` when the gesture was rejected (too few points, a tap, score below `min_score`) |
//! | `score` | similarity in [0, 1] of the best template (0 when rejected) |
//! | `seq` | counts ended gestures, recognised or rejected: a consumer sees a new symbol when it changes |
//! | `points` | points of the gesture |
//! | `strokes` | strokes of the gesture |

use std::path::Path;

use mca_core::{
    BuildError, Cycle, EdgeSpec, Interface, Module, ModuleDescriptor, ModuleError, ParamSet,
    ParamSpec, ParamValue, Registry, RegistryError, SenseIo,
};

use crate::recognizer::{Algorithm, Options, Recognizer, build};
use crate::segmenter::Segmenter;
use crate::{builtin, xml};

// Element indices of the edges, fixed by `interface()`.
const IN_X: usize = 0;
const IN_Y: usize = 1;
const IN_PRESSURE: usize = 2;
const IN_TOUCHING: usize = 3;
const OUT_CLASS: usize = 0;
const OUT_SCORE: usize = 1;
const OUT_SEQ: usize = 2;
const OUT_POINTS: usize = 3;
const OUT_STROKES: usize = 4;

/// Registers `symbols.handwriting`.
pub fn register(r: &mut Registry) -> Result<(), RegistryError> {
    r.register(ModuleDescriptor {
        type_name: "symbols.handwriting",
        doc: "collects a tracked contact into gestures and classifies them against templates",
        params: vec![
            ParamSpec::f64(
                "lift_ms",
                400.0,
                "lift time that ends a gesture (shorter lifts join strokes)",
            )
            .range(1.0, 60_000.0),
            ParamSpec::str(
                "templates",
                "",
                "directory of gesture XML templates; empty: the built-in alphabet",
            )
            .startup_only(),
            ParamSpec::str(
                "algorithm",
                "protractor",
                "protractor (stroke order matters) or pcloud (any order)",
            )
            .startup_only(),
            ParamSpec::str(
                "rotation",
                "sensitive",
                "sensitive (letters, +-20 deg) or invariant (as $1)",
            )
            .startup_only(),
            ParamSpec::f64(
                "min_score",
                0.0,
                "matches scoring below this are published as class -1",
            )
            .range(0.0, 1.0),
            ParamSpec::i64("min_points", 5, "gestures with fewer points are rejected")
                .range(2.0, 1e6),
            ParamSpec::f64(
                "min_move",
                0.0,
                "samples closer than this to the last kept point are dropped (jitter)",
            )
            .range(0.0, 1e6),
            ParamSpec::f64("touch_threshold", 0.5, "touching counts as down above this")
                .range(-1e9, 1e9),
        ],
        build: |p| Ok(Box::new(Handwriting::new(p)?)),
    })
}

/// The `symbols.handwriting` module.
pub struct Handwriting {
    recognizer: Box<dyn Recognizer>,
    segmenter: Segmenter,
    min_score: f64,
    min_points: usize,
    min_move: f64,
    touch_threshold: f64,
    last_kept: Option<(f64, f64)>,
    seq: u64,
}

impl Handwriting {
    fn new(p: &ParamSet) -> Result<Handwriting, BuildError> {
        let algorithm = Algorithm::parse(p.str("algorithm")?).ok_or_else(|| {
            BuildError::Invalid(format!(
                "algorithm '{}' is not protractor or pcloud",
                p.str("algorithm").unwrap_or("")
            ))
        })?;
        let options = match p.str("rotation")? {
            "sensitive" => Options::SENSITIVE,
            "invariant" => Options::INVARIANT,
            other => {
                return Err(BuildError::Invalid(format!(
                    "rotation '{other}' is not sensitive or invariant"
                )));
            }
        };
        let dir = p.str("templates")?;
        let set = if dir.is_empty() {
            builtin::templates()
        } else {
            let (set, bad) = xml::read_template_set(Path::new(dir))
                .map_err(|e| BuildError::Invalid(format!("templates '{dir}': {e}")))?;
            if let Some(e) = bad.first() {
                return Err(BuildError::Invalid(format!(
                    "{} bad template file(s), first: {e}",
                    bad.len()
                )));
            }
            if set.is_empty() {
                return Err(BuildError::Invalid(format!(
                    "templates '{dir}': no gesture files"
                )));
            }
            set
        };
        let mut m = Handwriting {
            recognizer: build(algorithm, &set, options),
            segmenter: Segmenter::new(400.0),
            min_score: 0.0,
            min_points: 5,
            min_move: 0.0,
            touch_threshold: 0.5,
            last_kept: None,
            seq: 0,
        };
        m.apply(p)?;
        Ok(m)
    }

    fn apply(&mut self, p: &ParamSet) -> Result<(), mca_core::ParamError> {
        self.segmenter.lift_ms = p.f64("lift_ms")?;
        self.min_score = p.f64("min_score")?;
        self.min_points = usize::try_from(p.i64("min_points")?).unwrap_or(2);
        self.min_move = p.f64("min_move")?;
        self.touch_threshold = p.f64("touch_threshold")?;
        Ok(())
    }

    /// The class names; `class_id` indexes this.
    pub fn classes(&self) -> &[String] {
        self.recognizer.classes()
    }
}

impl Module for Handwriting {
    fn passes(&self) -> mca_core::Passes {
        mca_core::Passes::Sense
    }

    fn interface(&self) -> Interface {
        Interface::new()
            .sensor_in(EdgeSpec::new(["x", "y", "pressure", "touching"]))
            .sensor_out(EdgeSpec::new([
                "class_id", "score", "seq", "points", "strokes",
            ]))
    }

    fn sense(&mut self, cycle: &Cycle, io: &mut SenseIo<'_>) -> Result<(), ModuleError> {
        let t_ms = cycle.now.as_secs_f64() * 1e3;
        let input = &io.sensor_in;
        let touching =
            !input.is_stale(IN_TOUCHING) && input.get(IN_TOUCHING) > self.touch_threshold;
        let (x, y) = (input.get(IN_X), input.get(IN_Y));
        if touching {
            // Drop jitter: a finger resting still must not grow the path.
            let near = self
                .last_kept
                .is_some_and(|(lx, ly)| (x - lx).hypot(y - ly) < self.min_move);
            if near && self.segmenter.pending_points() > 0 {
                return Ok(());
            }
            self.last_kept = Some((x, y));
        } else {
            self.last_kept = None;
        }
        let Some(g) = self
            .segmenter
            .push(t_ms, x, y, input.get(IN_PRESSURE), touching)
        else {
            return Ok(());
        };
        let points: usize = g.iter().map(Vec::len).sum();
        let (class, score) = if points < self.min_points {
            (-1.0, 0.0)
        } else {
            match self.recognizer.classify(&g) {
                Ok(m) if m.score >= self.min_score => (m.class_id as f64, m.score),
                _ => (-1.0, 0.0),
            }
        };
        self.seq += 1;
        let out = &mut io.sensor_out;
        out.set(OUT_CLASS, class);
        out.set(OUT_SCORE, score);
        out.set(OUT_SEQ, self.seq as f64);
        out.set(OUT_POINTS, points as f64);
        out.set(OUT_STROKES, g.len() as f64);
        Ok(())
    }

    fn param_changed(
        &mut self,
        _name: &str,
        _value: &ParamValue,
        params: &ParamSet,
    ) -> Result<(), ModuleError> {
        self.apply(params)
            .map_err(|e| ModuleError::failed(e.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mca_core::{EdgeIn, EdgeOut};
    use std::time::Duration;

    fn module(params: &[(&str, ParamValue)]) -> Box<dyn Module> {
        let mut r = Registry::new();
        register(&mut r).unwrap_or_else(|e| panic!("{e}"));
        let specs = r
            .get("symbols.handwriting")
            .map(|d| d.params.clone())
            .unwrap_or_default();
        let mut p = ParamSet::defaults(&specs);
        for (k, v) in params {
            p.set(k, v.clone()).unwrap_or_else(|e| panic!("{e}"));
        }
        r.build("symbols.handwriting", &p)
            .unwrap_or_else(|e| panic!("{e}"))
    }

    /// Plays samples (x, y, touching) at 1 ms cycles; returns sensor_out after every cycle
    /// where `seq` changed.
    fn play(m: &mut dyn Module, samples: &[(f64, f64, bool)]) -> Vec<Vec<f64>> {
        let mut out = vec![0.0; 5];
        let mut seen = Vec::new();
        let stale = [false; 4];
        let control = [0.0; 0];
        for (i, &(x, y, t)) in samples.iter().enumerate() {
            let input = [x, y, 0.7, if t { 1.0 } else { 0.0 }];
            let before = out[OUT_SEQ];
            let cycle = Cycle {
                count: i as u64,
                now: Duration::from_millis(i as u64),
                period: Duration::from_millis(1),
            };
            let mut io = SenseIo {
                sensor_in: EdgeIn::new(&input, &stale),
                control_in: EdgeIn::new(&control, &[]),
                sensor_out: EdgeOut::new(&mut out),
            };
            m.sense(&cycle, &mut io).unwrap_or_else(|e| panic!("{e}"));
            if out[OUT_SEQ] != before {
                seen.push(out.clone());
            }
        }
        seen
    }

    fn trace(class: &str, lift: usize) -> Vec<(f64, f64, bool)> {
        let g = builtin::gesture(class).unwrap_or_default();
        let path: Vec<crate::geometry::V2> = g[0]
            .iter()
            .map(|p| crate::geometry::V2::new(p.x / 20.0, p.y / 20.0))
            .collect();
        let pts = crate::geometry::resample(&path, 150).unwrap_or_default();
        let mut s: Vec<(f64, f64, bool)> = pts.iter().map(|p| (p.x, p.y, true)).collect();
        s.extend(std::iter::repeat_n((0.0, 0.0, false), lift));
        s
    }

    #[test]
    fn a_written_letter_is_published_once_with_its_class_id() {
        let mut m = module(&[]);
        let set = builtin::templates();
        let mut samples = trace("z", 500);
        samples.extend(trace("h", 500));
        let seen = play(m.as_mut(), &samples);
        assert_eq!(seen.len(), 2, "{seen:?}");
        assert_eq!(
            seen[0][OUT_CLASS],
            set.class_id("z").map_or(-2.0, |i| i as f64)
        );
        assert_eq!(
            seen[1][OUT_CLASS],
            set.class_id("h").map_or(-2.0, |i| i as f64)
        );
        assert_eq!(seen[1][OUT_SEQ], 2.0);
        assert_eq!(seen[0][OUT_POINTS], 150.0);
        assert!(seen[0][OUT_SCORE] > 0.9);
    }

    #[test]
    fn a_short_lift_keeps_strokes_in_one_gesture_and_taps_are_rejected() {
        let mut m = module(&[("lift_ms", ParamValue::F64(100.0))]);
        let mut samples = trace("z", 50);
        samples.extend(trace("z", 200));
        samples.extend([(1.0, 1.0, true), (1.0, 1.0, true), (0.0, 0.0, false)]);
        samples.extend(std::iter::repeat_n((0.0, 0.0, false), 200));
        let seen = play(m.as_mut(), &samples);
        assert_eq!(seen.len(), 2, "{seen:?}");
        assert_eq!(seen[0][OUT_STROKES], 2.0);
        assert_eq!(seen[1][OUT_CLASS], -1.0);
    }

    #[test]
    fn min_move_drops_a_resting_finger() {
        let mut m = module(&[("min_move", ParamValue::F64(0.5))]);
        let mut samples = vec![(0.0, 0.0, true); 300];
        samples.extend(std::iter::repeat_n((0.0, 0.0, false), 500));
        let seen = play(m.as_mut(), &samples);
        assert_eq!(seen.len(), 1);
        assert_eq!(seen[0][OUT_POINTS], 1.0);
        assert_eq!(seen[0][OUT_CLASS], -1.0);
    }

    #[test]
    fn bad_parameters_are_build_errors() {
        let mut r = Registry::new();
        register(&mut r).unwrap_or_else(|e| panic!("{e}"));
        let specs = r
            .get("symbols.handwriting")
            .map(|d| d.params.clone())
            .unwrap_or_default();
        let mut p = ParamSet::defaults(&specs);
        p.set("algorithm", ParamValue::Str("neural".into()))
            .unwrap_or_else(|e| panic!("{e}"));
        assert!(r.build("symbols.handwriting", &p).is_err());
        let mut p = ParamSet::defaults(&specs);
        p.set("templates", ParamValue::Str("/nonexistent/dir".into()))
            .unwrap_or_else(|e| panic!("{e}"));
        assert!(r.build("symbols.handwriting", &p).is_err());
    }
}
