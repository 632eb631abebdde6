//! A module that leaves out a pass (`Module::passes`) is not called for it, and one without a
//! sense pass still sees this cycle's inputs at its `control` call: the sensor values its lower
//! neighbour sensed and the command its upper neighbour gave in this very cycle.

mod common;

use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use common::ById;
use mca_core::*;
use mca_runtime::{RunOptions, run_part};

#[derive(Debug, Default, Clone)]
struct Seen {
    /// Calls of a pass the module left out.
    wrong_calls: u64,
    /// Cycles in which `mid` saw both inputs fresh and from this cycle.
    current: u64,
    /// Cycles (after the first) in which it saw anything else.
    not_current: u64,
}

static SEEN: ById<Seen> = ById::new();

/// Senses the cycle count + 1; leaves out `control`.
struct Low(i64);

impl Module for Low {
    fn interface(&self) -> Interface {
        Interface::new().sensor_out(EdgeSpec::new(["n"]))
    }
    fn passes(&self) -> Passes {
        Passes::Sense
    }
    fn sense(&mut self, c: &Cycle, io: &mut SenseIo<'_>) -> Result<(), ModuleError> {
        io.sensor_out.set(0, c.count as f64 + 1.0);
        Ok(())
    }
    fn control(&mut self, _c: &Cycle, _io: &mut ControlIo<'_>) -> Result<(), ModuleError> {
        SEEN.with(self.0, |s| s.wrong_calls += 1);
        Ok(())
    }
}

/// Commands the cycle count + 1; both passes (the default).
struct Top;

impl Module for Top {
    fn interface(&self) -> Interface {
        Interface::new().control_out(EdgeSpec::new(["c"]))
    }
    fn control(&mut self, c: &Cycle, io: &mut ControlIo<'_>) -> Result<(), ModuleError> {
        io.control_out.set(0, c.count as f64 + 1.0);
        Ok(())
    }
}

/// Between the two; leaves out `sense`.
struct Mid(i64);

impl Module for Mid {
    fn interface(&self) -> Interface {
        Interface::new()
            .sensor_in(EdgeSpec::new(["n"]))
            .control_in(EdgeSpec::new(["c"]))
    }
    fn passes(&self) -> Passes {
        Passes::Control
    }
    fn sense(&mut self, _c: &Cycle, _io: &mut SenseIo<'_>) -> Result<(), ModuleError> {
        SEEN.with(self.0, |s| s.wrong_calls += 1);
        Ok(())
    }
    fn control(&mut self, c: &Cycle, io: &mut ControlIo<'_>) -> Result<(), ModuleError> {
        let want = c.count as f64 + 1.0;
        let current = io.sensor_in.get(0) == want
            && io.control_in.get(0) == want
            && !io.sensor_in.is_stale(0)
            && !io.control_in.is_stale(0);
        if c.count > 0 {
            SEEN.with(self.0, |s| {
                s.current += u64::from(current);
                s.not_current += u64::from(!current);
            });
        }
        Ok(())
    }
}

fn registry() -> Registry {
    let mut r = Registry::new();
    let id = || ParamSpec::i64("id", 0, "key of what was seen");
    for d in [
        ModuleDescriptor {
            type_name: "p.low",
            doc: "senses only",
            params: vec![id()],
            build: |p| Ok(Box::new(Low(p.i64("id")?))),
        },
        ModuleDescriptor {
            type_name: "p.top",
            doc: "commands",
            params: vec![],
            build: |_| Ok(Box::new(Top)),
        },
        ModuleDescriptor {
            type_name: "p.mid",
            doc: "controls only",
            params: vec![id()],
            build: |p| Ok(Box::new(Mid(p.i64("id")?))),
        },
    ] {
        r.register(d).expect("register");
    }
    r
}

#[test]
fn passes_left_out_are_not_called_and_a_control_only_module_sees_this_cycle() {
    let id = 1;
    let text = format!(
        r#"
[system]
name = "passes{id}"
[parts.a.threads.main]
cycle = "2ms"
[modules.low]
type = "p.low"
part = "a"
params = {{ id = {id} }}
[modules.mid]
type = "p.mid"
part = "a"
params = {{ id = {id} }}
[modules.top]
type = "p.top"
part = "a"
[[edges]]
from = "low.sensor_out"
to = "mid.sensor_in"
[[edges]]
from = "top.control_out"
to = "mid.control_in"
"#
    );
    let sys = mca_config::load_str("passes.toml", &text, &registry()).expect("config");
    let prefix = format!("t-passes-{id}-{}", std::process::id());
    let opts = RunOptions {
        prefix: prefix.clone(),
        stop: Arc::new(AtomicBool::new(false)),
        duration: Some(Duration::from_millis(200)),
    };
    let r = run_part(&sys, "a", &registry(), &opts, |_| {}).expect("part runs");
    if let Ok(t) = mca_runtime::Transport::new(&prefix) {
        t.remove_idle_leftovers();
    }
    assert!(!r.failed);
    let s = SEEN.get(id);
    assert_eq!(s.wrong_calls, 0, "no call of a pass left out: {s:?}");
    assert!(s.current > 20, "mid ran with this cycle's inputs: {s:?}");
    assert_eq!(s.not_current, 0, "and never with older ones: {s:?}");
}
