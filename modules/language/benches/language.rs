//! What the language costs: loading the project DFA, one input through the interpreter, one
//! direct-mode frame.
//!
//! `cargo bench -p mca-language --bench language`

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use mca_language::modules::PROJECT_DFA;
use mca_language::{
    ContactSample, Dfa, DirectMapper, DirectScales, Finger, Input, Interpreter, Scales, Symbol,
    SymbolId, SymbolKey, Target,
};

fn dfa() -> Dfa {
    match Dfa::parse(PROJECT_DFA, "tactile.dfa") {
        Ok(l) => l.dfa,
        Err(e) => panic!("{e}"),
    }
}

fn by_id(name: &str) -> Input {
    let id = SymbolId::from_name(name).unwrap_or(SymbolId(0));
    Input::symbol(Symbol {
        key: SymbolKey::Id(id),
        params: Default::default(),
    })
}

fn bench(c: &mut Criterion) {
    c.bench_function("parse+check project DFA", |b| {
        b.iter(|| Dfa::parse(black_box(PROJECT_DFA), "tactile.dfa").is_ok())
    });

    // A three-symbol word ending in a final state, by edge id as the module feeds it.
    let word: Vec<Input> = ["object", "c", "prismatic5"]
        .iter()
        .map(|s| by_id(s))
        .collect();
    let mut run = Interpreter::new(dfa(), Scales::default());
    let mut events = Vec::with_capacity(16);
    c.bench_function("interpreter: 3-symbol grasp word", |b| {
        b.iter(|| {
            events.clear();
            for (k, i) in word.iter().enumerate() {
                run.feed(black_box(i), k as f64, &mut events);
            }
            events.len()
        })
    });

    let mut m = DirectMapper::new(DirectScales::default());
    m.set_target(Some(Target::Tcp));
    let mut frame = [Finger::Middle, Finger::Index, Finger::Thumb].map(|finger| ContactSample {
        finger,
        x: 10.0,
        y: 10.0,
        pressure: 1.0,
        touching: true,
    });
    c.bench_function("direct mode: one 3-finger frame", |b| {
        b.iter(|| {
            frame[0].x += 0.01;
            m.update(black_box(&frame), 0.01).tcp[0]
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
