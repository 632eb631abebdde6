//! Recognition rate of every multi-finger symbol, played through the simulated DSAMOD-6 at three
//! pressures, three speeds and three sizes, each with several seeds (position, orientation,
//! tremor, finger timing and sensor noise). Run with `--nocapture` to see the table.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use mca_tactile::synth::{Variation, gesture};
use mca_tactile::*;

/// The lowest rate accepted for any symbol.
const MIN_RATE: f64 = 0.9;
const SEEDS: u64 = 3;

#[test]
fn every_symbol_is_recognised_at_every_pressure_speed_and_size() {
    let g = Geometry::DSAMOD6;
    let mut report =
        String::from("symbol                  trials  correct  rate   most frequent error\n");
    let mut failures = Vec::new();
    for kind in SymbolKind::GESTURES {
        let (mut trials, mut correct) = (0, 0);
        let mut wrong: std::collections::BTreeMap<&str, usize> = Default::default();
        for (pi, pressure_kpa) in [30.0, 70.0, 150.0].into_iter().enumerate() {
            for (di, duration_s) in [1.4, 0.8, 0.45].into_iter().enumerate() {
                for (si, scale) in [0.9, 1.05, 1.2].into_iter().enumerate() {
                    for seed in 0..SEEDS {
                        let seed = seed
                            + 10 * (si as u64 + 3 * (di as u64 + 3 * pi as u64))
                            + 1000 * kind.id() as u64;
                        let v = Variation {
                            pressure_kpa,
                            duration_s,
                            scale,
                            seed,
                        };
                        let script = gesture(kind, &v, &g);
                        let config = SimConfig {
                            seed,
                            ..SimConfig::default()
                        };
                        let mut sensor = SimulatedDsamod6::new(config, script, false);
                        let mut pipeline = Pipeline::new(g, PipelineParams::default());
                        let events = pipeline
                            .run(&mut sensor, 0.001, duration_s + 0.6)
                            .expect("the simulator does not fail");
                        trials += 1;
                        let got: Vec<SymbolKind> =
                            events.iter().map(|e| e.recognition.kind).collect();
                        if got == [kind] {
                            correct += 1;
                        } else {
                            let name = match got.as_slice() {
                                [] => "nothing",
                                [one] => one.name(),
                                _ => "several symbols",
                            };
                            *wrong.entry(name).or_default() += 1;
                        }
                    }
                }
            }
        }
        let rate = f64::from(correct) / f64::from(trials);
        let worst = wrong
            .iter()
            .max_by_key(|e| *e.1)
            .map(|(k, n)| format!("{k} ({n})"))
            .unwrap_or_default();
        report.push_str(&format!(
            "{:<22} {trials:>7} {correct:>8}  {rate:.3}  {worst}\n",
            kind.name()
        ));
        if rate < MIN_RATE {
            failures.push(kind.name());
        }
    }
    println!("{report}");
    assert!(
        failures.is_empty(),
        "below {MIN_RATE}: {failures:?}\n{report}"
    );
}

/// A pad whose firmware segments contacts (iGesture style) feeds the same chain through
/// [`ContactListSource`]: the image processing is skipped, tracking and rules are shared.
#[test]
fn pad_style_contact_lists_are_recognised_too() {
    let g = Geometry::DSAMOD6;
    let curve = PressureCurve::default();
    for kind in SymbolKind::GESTURES {
        let v = Variation {
            seed: 5,
            ..Variation::default()
        };
        let script = gesture(kind, &v, &g);
        let lists = (0..=((v.duration_s + 0.1) * 100.0) as u32)
            .map(|i| {
                let t = f64::from(i) / 100.0;
                (t, script.contacts_at(t, &g, &curve))
            })
            .collect();
        let mut pad = ContactListSource::new(g, lists);
        let mut pipeline = Pipeline::new(g, PipelineParams::default());
        let events = pipeline.run(&mut pad, 0.001, v.duration_s + 0.6).unwrap();
        let got: Vec<SymbolKind> = events.iter().map(|e| e.recognition.kind).collect();
        assert_eq!(got, [kind]);
    }
}

/// One finger is not a multi-finger symbol: it goes to handwriting as a single stroke.
#[test]
fn one_finger_is_a_single_stroke() {
    let g = Geometry::DSAMOD6;
    let script = gesture(SymbolKind::SingleStroke, &Variation::default(), &g);
    let mut sensor = SimulatedDsamod6::new(SimConfig::default(), script, false);
    let events = Pipeline::new(g, PipelineParams::default())
        .run(&mut sensor, 0.001, 1.4)
        .unwrap();
    assert_eq!(events.len(), 1);
    let r = &events[0].recognition;
    assert_eq!(r.kind, SymbolKind::SingleStroke);
    assert_eq!(r.paths[0].turn, Turn::Line);
    // The stroke runs 8 cells (48 mm) to the right, give or take the random rotation.
    assert!((r.paths[0].length - 48.0).abs() < 5.0, "{:?}", r.paths[0]);
    assert!(r.paths[0].direction.abs() < 20f64.to_radians());
}
