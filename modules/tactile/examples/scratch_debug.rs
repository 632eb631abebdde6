#![allow(clippy::unwrap_used, clippy::expect_used)]
use mca_tactile::synth::{Variation, gesture};
use mca_tactile::*;
fn main() {
    let name = std::env::args().nth(1).unwrap();
    let kind = SymbolKind::from_name(&name).unwrap();
    let g = Geometry::DSAMOD6;
    let mut shown = 0;
    for (pi, pressure_kpa) in [30.0, 70.0, 150.0].into_iter().enumerate() {
        for (di, duration_s) in [1.4, 0.8, 0.45].into_iter().enumerate() {
            for (si, scale) in [0.9, 1.05, 1.2].into_iter().enumerate() {
                for seed in 0..3u64 {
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
                    let mut sensor = SimulatedDsamod6::new(
                        SimConfig {
                            seed,
                            ..SimConfig::default()
                        },
                        script,
                        false,
                    );
                    let mut p = Pipeline::new(g, PipelineParams::default());
                    let ev = p.run(&mut sensor, 0.001, duration_s + 0.6).unwrap();
                    let ok = ev.len() == 1 && ev[0].recognition.kind == kind;
                    if !ok && shown < 6 {
                        shown += 1;
                        println!(
                            "p={pressure_kpa} d={duration_s} s={scale} seed={seed}: {} events",
                            ev.len()
                        );
                        for e in &ev {
                            let f = &e.recognition.features;
                            println!(
                                "  {:?} n={} spread {:.1}->{:.1}",
                                e.recognition.kind, f.fingers, f.spread_start, f.spread_end
                            );
                            for (pf, path) in e.recognition.paths.iter().zip(&e.symbol.paths) {
                                println!(
                                    "    {:?} len {:.1} chord {:.1} dir {:.0} pts {} t {:.2}-{:.2} size {:.1}",
                                    pf.turn,
                                    pf.length,
                                    pf.chord,
                                    pf.direction.to_degrees(),
                                    path.points.len(),
                                    path.start_t(),
                                    path.end_t(),
                                    pf.size
                                );
                            }
                        }
                    }
                }
            }
        }
    }
}
