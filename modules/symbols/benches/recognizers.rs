//! Speed and accuracy of this crate's recognisers beside two crates.io recognisers:
//! `guessture` ($1 with golden-section rotation search) and `q-recognizer` ($Q and $P).
//!
//! Accuracy is printed first: the user-dependent protocol on `../shared/data/dollar1` (every
//! subject and speed, K random templates per class, the rest as candidates, seed 1), the same
//! draws for every recogniser. Then criterion times one classification against the 48
//! templates (K = 3) of subject s02, speed medium. Without the data set the bench says so and
//! stops. Run: `cargo bench -p mca-symbols --bench recognizers`.

use std::collections::BTreeMap;
use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

use criterion::{Criterion, criterion_group};
use mca_symbols::eval::Sample;
use mca_symbols::{Algorithm, Gesture, Options, Recognizer, TemplateSet, build, xml};
use rand::SeedableRng;
use rand::seq::SliceRandom;

fn data_dir() -> Option<PathBuf> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/dollar1");
    p.exists().then_some(p)
}

fn samples() -> Vec<Sample> {
    let Some(dir) = data_dir() else {
        return Vec::new();
    };
    match xml::read_dir(&dir) {
        Ok(d) => d
            .gestures
            .into_iter()
            .map(|(p, l)| Sample::from_log(&p, &dir, l))
            .collect(),
        Err(e) => {
            eprintln!("cannot read {}: {e}", dir.display());
            Vec::new()
        }
    }
}

/// A classifier under test, built from (class, gesture) templates.
type Classifier = Box<dyn Fn(&Gesture) -> Option<String>>;

struct Contender {
    name: &'static str,
    build: fn(&[(String, Gesture)]) -> Classifier,
}

fn ours(algorithm: Algorithm, options: Options, t: &[(String, Gesture)]) -> Classifier {
    let set = TemplateSet::from_pairs(t.iter().cloned());
    let r: Box<dyn Recognizer> = build(algorithm, &set, options);
    Box::new(move |g| {
        r.classify(g)
            .ok()
            .and_then(|m| r.classes().get(m.class_id).cloned())
    })
}

fn guessture_of(g: &Gesture) -> guessture::Path2D {
    let mut p = guessture::Path2D::default();
    for q in g.iter().flatten() {
        p.push(q.x as f32, q.y as f32);
    }
    p
}

fn q_of(g: &Gesture, name: &str) -> q_recognizer::gesture::Gesture {
    let pts = g
        .iter()
        .enumerate()
        .flat_map(|(i, s)| {
            s.iter()
                .map(move |q| q_recognizer::point::Point::new(q.x as f32, q.y as f32, i as i32))
        })
        .collect();
    q_recognizer::gesture::Gesture::new(pts, name)
}

fn contenders() -> Vec<Contender> {
    vec![
        Contender {
            name: "mca-symbols $1 (closed-form rotation)",
            build: |t| ours(Algorithm::Protractor, Options::INVARIANT, t),
        },
        Contender {
            name: "mca-symbols protractor (cosine)",
            build: |t| {
                ours(
                    Algorithm::Protractor,
                    Options {
                        stretch: false,
                        ..Options::INVARIANT
                    },
                    t,
                )
            },
        },
        Contender {
            name: "mca-symbols $P",
            build: |t| ours(Algorithm::PointCloud, Options::INVARIANT, t),
        },
        Contender {
            name: "guessture 0.1 ($1)",
            build: |t| {
                let templates: Vec<guessture::Template> = t
                    .iter()
                    .filter_map(|(c, g)| guessture::Template::new(c.clone(), &guessture_of(g)).ok())
                    .collect();
                Box::new(move |g| {
                    guessture::find_matching_template_with_defaults(&templates, &guessture_of(g))
                        .ok()
                        .map(|(t, _)| t.name.clone())
                })
            },
        },
        Contender {
            name: "q-recognizer 0.1 ($Q)",
            build: |t| {
                let templates: Vec<_> = t.iter().map(|(c, g)| q_of(g, c)).collect();
                let params = q_recognizer::q_point_cloud_recognizer::QParameters::default();
                Box::new(move |g| {
                    Some(
                        q_recognizer::q_point_cloud_recognizer::classify(
                            &q_of(g, ""),
                            &templates,
                            &params,
                        )
                        .class,
                    )
                })
            },
        },
        Contender {
            name: "q-recognizer 0.1 ($P)",
            build: |t| {
                let templates: Vec<_> = t.iter().map(|(c, g)| q_of(g, c)).collect();
                Box::new(move |g| {
                    Some(q_recognizer::point_cloud_recognizer::classify(
                        &q_of(g, ""),
                        &templates,
                    ))
                })
            },
        },
    ]
}

