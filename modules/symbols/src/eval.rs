//! The evaluation protocols of the $1 paper over a directory of gesture logs.
//!
//! * user-dependent: for every (subject, speed), `K` random templates per class; every other
//!   sample of that subject and speed is a candidate; repeated `R` times with new draws.
//! * user-independent: for every subject, `K` random templates per class from *each* other
//!   subject (any speed); all of that subject's samples are candidates; repeated `R` times.
//!
//! Draws come from a ChaCha8 generator seeded with [`EvalConfig::seed`], over samples sorted
//! by file path, so a run is reproducible on any machine.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use rand::SeedableRng;

use crate::geometry::Gesture;
use crate::recognizer::{Algorithm, Options, TemplateSet, build};
use crate::xml::GestureLog;

/// Which protocol to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Protocol {
    UserDependent,
    UserIndependent,
}

impl Protocol {
    pub fn as_str(self) -> &'static str {
        match self {
            Protocol::UserDependent => "user-dependent",
            Protocol::UserIndependent => "user-independent",
        }
    }
}

/// One labelled gesture with who wrote it and how fast.
#[derive(Debug, Clone)]
pub struct Sample {
    pub class: String,
    pub subject: String,
    pub speed: String,
    pub gesture: Gesture,
}

impl Sample {
    /// Takes subject and speed from the `Subject` and `Speed` attributes, else from the first
    /// and second directory below `root` (`s02/fast/arrow01.xml`), else empty.
    pub fn from_log(path: &Path, root: &Path, log: GestureLog) -> Sample {
        let dirs: Vec<String> = path
            .strip_prefix(root)
            .ok()
            .and_then(|p| p.parent())
            .map(|p| p.iter().map(|c| c.to_string_lossy().into_owned()).collect())
            .unwrap_or_default();
        Sample {
            subject: log
                .subject
                .unwrap_or_else(|| dirs.first().cloned().unwrap_or_default()),
            speed: log
                .speed
                .unwrap_or_else(|| dirs.get(1).cloned().unwrap_or_default()),
            class: log.class,
            gesture: log.gesture,
        }
    }
}

/// The knobs of a run.
#[derive(Debug, Clone, Copy)]
pub struct EvalConfig {
    pub protocol: Protocol,
    pub templates_per_class: usize,
    pub repeat: usize,
    pub seed: u64,
    pub algorithm: Algorithm,
    pub options: Options,
}

impl Default for EvalConfig {
    fn default() -> EvalConfig {
        EvalConfig {
            protocol: Protocol::UserDependent,
            templates_per_class: 1,
            repeat: 1,
            seed: 1,
            algorithm: Algorithm::Protractor,
            options: Options::INVARIANT,
        }
    }
}

/// Counts of one class.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct ClassCount {
    pub candidates: usize,
    pub correct: usize,
}

/// The outcome of a run; serialises to the JSON of `mca strokes eval --json`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EvalReport {
    pub protocol: &'static str,
    pub templates_per_class: usize,
    pub candidates: usize,
    pub correct: usize,
    pub accuracy: f64,
    pub mean_classify_us: f64,
    pub algorithm: &'static str,
    pub repeat: usize,
    pub seed: u64,
    pub subjects: usize,
    /// Candidates that could not be classified at all (taps, too few points).
    pub rejected: usize,
    pub per_class: BTreeMap<String, ClassCount>,
}

/// Runs the configured protocol over `samples`.
pub fn evaluate(samples: &[Sample], cfg: &EvalConfig) -> EvalReport {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(cfg.seed);
    let k = cfg.templates_per_class.max(1);
    let mut tally = Tally::default();
    let subjects: BTreeMap<&str, Vec<usize>> = group(samples, |s| s.subject.as_str());
    for _ in 0..cfg.repeat.max(1) {
        match cfg.protocol {
            Protocol::UserDependent => {
                let groups: BTreeMap<(&str, &str), Vec<usize>> =
                    group(samples, |s| (s.subject.as_str(), s.speed.as_str()));
                for members in groups.values() {
                    let picked = pick(samples, members, k, &mut rng);
                    let candidates: Vec<usize> = members
                        .iter()
                        .copied()
                        .filter(|i| !picked.contains(i))
                        .collect();
                    tally.run(samples, &picked, &candidates, cfg);
                }
            }
            Protocol::UserIndependent => {
                for (subject, members) in &subjects {
                    let mut picked = Vec::new();
                    for (other, others) in &subjects {
                        if other != subject {
                            picked.extend(pick(samples, others, k, &mut rng));
                        }
                    }
                    tally.run(samples, &picked, members, cfg);
                }
            }
        }
    }
    EvalReport {
        protocol: cfg.protocol.as_str(),
        templates_per_class: k,
        candidates: tally.candidates,
        correct: tally.correct,
        accuracy: if tally.candidates == 0 {
            0.0
        } else {
            tally.correct as f64 / tally.candidates as f64
        },
        mean_classify_us: if tally.timed == 0 {
            0.0
        } else {
            tally.micros / tally.timed as f64
        },
        algorithm: cfg.algorithm.as_str(),
        repeat: cfg.repeat.max(1),
        seed: cfg.seed,
        subjects: subjects.len(),
        rejected: tally.rejected,
        per_class: tally.per_class,
    }
}

