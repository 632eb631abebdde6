//! Cost of one proactive execution cycle (filter, Bayes, Γ, case 3 criteria, accumulation).
//!
//!     cargo bench -p mca-proactive --bench cycle
//!
//! The PDFI keeps `k` intentions ambiguous so every cycle takes the proactive case 3, the
//! most expensive path; every 50 cycles the supervisor starts and finishes the suggestion, so
//! learning (H2, E, ig, FIFO) is exercised too.

use criterion::{Criterion, criterion_group, criterion_main};
use mca_proactive::{ProactiveEngine, Signal, Tables};
use std::hint::black_box;

fn synthetic(n: usize, m: usize) -> Tables {
    let mut t = match Tables::default_tables() {
        Ok(t) => t,
        Err(e) => panic!("{e}"),
    };
    t.intentions = (0..n).map(|j| format!("i{j}")).collect();
    t.actions = (0..m).map(|k| format!("a{k}")).collect();
    // Each action serves one or two intentions, like Table 5.1.
    t.action_selection = (0..m)
        .map(|k| {
            let mut row = vec![0.0; n];
            row[k % n] = 0.5;
            row[(k * 7 + 3) % n] += 0.5;
            row
        })
        .collect();
    t.static_value = (0..m).map(|k| 0.5 + 0.5 * ((k % 2) as f64)).collect();
    t.energization = (0..m)
        .map(|k| {
            (0..m)
                .map(|i| if (k + i) % 11 == 0 { 1.0 } else { 0.0 })
                .collect()
        })
        .collect();
    t.risk = (0..m).map(|k| (k % 5) as f64 / 4.0).collect();
    t.durations_s = vec![3.0; m];
    t.params.thresh_max_diff = 1.0 / (2.0 * n as f64);
    t
}

fn pdfis(n: usize, peaks: &[usize]) -> Vec<Vec<f64>> {
    (0..64)
        .map(|c| {
            let mut p = vec![0.1 / n as f64; n];
            for (i, j) in peaks.iter().enumerate() {
                p[*j] += (0.9 / peaks.len() as f64) * (1.0 + 0.05 * (((c + i) % 3) as f64 - 1.0));
            }
            let s: f64 = p.iter().sum();
            p.iter().map(|v| v / s).collect()
        })
        .collect()
}

fn bench_cycle(c: &mut Criterion, name: &str, tables: Tables, peaks: &[usize]) {
    let n = tables.n_intentions();
    let inputs = pdfis(n, peaks);
    let mut engine = ProactiveEngine::new(tables);
    let mut cycle = 0u64;
    let mut signals: Vec<Signal> = Vec::new();
    c.bench_function(name, |b| {
        b.iter(|| {
            let t = cycle as f64 * 0.1;
            let p = &inputs[(cycle % 64) as usize];
            let s = engine.step(t, black_box(p), &signals);
            signals.clear();
            match cycle % 50 {
                10 => signals.push(Signal::Started(s.instance)),
                30 => signals.push(Signal::Done(s.instance)),
                _ => {}
            }
            cycle += 1;
            black_box(s)
        })
    });
}

fn benches(c: &mut Criterion) {
    let thesis = match Tables::default_tables() {
        Ok(t) => t,
        Err(e) => panic!("{e}"),
    };
    // pour_drink vs put_down_pot, as in the second sample section of 5.9.4
    bench_cycle(
        c,
        "cycle 6 intentions x 8 actions (case 3)",
        thesis,
        &[0, 1],
    );
    bench_cycle(
        c,
        "cycle 100 intentions x 200 actions (case 3)",
        synthetic(100, 200),
        &[3, 10, 42],
    );
}

criterion_group!(cycle, benches);
criterion_main!(cycle);