/// Template and candidate indices of every (subject, speed) group, K per class, seed 1.
fn splits(samples: &[Sample], k: usize) -> Vec<(Vec<usize>, Vec<usize>)> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let mut groups: BTreeMap<(&str, &str), BTreeMap<&str, Vec<usize>>> = BTreeMap::new();
    for (i, s) in samples.iter().enumerate() {
        groups
            .entry((&s.subject, &s.speed))
            .or_default()
            .entry(&s.class)
            .or_default()
            .push(i);
    }
    groups
        .into_values()
        .map(|classes| {
            let (mut t, mut c) = (Vec::new(), Vec::new());
            for mut list in classes.into_values() {
                list.shuffle(&mut rng);
                t.extend(list.iter().take(k));
                c.extend(list.iter().skip(k));
            }
            (t, c)
        })
        .collect()
}

fn accuracy_table(samples: &[Sample]) {
    println!("\nuser-dependent accuracy on dollar1 (all subjects and speeds, seed 1):");
    println!(
        "{:<40} {:>8} {:>8} {:>14}",
        "recogniser", "K=1", "K=3", "us/classify K=3"
    );
    let split1 = splits(samples, 1);
    let split3 = splits(samples, 3);
    for c in contenders() {
        let mut cells = Vec::new();
        let mut us = 0.0;
        for split in [&split1, &split3] {
            let (mut n, mut ok) = (0usize, 0usize);
            let t0 = Instant::now();
            for (t, cand) in split {
                let templates: Vec<(String, Gesture)> = t
                    .iter()
                    .map(|&i| (samples[i].class.clone(), samples[i].gesture.clone()))
                    .collect();
                let f = (c.build)(&templates);
                for &i in cand {
                    n += 1;
                    ok += usize::from(
                        f(&samples[i].gesture).as_deref() == Some(samples[i].class.as_str()),
                    );
                }
            }
            us = t0.elapsed().as_secs_f64() * 1e6 / n.max(1) as f64;
            cells.push(ok as f64 / n.max(1) as f64);
        }
        println!(
            "{:<40} {:>8.4} {:>8.4} {:>14.1}",
            c.name, cells[0], cells[1], us
        );
    }
    println!();
}

fn bench(cr: &mut Criterion) {
    let samples = samples();
    if samples.is_empty() {
        println!("../shared/data/dollar1 not found: nothing to measure");
        return;
    }
    accuracy_table(&samples);
    let group: Vec<&Sample> = samples
        .iter()
        .filter(|s| s.subject == "2" && s.speed == "medium")
        .collect();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let mut by_class: BTreeMap<&str, Vec<&Sample>> = BTreeMap::new();
    for s in &group {
        by_class.entry(&s.class).or_default().push(s);
    }
    let mut templates = Vec::new();
    let mut candidates = Vec::new();
    for mut list in by_class.into_values() {
        list.shuffle(&mut rng);
        templates.extend(
            list.iter()
                .take(3)
                .map(|s| (s.class.clone(), s.gesture.clone())),
        );
        candidates.extend(list.iter().skip(3).map(|s| s.gesture.clone()));
    }
    let mut g = cr.benchmark_group("classify_48_templates");
    for c in contenders() {
        let f = (c.build)(&templates);
        let mut i = 0;
        g.bench_function(c.name, |b| {
            b.iter(|| {
                i = (i + 1) % candidates.len();
                black_box(f(black_box(&candidates[i])))
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
}