fn group<'a, K: Ord>(
    samples: &'a [Sample],
    key: impl Fn(&'a Sample) -> K,
) -> BTreeMap<K, Vec<usize>> {
    let mut m: BTreeMap<K, Vec<usize>> = BTreeMap::new();
    for (i, s) in samples.iter().enumerate() {
        m.entry(key(s)).or_default().push(i);
    }
    m
}

/// `k` random members of every class among `members` (all of them when a class has fewer).
fn pick(
    samples: &[Sample],
    members: &[usize],
    k: usize,
    rng: &mut rand_chacha::ChaCha8Rng,
) -> Vec<usize> {
    let by_class: BTreeMap<&str, Vec<usize>> = {
        let mut m: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
        for &i in members {
            m.entry(samples[i].class.as_str()).or_default().push(i);
        }
        m
    };
    let mut out = Vec::new();
    for list in by_class.values() {
        let n = k.min(list.len());
        out.extend(
            rand::seq::index::sample(rng, list.len(), n)
                .into_iter()
                .map(|j| list[j]),
        );
    }
    out
}

#[derive(Default)]
struct Tally {
    candidates: usize,
    correct: usize,
    rejected: usize,
    micros: f64,
    timed: usize,
    per_class: BTreeMap<String, ClassCount>,
}

impl Tally {
    fn run(
        &mut self,
        samples: &[Sample],
        templates: &[usize],
        candidates: &[usize],
        cfg: &EvalConfig,
    ) {
        let set = TemplateSet::from_pairs(
            templates
                .iter()
                .map(|&i| (samples[i].class.clone(), samples[i].gesture.clone())),
        );
        let r = build(cfg.algorithm, &set, cfg.options);
        for &i in candidates {
            let s = &samples[i];
            let t0 = Instant::now();
            let got = r.classify(&s.gesture);
            self.micros += t0.elapsed().as_secs_f64() * 1e6;
            self.timed += 1;
            let ok = match &got {
                Ok(m) => r.classes().get(m.class_id).is_some_and(|c| *c == s.class),
                Err(_) => {
                    self.rejected += 1;
                    false
                }
            };
            self.candidates += 1;
            self.correct += usize::from(ok);
            let c = self.per_class.entry(s.class.clone()).or_default();
            c.candidates += 1;
            c.correct += usize::from(ok);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::builtin;

    /// Two "subjects" writing the built-in shapes with different offsets: every protocol must
    /// find them, and the counts must follow the protocol's arithmetic.
    fn samples() -> Vec<Sample> {
        let mut out = Vec::new();
        for subject in ["a", "b"] {
            for speed in ["slow", "fast"] {
                for class in ["z", "v", "circle"] {
                    for n in 0..3 {
                        let mut g = builtin::gesture(class).unwrap_or_default();
                        for p in g.iter_mut().flatten() {
                            p.x += 7.0 * n as f64 + if subject == "a" { 0.0 } else { 3.0 };
                        }
                        out.push(Sample {
                            class: class.to_string(),
                            subject: subject.to_string(),
                            speed: speed.to_string(),
                            gesture: g,
                        });
                    }
                }
            }
        }
        out
    }

    #[test]
    fn user_dependent_counts_the_rest_as_candidates() {
        let cfg = EvalConfig {
            repeat: 2,
            ..EvalConfig::default()
        };
        let r = evaluate(&samples(), &cfg);
        // 4 (subject, speed) groups x (9 - 3 templates) x 2 repeats.
        assert_eq!(r.candidates, 4 * 6 * 2);
        assert_eq!(r.correct, r.candidates);
        assert_eq!(r.accuracy, 1.0);
        assert_eq!(r.subjects, 2);
    }

    #[test]
    fn user_independent_uses_every_sample_of_a_subject() {
        let cfg = EvalConfig {
            protocol: Protocol::UserIndependent,
            templates_per_class: 2,
            ..EvalConfig::default()
        };
        let r = evaluate(&samples(), &cfg);
        assert_eq!(r.candidates, 2 * 18);
        assert_eq!(r.correct, r.candidates);
        assert_eq!(r.per_class.get("z").map(|c| c.candidates), Some(12));
    }

    #[test]
    fn a_seed_fixes_the_draws() {
        let s = samples();
        let members: Vec<usize> = (0..s.len()).collect();
        let draw = |seed| {
            pick(
                &s,
                &members,
                2,
                &mut rand_chacha::ChaCha8Rng::seed_from_u64(seed),
            )
        };
        assert_eq!(draw(1), draw(1));
        assert_eq!(draw(1).len(), 3 * 2);
        assert!((2..20).any(|seed| draw(seed) != draw(1)));
    }

    #[test]
    fn subject_and_speed_fall_back_to_directories() {
        let log = GestureLog {
            name: "v01".into(),
            class: "v".into(),
            subject: None,
            speed: None,
            gesture: vec![],
        };
        let s = Sample::from_log(Path::new("/d/s07/fast/v01.xml"), Path::new("/d"), log);
        assert_eq!((s.subject.as_str(), s.speed.as_str()), ("s07", "fast"));
    }
}
