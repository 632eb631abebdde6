//! The per-frame path (image processing + tracking) against the 1 ms cycle budget: at most
//! 10 us (1 %) for a 12 x 16 frame and 50 us (5 %) for a 41 x 72 frame.
//!
//! Frames are pre-rendered from a five-finger gesture (prismatic5) with sensor noise, so the
//! measurement holds watershed, moments and tracking of five contacts, not the simulator.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use criterion::{Criterion, criterion_group, criterion_main};
use mca_tactile::synth::{Variation, gesture};
use mca_tactile::*;

/// Frames of a prismatic5 gesture on `g`; `scale` enlarges positions and finger blobs alike.
fn frames(g: Geometry, scale: f64) -> Vec<Frame> {
    let v = Variation {
        scale,
        ..Variation::default()
    };
    let mut script = gesture(SymbolKind::Prismatic5, &v, &g);
    for f in &mut script.fingers {
        for k in &mut f.keys {
            k.sigma_major *= scale;
            k.sigma_minor *= scale;
        }
    }
    let mut sim = SimulatedDsamod6::new(
        SimConfig {
            geometry: g,
            ..SimConfig::default()
        },
        script,
        false,
    );
    (5..35)
        .map(|i| sim.render(f64::from(i) * 0.02).clone())
        .collect()
}

fn bench(c: &mut Criterion) {
    let cases = [
        ("12x16", Geometry::DSAMOD6, 1.0),
        (
            "41x72",
            Geometry {
                rows: 41,
                cols: 72,
                pitch_mm: 2.0,
                max_value: 4095.0,
            },
            3.0,
        ),
    ];
    for (name, g, scale) in cases {
        let frames = frames(g, scale);
        let found = contacts(&frames[10], &ImageParams::default()).len();
        assert_eq!(
            found, 5,
            "{name}: the benchmark frames must hold five contacts"
        );
        let mut pipeline = Pipeline::new(g, PipelineParams::default());
        let mut i = 0;
        c.bench_function(&format!("frame_path/{name}"), |b| {
            b.iter(|| {
                i = (i + 1) % frames.len();
                let reading = Reading {
                    t: i as f64 * 0.02,
                    sample: Sample::Frame(&frames[i]),
                };
                std::hint::black_box(pipeline.track(&reading).len())
            })
        });
        let mut extractor = ContactExtractor::new();
        let mut j = 0;
        c.bench_function(&format!("image_only/{name}"), |b| {
            b.iter(|| {
                j = (j + 1) % frames.len();
                std::hint::black_box(extractor.process(&frames[j], &ImageParams::default()).len())
            })
        });
    }
}

/// The on-demand pad (`tactile.sensor` in the running system): rendering one frame with one
/// live finger (what a module cycle costs when a frame is due, once per 20 ms at 50 frames/s).
fn pad(c: &mut Criterion) {
    let mut p = Pad::new(SimConfig::default(), Variation::default());
    p.request(PadCommand::Touch {
        finger: 0,
        x: 3.0,
        y: 3.0,
    })
    .unwrap();
    let mut t = 0.0;
    c.bench_function("pad: render one frame, one live finger (12 x 16)", |b| {
        b.iter(|| {
            // Polls at the frame period, so every poll renders.
            t += 0.02;
            std::hint::black_box(p.poll(t).is_some())
        })
    });
}

criterion_group!(benches, bench, pad);
criterion_main!(benches);
