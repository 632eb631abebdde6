//! A module that panics or returns errors is handled by its supervisor policy (`on_error`):
//! `ignore` and `skip-cycle` keep the part and its other modules cycling, `stop-part` stops the
//! part in order and reports it failed (the launcher's restart policy then applies; the restart
//! itself is in the system tests). The part runs in this process through [`run_part`].

mod common;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use common::ById;
use mca_core::*;
use mca_runtime::{RunOptions, run_part};

/// Healthy cycles each module instance saw, by its `id` parameter (tests run in parallel).
static SEEN: ById<u64> = ById::new();

fn bump(id: i64) {
    SEEN.with(id, |n| *n += 1);
}

fn seen(id: i64) -> u64 {
    SEEN.get(id)
}

/// Fails from cycle `from` on: a panic (`mode = "panic"`), an error (`"error"`) or a fatal
/// error (`"fatal"`); counts the cycles before that.
struct Faulty {
    id: i64,
    mode: String,
    from: u64,
}

impl Module for Faulty {
    fn interface(&self) -> Interface {
        Interface::new().sensor_out(EdgeSpec::default().with("count", ""))
    }
    fn sense(&mut self, cycle: &Cycle, io: &mut SenseIo<'_>) -> Result<(), ModuleError> {
        if cycle.count < self.from {
            bump(self.id);
            io.sensor_out.set(0, cycle.count as f64);
            return Ok(());
        }
        match self.mode.as_str() {
            "panic" => panic!("test module told to panic at cycle {}", cycle.count),
            "fatal" => Err(ModuleError::Fatal("told to fail".into())),
            _ => Err(ModuleError::failed("told to fail")),
        }
    }
}

/// Counts every cycle it runs: the part's other work.
struct Counter {
    id: i64,
}

impl Module for Counter {
    fn interface(&self) -> Interface {
        Interface::new().sensor_out(EdgeSpec::default().with("count", ""))
    }
    fn sense(&mut self, cycle: &Cycle, io: &mut SenseIo<'_>) -> Result<(), ModuleError> {
        bump(self.id);
        io.sensor_out.set(0, cycle.count as f64);
        Ok(())
    }
}

fn registry() -> Registry {
    let mut r = Registry::new();
    r.register(ModuleDescriptor {
        type_name: "test.faulty",
        doc: "fails on purpose",
        params: vec![
            ParamSpec::i64("id", 0, "key of the cycle count"),
            ParamSpec::str("mode", "panic", "panic, error or fatal"),
            ParamSpec::i64("from", 5, "first failing cycle"),
        ],
        build: |p| {
            Ok(Box::new(Faulty {
                id: p.i64("id")?,
                mode: p.str("mode")?.to_string(),
                from: p.i64("from")?.max(0) as u64,
            }))
        },
    })
    .expect("register");
    r.register(ModuleDescriptor {
        type_name: "test.counter",
        doc: "counts cycles",
        params: vec![ParamSpec::i64("id", 0, "key of the cycle count")],
        build: |p| Ok(Box::new(Counter { id: p.i64("id")? })),
    })
    .expect("register");
    r
}

/// Cycles a part that keeps running runs for (its neighbour's count when it is stopped).
const CYCLES: u64 = 30;

struct Outcome {
    failed: bool,
    cycles: u64,
    module_errors: u64,
    faulty_ok: u64,
    counter: u64,
}

fn run(policy: &str, mode: &str, id: i64) -> Outcome {
    let text = format!(
        r#"
[system]
name = "policy"
[parts.p]
[parts.p.threads.main]
cycle = "2ms"
[modules.bad]
type = "test.faulty"
part = "p"
on_error = "{policy}"
params = {{ id = {id}, mode = "{mode}", from = 5 }}
[modules.good]
type = "test.counter"
part = "p"
params = {{ id = {} }}
"#,
        id + 1
    );
    let reg = registry();
    let sys = mca_config::load_str("policy.toml", &text, &reg).expect("config");
    // The part runs until its healthy neighbour has counted CYCLES cycles, not for a fixed
    // time: every panic in a debug build with RUST_BACKTRACE set prints a backtrace, which on a
    // loaded machine took longer than the whole 400 ms run once allowed.
    let opts = RunOptions {
        prefix: format!("t-policy-{id}-{}", std::process::id()),
        stop: Arc::new(AtomicBool::new(false)),
        duration: Some(Duration::from_secs(60)),
    };
    let stop = opts.stop.clone();
    let watcher = std::thread::spawn(move || {
        while !stop.load(Ordering::Relaxed) && seen(id + 1) < CYCLES {
            std::thread::sleep(Duration::from_millis(1));
        }
        stop.store(true, Ordering::Relaxed);
    });
    let report = run_part(&sys, "p", &reg, &opts, |_| {}).expect("part runs");
    // A part stopped by its policy ends before the neighbour's count: end the watcher too.
    opts.stop.store(true, Ordering::Relaxed);
    let _ = watcher.join();
    // The prefix's iceoryx2 management file outlives its last node (the launcher removes it
    // for launched systems); this part ran in-process, so remove it here.
    let want = format!("mca_{}_", opts.prefix);
    for e in std::fs::read_dir("/dev/shm")
        .into_iter()
        .flatten()
        .flatten()
    {
        if e.file_name().to_string_lossy().starts_with(&want) {
            let _ = std::fs::remove_file(e.path());
        }
    }
    let t = &report.threads[0];
    Outcome {
        failed: report.failed,
        cycles: t.cycles,
        module_errors: t.module_errors,
        faulty_ok: seen(id),
        counter: seen(id + 1),
    }
}

#[test]
fn ignore_keeps_the_part_and_its_other_modules_running_through_panics() {
    let o = run("ignore", "panic", 100);
    assert!(!o.failed);
    assert_eq!(o.faulty_ok, 5, "healthy cycles before the fault");
    // Every later cycle panicked and was counted; the neighbour ran in every cycle.
    assert_eq!(o.module_errors, o.cycles - 5);
    assert_eq!(o.counter, o.cycles);
    assert!(
        o.cycles >= CYCLES,
        "the part went on cycling: {} cycles",
        o.cycles
    );
}

#[test]
fn skip_cycle_keeps_the_part_running_through_errors() {
    let o = run("skip-cycle", "error", 200);
    assert!(!o.failed);
    assert_eq!(o.module_errors, o.cycles - 5);
    assert_eq!(o.counter, o.cycles);
    assert!(o.cycles >= CYCLES, "{} cycles", o.cycles);
}

#[test]
fn stop_part_stops_the_part_in_order_and_reports_failure_on_a_panic() {
    let o = run("stop-part", "panic", 300);
    assert!(o.failed, "the launcher must see the part failed");
    assert_eq!(o.module_errors, 1, "stopped at the first fault");
    assert_eq!(o.cycles, 6, "five healthy cycles and the failing one");
}

#[test]
fn stop_part_on_a_fatal_error() {
    let o = run("stop-part", "fatal", 400);
    assert!(o.failed);
    assert_eq!(o.module_errors, 1);
}
