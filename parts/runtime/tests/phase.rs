//! A periodic thread's cycles start at its `phase` within each period of CLOCK_MONOTONIC,
//! whenever the part started: threads of one period in different parts keep their order, and
//! the default keeps deadlines off the kernel's tick.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use mca_core::*;
use mca_runtime::clock::mono_ns;
use mca_runtime::{RunOptions, run_part};

static SEEN: std::sync::Mutex<Vec<(i64, u64)>> = std::sync::Mutex::new(Vec::new());

/// Records where in its 2 ms cycle each sense pass started.
struct Where(i64);

impl Module for Where {
    fn interface(&self) -> Interface {
        Interface::new().sensor_out(EdgeSpec::new(["n"]))
    }
    fn passes(&self) -> Passes {
        Passes::Sense
    }
    fn sense(&mut self, c: &Cycle, io: &mut SenseIo<'_>) -> Result<(), ModuleError> {
        let at = mono_ns() % 2_000_000;
        if let Ok(mut s) = SEEN.lock() {
            s.push((self.0, at));
        }
        io.sensor_out.set(0, c.count as f64);
        Ok(())
    }
}

fn registry() -> Registry {
    let mut r = Registry::new();
    r.register(ModuleDescriptor {
        type_name: "p.where",
        doc: "records where in the cycle it ran",
        params: vec![ParamSpec::i64("id", 0, "key of what was seen")],
        build: |p| Ok(Box::new(Where(p.i64("id")?))),
    })
    .expect("register");
    r
}

/// Runs a part with one 2 ms thread at `phase` and returns where each cycle started (ns into
/// its 2 ms period of CLOCK_MONOTONIC).
fn starts(id: i64, phase: Option<&str>) -> Vec<u64> {
    let phase = phase
        .map(|p| format!("phase = \"{p}\"\n"))
        .unwrap_or_default();
    let text = format!(
        "[system]\nname = \"phase{id}\"\n[parts.a.threads.main]\ncycle = \"2ms\"\n{phase}\
         [modules.w]\ntype = \"p.where\"\npart = \"a\"\nparams = {{ id = {id} }}\n"
    );
    let sys = mca_config::load_str("phase.toml", &text, &registry()).expect("config");
    let prefix = format!("t-phase-{id}-{}", std::process::id());
    let opts = RunOptions {
        prefix: prefix.clone(),
        stop: Arc::new(AtomicBool::new(false)),
        duration: Some(Duration::from_millis(150)),
    };
    let r = run_part(&sys, "a", &registry(), &opts, |_| {});
    if let Ok(t) = mca_runtime::Transport::new(&prefix) {
        t.remove_idle_leftovers();
    }
    assert!(!r.expect("part runs").failed);
    SEEN.lock()
        .map(|s| {
            s.iter()
                .filter(|(i, _)| *i == id)
                .map(|(_, at)| *at)
                .collect()
        })
        .unwrap_or_default()
}

/// The median of how far past `phase` (within the 2 ms period) the cycles started.
fn median_past(at: Vec<u64>, phase: u64) -> u64 {
    assert!(at.len() > 30, "the thread ran: {} cycles", at.len());
    let mut past: Vec<u64> = at
        .into_iter()
        .map(|a| (a + 2_000_000 - phase) % 2_000_000)
        .collect();
    past.sort_unstable();
    past[past.len() / 2]
}

#[test]
fn cycles_start_at_the_threads_phase_of_the_clock() {
    // A start at a random place would be within 300 us past the phase 15 % of the time; the
    // median cycle of this thread starts within a few microseconds of it.
    for (id, phase, ns) in [(1, Some("700us"), 700_000), (2, Some("1.9ms"), 1_900_000)] {
        let past = median_past(starts(id, phase), ns);
        assert!(
            past < 300_000,
            "{phase:?}: median start {past} ns past the phase"
        );
    }
    // Unset: half a millisecond.
    let past = median_past(starts(3, None), 500_000);
    assert!(
        past < 300_000,
        "default: median start {past} ns past 0.5 ms"
    );
}
